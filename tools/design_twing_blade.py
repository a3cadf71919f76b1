"""Size the T-wing demonstrator's blade to reproduce the paper's hover point (calibration).

The paper (Sec. II, Figs. 8-9) gives the demonstrator hovering vertically in a 20 ft/s
crosswind at throttle 0.57: 1935 ft lbf/s (2.62 kW) per propeller at 5325 rpm, each
propeller carrying half the 29.48 kg weight (144.6 N). It gives neither the blade nor the
engine curve, so this script designs a blade that meets that point with the shipped solver:

* planform: linear taper c/R = c_root (1 - k (r/R - 0.15)/0.85), rounded tip at r/R = 1;
* twist: constant geometric pitch P_g plus a uniform offset, beta = atan(P_g / (2 pi r)) + d;
  P_g = 0.55 D is a compromise toward cruise (a pure hover twist would windmill above
  ~35 m/s), so the hover figure of merit comes out near the paper's implied 0.75;
* c_root and d are solved (scipy.optimize.fsolve) for T = 144.6 N and P = 2620 W at 5325
  rpm, V = 6.096 m/s in the disc plane (alpha = 90 deg), sea-level density.

Run:  python tools/design_twing_blade.py          (writes twing_sim/vehicle/data/twing_blade.csv)
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import fsolve

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aero import propeller as P  # noqa: E402
from aero.geometry import BladeTable  # noqa: E402
from twing_sim.vehicle.model import load_vehicle  # noqa: E402

TARGET_THRUST_N = 29.48 * 9.80665 / 2.0  # half the weight (Table 2)
TARGET_POWER_W = 1935.0 * 1.3558179483  # 1935 ft lbf/s (paper Sec. II) in W
RPM = 5325.0
CROSSWIND_MPS = 6.096  # 20 ft/s
PITCH_OVER_D = 0.55
TAPER = 0.45
R_R = np.round(np.linspace(0.15, 1.0, 18), 4)


def blade(c_root: float, offset_rad: float, diameter_m: float) -> BladeTable:
    c = c_root * (1.0 - TAPER * (R_R - 0.15) / 0.85)
    c[-1] *= 0.5  # rounded tip
    beta = np.arctan(PITCH_OVER_D * diameter_m / (2 * np.pi * R_R * diameter_m / 2)) + offset_rad
    return BladeTable(R_R, c, beta)


def hover_point(c_root: float, offset_rad: float) -> tuple[float, float]:
    prop = load_vehicle("twing").aero.propellers[1]
    prop = dataclasses.replace(prop, blade=blade(c_root, offset_rad, prop.diameter_m))
    sol = P.solve(P.discretise(prop), P.flight_condition_velocity(CROSSWIND_MPS, np.pi / 2, 0.0),
                  rpm=RPM)
    return float(sol.thrust_N[0]), float(sol.power_W[0])


def main() -> None:
    def residual(x):
        t, p = hover_point(x[0], np.radians(x[1]))
        return [t / TARGET_THRUST_N - 1.0, p / TARGET_POWER_W - 1.0]

    c_root, offset_deg = fsolve(residual, [0.16, -4.0], xtol=1e-10)
    t, p = hover_point(c_root, np.radians(offset_deg))
    b = blade(c_root, np.radians(offset_deg), 0.635)
    lines = [
        "# T-wing demonstrator blade (25 in, 2 blades, fixed pitch): a DESIGN, not a measurement.",
        "# The paper (Table 2, Sec. II) gives neither blade nor engine curve; this blade is",
        "# sized by tools/design_twing_blade.py (linear taper, constant geometric pitch "
        f"{PITCH_OVER_D:.2f} D plus",
        f"# an offset of {offset_deg:.3f} deg, root c/R {c_root:.4f}) to reproduce the paper's "
        "hover point in a 20 ft/s crosswind:",
        f"# 5325 rpm -> {t:.1f} N (half of 29.48 kg weight) for {p:.0f} W (1935 ft lbf/s). "
        "Calibration, not validation.",
        "# Columns as the UIUC layout: r/R, c/R (chord over tip radius), beta (deg, to the plane "
        "of rotation).",
        "r_R,c_R,beta_deg",
    ]
    lines += [f"{r:.4f},{c:.4f},{np.degrees(bt):.3f}" for r, c, bt in
              zip(b.r_R, b.c_R, b.beta_rad, strict=True)]
    out = ROOT / "twing_sim/vehicle/data/twing_blade.csv"
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"c_root/R = {c_root:.4f}, offset = {offset_deg:.3f} deg: T = {t:.2f} N, P = {p:.1f} W")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
