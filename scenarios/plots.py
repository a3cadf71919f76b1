"""Figures of a scenario run (PNG, matplotlib Agg): trajectory, attitude, controls, forces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenarios.metrics import tilt_from_vertical_rad

__all__ = ["write_plots"]


def _save(fig, path: Path) -> Path:
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
    return path


def write_plots(result, folder) -> list[Path]:
    """Four PNG files of ``result`` (a ``ScenarioResult``) in ``folder``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    r, name = result.record, result.scenario.name
    t = r.t_s
    out = []

    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    for j, label in enumerate(("north", "east")):
        ax[0].plot(t, r.position_ned_m[:, j], label=f"{label} (m)")
        ax[0].plot(t, r.reference_position_ned_m[:, j], "--", lw=0.8)
    ax[0].plot(t, -r.position_ned_m[:, 2], label="height (m)")
    ax[0].plot(t, -r.reference_position_ned_m[:, 2], "--", lw=0.8, label="set-points")
    ax[0].set_xlabel("t (s)")
    ax[0].legend()
    ax[0].grid(alpha=0.3)
    ax[1].plot(r.position_ned_m[:, 1], r.position_ned_m[:, 0])
    ax[1].set_xlabel("east (m)")
    ax[1].set_ylabel("north (m)")
    ax[1].set_aspect("equal", adjustable="datalim")
    ax[1].grid(alpha=0.3)
    fig.suptitle(f"{name}: trajectory")
    fig.tight_layout()
    out.append(_save(fig, folder / f"{name}-trajectory.png"))
    plt.close(fig)

    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    ax[0].plot(t, np.degrees(tilt_from_vertical_rad(r.quat_body_to_ned_wxyz)),
               label="body X from vertical")
    ax[0].axhline(np.degrees(r.trim_tilt_rad), ls="--", lw=0.8, color="k",
                  label="hover trim tilt")
    ax[0].set_ylabel("deg")
    ax[0].legend()
    for j, c in enumerate("wxyz"):
        ax[1].plot(t, r.quat_body_to_ned_wxyz[:, j], label=f"q{c}")
    ax[1].set_ylabel("quaternion")
    ax[1].legend(ncol=4)
    for j, c in enumerate("pqr"):
        ax[2].plot(t, r.omega_body_radps[:, j], label=c)
    ax[2].set_ylabel("rad/s")
    ax[2].set_xlabel("t (s)")
    ax[2].legend(ncol=3)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"{name}: attitude and rates")
    fig.tight_layout()
    out.append(_save(fig, folder / f"{name}-attitude.png"))
    plt.close(fig)

    n_prop = sum(1 for s in r.input_labels if s.startswith("throttle"))
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for j in range(n_prop):
        ax[0].plot(t, r.inputs[:, j], label=r.input_labels[j])
    ax[0].set_ylabel("throttle")
    ax[0].legend()
    for j in range(n_prop, len(r.input_labels)):
        ax[1].plot(t, np.degrees(r.inputs[:, j]), label=r.input_labels[j].removesuffix("_rad"))
    ax[1].set_ylabel("deflection command (deg)")
    ax[1].set_xlabel("t (s)")
    ax[1].legend(ncol=2)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"{name}: controls")
    fig.tight_layout()
    out.append(_save(fig, folder / f"{name}-controls.png"))
    plt.close(fig)

    log = result.simulator.log()
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for j, c in enumerate("XYZ"):
        ax[0].plot(log["t_s"], log["aero_force_body_N"][:, j], label=f"F{c}")
        ax[1].plot(log["t_s"], log["aero_moment_body_Nm"][:, j], label=f"M{c}")
        ax[2].plot(log["t_s"], log["wind_ned_mps"][:, j], label="NED"[j])
    ax[0].set_ylabel("aero force, body (N)")
    ax[1].set_ylabel("aero moment, body (N m)")
    ax[2].set_ylabel("wind (m/s)")
    ax[2].set_xlabel("t (s)")
    for a in ax:
        a.legend(ncol=3)
        a.grid(alpha=0.3)
    fig.suptitle(f"{name}: aerodynamic and propulsive loads (database lookup), wind")
    fig.tight_layout()
    out.append(_save(fig, folder / f"{name}-forces.png"))
    plt.close(fig)
    return out
