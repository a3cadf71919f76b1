"""Figures of an aero database (paper Sec. V.C, Figs. 26-28).

* Fig. 26: body X force against alpha, one line per airspeed, at throttle 0.4, 0.6, 0.8, 1.0;
* Fig. 27: body Z force, the same layout;
* Fig. 28: the elevons' pitching-moment derivative dM_y/d(delta) (both elevons together,
  central difference at the smallest tabulated deflection) against alpha.
Values at sea-level density, beta = 0, low-speed regime (V up to 70 ft/s) and high-speed
regime side by side; throttles between the stored ones are interpolated linearly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aero.plotting.propeller import _figure, _save_png

THROTTLES = (0.4, 0.6, 0.8, 1.0)
_FT = 0.3048


def _at_throttle(da, regime: str, throttle: float):
    """``da`` at beta = 0 (nearest node) and a throttle interpolated linearly, clamped."""
    beta = f"beta_{regime}"
    tau = f"throttle_{regime}"
    da = da.sel({beta: 0.0}, method="nearest")
    t = float(np.clip(throttle, da[tau].min(), da[tau].max()))
    return da.interp({tau: t})


def _elevon_derivative(ds, regime: str):
    """dM_y/d(delta) of the elevons together, N m/rad (V, alpha, beta, throttle)."""
    ctrl = [str(c) for c in ds["control"].values if "elevon" in str(c)]
    defl = ds["deflection"].values
    d = float(np.min(defl[defl > 0]))
    dm = ds[f"control_dmoment_{regime}"].sel(axis="y", control=ctrl).sum("control")
    return (dm.sel(deflection=d, method="nearest") - dm.sel(deflection=-d, method="nearest")) / (
        2 * d)


def plot_database(path, out_dir, ds=None) -> list[Path]:
    """Write Figs. 26-28 of the database at ``path`` (``ds``: the file already opened with
    ``aero.database.open_database``) into ``out_dir``; return the paths."""
    from aero.database import open_database  # noqa: PLC0415

    ds = open_database(path) if ds is None else ds
    out = Path(out_dir)
    quantities = (
        ("fig26_body_x_force.png", "body X force [N]",
         lambda reg: ds[f"force_viscous_{reg}"].sel(axis="x"), "Fig. 26: body X force"),
        ("fig27_body_z_force.png", "body Z force [N]",
         lambda reg: ds[f"force_viscous_{reg}"].sel(axis="z"), "Fig. 27: body Z force"),
        ("fig28_elevon_pitch_derivative.png", "dM_y/d(delta_elevons) [N m/rad]",
         lambda reg: _elevon_derivative(ds, reg),
         "Fig. 28: pitching moment due to elevon deflection"),
    )
    paths = []
    for name, label, get, title in quantities:
        fig = _figure(3.2 * len(THROTTLES), 6.2)
        axes = fig.subplots(2, len(THROTTLES), sharey="row", squeeze=False)
        for row, reg in enumerate(("low", "high")):
            da = get(reg)
            for col, tau in enumerate(THROTTLES):
                ax = axes[row][col]
                sub = _at_throttle(da, reg, tau)
                alpha = np.degrees(sub[f"alpha_{reg}"].values)
                for v in sub[f"V_{reg}"].values:
                    ax.plot(alpha, sub.sel({f"V_{reg}": v}).values, marker=".",
                            label=f"{v:.1f} m/s ({v / _FT:.0f} ft/s)")
                ax.set_title(f"{reg} speed, throttle {tau:g}", fontsize=9)
                ax.set_xlabel("alpha [deg]")
                ax.grid(True, alpha=0.3)
            axes[row][0].set_ylabel(label)
            axes[row][-1].legend(fontsize=6, loc="best")
        fig.suptitle(f"{title} (beta = 0, sea level) - {Path(path).name}")
        paths.append(_save_png(fig, out / name))
    return paths
