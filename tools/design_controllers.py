"""Design the controllers from the plant's trim + linearisation and document what they reach.

For the hover schedule (crosswinds 0..8 m/s) and the flight schedule (0..30 m/s level
flight): the trim, the slowest closed-loop pole, the least damping ratio and, per virtual
input, the loop-at-the-input gain and phase margins (that loop broken, the others closed).
Writes ``docs/controllers.md`` (atomically) and prints the same tables.

    python tools/design_controllers.py [--database FILE] [--out docs/controllers.md]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from controllers.design import design_flight_schedule, design_hover_schedule
from controllers.mixer import VIRTUAL_INPUTS
from twing_sim.database import cache as aero_cache
from twing_sim.database.lookup import AeroTables
from twing_sim.sim.trim import PlantModel, linearize
from twing_sim.vehicle.model import load_vehicle


def _fmt(v, spec=".1f"):
    return "∞" if v is None else format(v, spec)


def _rows(schedule, label):
    lines = [f"| {label} | pitch (deg) | throttle | slowest pole (1/s) | least damping | "
             + " | ".join(f"{n} GM/PM" for n in VIRTUAL_INPUTS[:5]) + " |",
             "|" + "---|" * (5 + 5)]
    for p in schedule.points:
        poles = p.poles
        slow = float(np.max(poles.real))
        osc = poles[np.abs(poles.imag) > 1e-6]
        zeta = float(np.min(-osc.real / np.abs(osc))) if len(osc) else 1.0
        margins = " | ".join(
            f"{_fmt(p.margins[n]['gain_margin_dB'])} dB / {_fmt(p.margins[n]['phase_margin_deg'])}°"
            for n in VIRTUAL_INPUTS[:5])
        pitch = math.degrees(p.trim.pitch_from_horizontal_rad)
        lines.append(f"| {p.schedule_value:g} | {pitch:.1f} | {np.mean(p.trim.inputs[:2]):.3f}"
                     f" | {slow:.3f} | {zeta:.2f} | {margins} |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--database", type=Path, help="aero database (default: cached medium)")
    ap.add_argument("--out", type=Path, default=Path("docs/controllers.md"))
    args = ap.parse_args()
    vehicle = load_vehicle("twing")
    db = args.database or aero_cache.load_or_build(vehicle, grid="medium")
    model = PlantModel.from_parts(vehicle, AeroTables.load(db))
    hover = design_hover_schedule(model, vehicle)
    flight = design_flight_schedule(model, vehicle)
    eig = np.linalg.eigvals(linearize(model, hover.points[0].trim).A)
    eig = eig[np.lexsort((eig.imag, eig.real))]
    text = [
        "# Controllers: design and what it reaches",
        "",
        "Made by `python tools/design_controllers.py` from the cached medium-grid database",
        f"(`{Path(db).name}`). The gains are designed, not tuned by hand: each design point",
        "is a trim of the plant (`twing_sim.sim.trim`), its numerical linearisation "
        "(12-state error",
        "dynamics in the path frame) written in the mixer's six virtual inputs and augmented",
        "with the actuator lags (engine 0.15 s, servos 8 Hz) and the position integrators, and",
        "an LQR (`lqr_gain`: python-control's `lqr`, computed the same way without importing",
        "it) with Bryson weights (`controllers/design.py`: `HoverWeights`,",
        "`FlightWeights`). The run-time law (`controllers/lqr.py`) interpolates K and the trim",
        "along the schedule (crosswind for hover, airspeed in flight).",
        "",
        "Margins: loop broken at one virtual input, the other loops closed (GM: the gain",
        "reduction to instability, dB, ∞ when none; PM in degrees). `rudder_diff` has no",
        "effect worth a gain and is left out.",
        "",
        "## Open-loop hover (still air): eigenvalues of the 12-state linearisation",
        "",
        "| re (1/s) | im (1/s) |", "|---|---|",
        *[f"| {e.real:.4f} | {e.imag:.4f} |" for e in eig],
        "",
        "## Hover schedule (crosswind onto the belly, m/s)",
        "",
        *_rows(hover, "wind (m/s)"),
        "",
        "## Flight schedule (level flight, the transition corridor; V = 0 is hover)",
        "",
        *_rows(flight, "V (m/s)"),
        "",
    ]
    out = "\n".join(text)
    print(out)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(out, encoding="utf-8")
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
