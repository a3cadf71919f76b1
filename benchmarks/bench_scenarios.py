"""Every shipped scenario: verdict, flight wall-clock time, real-time factor, set-up time.

The real-time factor is simulated seconds over the flight loop's wall-clock seconds (plant
steps, controller updates, faults, set-points); the set-up (database load, trim, controller
design from the linearisations) is reported apart. Median of ``--repeats`` runs per scenario,
on the cached medium-grid database (``--db FILE`` for another; ``--test-db`` for the tests'
coarse one). Prints a table, then one JSON line.

    python benchmarks/bench_scenarios.py [--repeats N] [--db FILE | --test-db]
"""

from __future__ import annotations

import argparse
import json
import statistics

from scenarios.runner import run_scenario
from scenarios.spec import list_scenarios
from twing_sim.database import cache as aero_cache

TARGET_REALTIME_FACTOR = 50.0  # issue: every scenario >= 50x real time on this machine


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--db")
    ap.add_argument("--test-db", action="store_true")
    args = ap.parse_args()
    db = aero_cache.test_database() if args.test_db else (
        args.db or aero_cache.load_or_build("twing", grid="medium"))
    figures, rows = {}, []
    for name in list_scenarios():
        runs = [run_scenario(name, database=db) for _ in range(args.repeats)]
        rtf = statistics.median(r.realtime_factor for r in runs)
        setup = statistics.median(r.setup_seconds for r in runs)
        wall = statistics.median(r.seconds for r in runs)
        rows.append((name, runs[0].passed, runs[0].sim_seconds, wall, rtf, setup))
        figures[f"{name}_realtime_factor"] = round(rtf, 1)
        figures[f"{name}_setup_s"] = round(setup, 2)
        figures[f"{name}_passed"] = bool(runs[0].passed)
    print(f"{'scenario':<26s} {'verdict':>7s} {'sim s':>7s} {'wall s':>7s} {'x real':>7s} "
          f"{'set-up s':>8s}")
    for name, ok, sim_s, wall, rtf, setup in rows:
        print(f"{name:<26s} {'pass' if ok else 'FAIL':>7s} {sim_s:7.1f} {wall:7.2f} {rtf:7.1f} "
              f"{setup:8.2f}")
    worst = min(r[4] for r in rows)
    print(f"slowest: {worst:.1f}x real time (target >= {TARGET_REALTIME_FACTOR:g}x)")
    figures["min_realtime_factor"] = round(worst, 1)
    print(json.dumps({"benchmark": "bench_scenarios", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
