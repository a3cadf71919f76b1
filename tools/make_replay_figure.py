"""The README's picture of the default replay view, drawn with matplotlib from an .rrd.

rerun's viewer cannot render headless here, so this draws the same entity data as the
default blueprint shows: it flies a real run (the ``takeoff-hover-land`` scenario on the
cached medium database, its designed controller in the loop), converts its log with
``twing_sim.replay.log_to_rrd`` (thrust from the database), reads the .rrd back with rerun's
reader (``replay.read_rrd``) and plots from what it read: on the left the 3-D view (ENU) --
the vehicle's meshes placed by the ``world/vehicle`` transform at four instants, elevons
rotated by their logged transforms, the trajectory line, the thrust and aero-force arrows
at the last instant --, on the right the position, Euler-angle, throttle/rpm and force
plots. It is not a screenshot of the viewer.

Run:  python tools/make_replay_figure.py [--scenario NAME] [--out docs/replay/default_view.png]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scipy.spatial.transform import Rotation  # noqa: E402

from scenarios.runner import run_scenario  # noqa: E402
from twing_sim.database import cache as aero_cache  # noqa: E402
from twing_sim.replay import recording as replay  # noqa: E402


def _mesh(rrd: dict, entity: str) -> np.ndarray:
    """(T, 3, 3) triangles of a static Mesh3D entity."""
    e = rrd[entity]
    verts = e["Mesh3D:vertex_positions"].reshape(-1, 3)
    return verts[e["Mesh3D:triangle_indices"].reshape(-1, 3)]


def _draw(rrd: dict, out: Path, names: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(14, 7.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    veh = rrd["world/vehicle"]
    t = veh["sim_time"] * 1e-9
    parts = [e for e in rrd if e.startswith("world/vehicle/") and "Mesh3D:vertex_positions" in
             rrd[e] and "/controls/" not in e]
    controls = [e for e in rrd if e.startswith("world/vehicle/controls/")]
    for k in np.linspace(0, len(t) - 1, 4).astype(int):
        rot = Rotation.from_quat(veh["Transform3D:quaternion"][k])  # xyzw, body -> ENU
        pos = veh["Transform3D:translation"][k]
        for e in parts:
            tri = rot.apply(_mesh(rrd, e).reshape(-1, 3)).reshape(-1, 3, 3) + pos
            color = np.array(rrd[e]["Mesh3D:albedo_factor"]).ravel()[0]
            rgba = [((int(color) >> s) & 255) / 255 for s in (24, 16, 8, 0)]
            ax.add_collection3d(Poly3DCollection(tri, facecolor=rgba, edgecolor="none"))
        for e in controls:
            c = rrd[e]
            hinge = Rotation.from_quat(c["Transform3D:quaternion"][k])
            local = hinge.apply(_mesh(rrd, e).reshape(-1, 3)) + c["Transform3D:translation"][0]
            tri = rot.apply(local).reshape(-1, 3, 3) + pos
            ax.add_collection3d(Poly3DCollection(tri, facecolor="tab:red", edgecolor="none"))
    path = rrd["world/vehicle"]["Transform3D:translation"]  # the path world/trajectory draws
    ax.plot(path[:, 0], path[:, 1], path[:, 2], "k-", lw=1.2, label="trajectory")
    k = len(t) - 1
    rot = Rotation.from_quat(veh["Transform3D:quaternion"][k])
    pos = veh["Transform3D:translation"][k]
    for e, color in ((f"world/vehicle/thrust/{p}", "tab:orange") for p in names["props"]):
        a = rrd[e]
        o, v = rot.apply(a["Arrows3D:origins"][k]) + pos, rot.apply(a["Arrows3D:vectors"][k])
        ax.quiver(*o, *v, color=color, lw=2)
    a = rrd["world/vehicle/aero_force"]
    ax.quiver(*pos, *rot.apply(a["Arrows3D:vectors"][k]), color="tab:purple", lw=2)
    ax.plot([], [], color="tab:orange", label="thrust")
    ax.plot([], [], color="tab:purple", label="aero force (total)")
    lo, hi = path.min(axis=0) - 1.2, path.max(axis=0) + 1.2
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(max(0.0, mid[2] - half), mid[2] + half)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("up (m)")
    ax.set_title("world (ENU): vehicle at " + ", ".join(
        f"{t[k]:.0f}" for k in np.linspace(0, len(t) - 1, 4).astype(int)) + " s")
    ax.legend(loc="upper left")
    ax.view_init(elev=15, azim=-35)
    plots = (("position_ned_m", "position NED (m)"), ("attitude/euler_zyx_deg",
             "Euler ZYX (deg)"), ("rpm", "rpm"), ("forces/thrust_N", "thrust (N)"))
    for i, (ent, title) in enumerate(plots):
        a = fig.add_subplot(4, 2, 2 * i + 2)
        e = rrd[f"plots/{ent}"]
        y = e["Scalars:scalars"].reshape(len(e["sim_time"]), -1)
        labels = [str(s) for s in np.ravel(e["SeriesLines:names"])]
        for j in range(y.shape[1]):
            a.plot(e["sim_time"] * 1e-9, y[:, j], label=labels[j] if j < len(labels) else "")
        a.set_title(title, fontsize=9)
        a.legend(fontsize=7, loc="best")
        a.grid(alpha=0.3)
    fig.axes[-1].set_xlabel("sim_time (s)")
    fig.suptitle(f"twing-sim replay: scenario {names['scenario']} (medium database), drawn "
                 "from the .rrd's entities with matplotlib (not a viewer screenshot)",
                 fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs/replay/default_view.png")
    ap.add_argument("--scenario", default="takeoff-hover-land")
    args = ap.parse_args()
    db = aero_cache.load_or_build("twing", grid="medium")
    sim = run_scenario(args.scenario, database=db).simulator
    with tempfile.TemporaryDirectory() as tmp:
        rrd = replay.read_rrd(replay.log_to_rrd(sim.log(), sim.vehicle, Path(tmp) / "r.rrd",
                                                database=db))
    _draw(rrd, args.out, {"props": sim.vehicle.propeller_names, "scenario": args.scenario})
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
