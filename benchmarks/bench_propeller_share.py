"""The propellers' share of the database build: runs of conditions as a build worker solves them.

Solves ``--runs`` runs of ``--n`` conditions of an envelope in ``aero.database.solve_order``
(each run from its offset, one ``SolveCache`` per run, as one build task) with
``aero.database.solve_task`` (one numba and one BLAS thread, as in a build), and counts what the
propeller kernel does: its CPU time, its calls, its element solves (disc solves x elements)
and their residual evaluations (``Outputs.n_evals``): counts exact, unlike the times on a
shared machine. The first condition is solved once before timing (compiling on a cold cache).

    python benchmarks/bench_propeller_share.py [--envelope default] [--grid medium]
        [--n 100] [--offsets 1500,3000,4500]

Prints a table, then as its last line one JSON object:
{"benchmark": "propeller_share", "figures": {...}, "peer": null}
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aero import database as D  # noqa: E402
from aero import propeller as P  # noqa: E402
from aero.cases import CaseSettings  # noqa: E402
from aero.envelope import plan  # noqa: E402
from aero.threads import configure as configure_threads  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envelope", default="default")
    ap.add_argument("--grid", default="medium")
    ap.add_argument("--n", type=int, default=100, help="conditions per run")
    ap.add_argument("--offsets", default="1500,3000,4500",
                    help="first condition of each run, in solve order")
    ap.add_argument("--model", default="default", choices=P.MODEL_FORMS)
    args = ap.parse_args(argv)
    configure_threads()
    from twing_sim.database.cache import load_envelope
    from twing_sim.vehicle.model import load_vehicle

    geometry = load_vehicle("twing").aero
    env = load_envelope(args.envelope).envelope
    settings = CaseSettings(grid=args.grid, deflections_rad=tuple(env.deflections_rad),
                            model=args.model)
    conditions = plan(env).conditions
    order, _ = D.solve_order(geometry, conditions)
    conditions = conditions[order]
    counts = {"kernel_s": 0.0, "calls": 0, "elements": 0, "evaluations": 0}
    inner = P._run_kernel

    def counted(model, *a):
        t0 = time.process_time()
        out = inner(model, *a)
        counts["kernel_s"] += time.process_time() - t0
        counts["calls"] += 1
        counts["elements"] += int(out.n_solves.sum()) * model.n_radial * model.n_azimuth
        counts["evaluations"] += int(out.n_evals.sum())
        return out

    P._run_kernel = counted
    axis = D.deflection_axis(geometry, settings)
    D.solve_task(D.Job("warm-up", geometry, settings, axis), conditions[:1])
    counts.update(kernel_s=0.0, calls=0, elements=0, evaluations=0)
    cpu, n = 0.0, 0
    for start in (int(s) for s in args.offsets.split(",")):
        run = conditions[start:start + args.n]
        t0 = time.process_time()
        D.solve_task(D.Job(f"run-{start}", geometry, settings, axis), run)
        cpu += time.process_time() - t0
        n += len(run)
    figures = {"conditions": n, "cpu_ms_per_condition": round(cpu / n * 1e3, 2),
               "propeller_kernel_cpu_ms_per_condition": round(counts["kernel_s"] / n * 1e3, 2),
               "propeller_kernel_calls_per_condition": round(counts["calls"] / n, 2),
               "element_solves_per_condition": round(counts["elements"] / n, 1),
               "residual_evaluations_per_condition": round(counts["evaluations"] / n, 1)}
    print(f"Propellers' share: {args.envelope} envelope, {args.grid} grid, model {args.model}, "
          f"runs of {args.n} from {args.offsets} (solve order), one thread")
    width = max(len(k) for k in figures)
    for k, v in figures.items():
        print(f"  {k:<{width}}  {v}")
    print(json.dumps({"benchmark": "propeller_share", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
