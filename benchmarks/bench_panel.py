"""Panel-method cost per flight condition: every load case of one condition.

The demonstrator at the paper's hover point (20 ft/s crosswind, throttle 0.57) and in
cruise, on the coarse, medium and fine grids: mesh, influence matrices, one LU, the
fundamental + 8 auxiliary flow cases + every control surface at its tabulated deflections,
viscous corrections. The propeller solutions are included; the "w/o props" column subtracts
them, timed alone as ``solve_condition`` makes them (``aero.propeller_cache.solve_shared``,
canonical azimuth frame, the mirror pair as one rotor, a fresh cache per condition).
Median of ``--repeat`` runs after a warm-up, on the
threads numba and BLAS are given (``NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1`` for one core;
by default numba's threads, with the solver's BLAS on one thread and idle OpenMP threads
asleep: ``aero.threads``; the JSON's ``threads`` says what ran).
Targets (issue: panel method): medium <= 25 ms per condition on one core, fine <= 1 s.
The panel system alone (CPU): a fresh one (the mesh's wake-free block factored, then the
wake's Schur complement: what a condition with a mesh of its own pays) and one more wake
direction on the same mesh (the wake mirrored in z: alpha -> -alpha, as the database build's
conditions that share a mesh do): ``*_system_cpu_ms`` and ``*_system_shared_mesh_cpu_ms``.

    python benchmarks/bench_panel.py [--repeat 5] [--grids coarse,medium,fine]

Prints a table, then as its last line one JSON object:
{"benchmark": "panel", "figures": {...}, "peer": null}

With ``--threads-ab ROUNDS`` it compares instead the default threads with one thread (issue
17: the default must never be slower), in one process so that the machine's swings between
processes cancel: each round solves both conditions on the medium grid on numba's default
thread count, then on one (``numba.set_num_threads(1)``; the solver's BLAS runs on one thread
either way); ``--busy N`` starts N busy-looping processes beside it first (the load of other
work). A table of medians and of the median paired ratio default / one, then one JSON line:
{"benchmark": "panel_threads", "figures": {...}, "peer": "one thread"}

    python benchmarks/bench_panel.py --threads-ab 15 [--busy 0|1|2|3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aero import propeller as P  # noqa: E402
from aero.cases import (  # noqa: E402
    CaseSettings,
    FlightCondition,
    SolveCache,
    _flow_perturbations,
    solve_condition,
)
from aero.panel import PanelSystem  # noqa: E402
from aero.propeller_cache import PropellerCache, mirror_partners, solve_shared  # noqa: E402
from aero.threads import configure as configure_threads  # noqa: E402
from twing_sim.vehicle.model import load_vehicle  # noqa: E402

CONDITIONS = {"hover_crosswind": FlightCondition(6.096, np.radians(90.0), 0.0, 0.57),
              "cruise": FlightCondition(30.0, np.radians(3.0), np.radians(2.0), 0.5)}


def median_time(fn, repeat: int) -> tuple[float, float]:
    """Median wall and process (CPU) seconds of ``fn`` after a warm-up; on a machine shared
    with other work the CPU time is the better figure of one core's cost."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--grids", default="coarse,medium,fine")
    ap.add_argument("--threads-ab", type=int, default=0, metavar="ROUNDS",
                    help="compare the default threads with one thread instead (module doc)")
    ap.add_argument("--busy", type=int, default=0,
                    help="with --threads-ab: busy-looping processes beside it")
    args = ap.parse_args(argv)
    configure_threads()  # before the first parallel kernel: idle OpenMP threads asleep
    if args.threads_ab:
        return threads_ab(args.threads_ab, args.busy)
    geom = load_vehicle("twing").aero
    models = tuple(P.discretise(p) for p in geom.propellers)
    figures, rows, systems = {}, [], []
    for cname, cond in CONDITIONS.items():
        vel, rates, tau, _, _ = _flow_perturbations(cond, CaseSettings(), len(models),
                                                 np.array([p.position_m[1] for p in
                                                           geom.propellers]))
        def props(vel=vel, tau=tau, rates=rates):
            cache = PropellerCache()
            return [solve_shared(m, vel, throttle=tau[:, i], omega_body_radps=rates,
                                 cg_m=geom.cg_m, cache=cache, mirror_of=partner)
                    for i, (m, partner) in enumerate(zip(models, mirror_partners(models),
                                                         strict=True))]

        t_prop, c_prop = median_time(props, args.repeat)
        for grid in args.grids.split(","):
            st = CaseSettings(grid=grid)
            res = solve_condition(geom, cond, st, models)
            t, c = median_time(lambda st=st, cond=cond: solve_condition(geom, cond, st, models),
                               args.repeat)
            rows.append((cname, grid, res.n_panels, len(res.case_names), t * 1e3,
                         (t - t_prop) * 1e3, c * 1e3, (c - c_prop) * 1e3))
            figures[f"{cname}_{grid}_ms_per_condition"] = round(t * 1e3, 2)
            figures[f"{cname}_{grid}_panel_only_ms"] = round((t - t_prop) * 1e3, 2)
            figures[f"{cname}_{grid}_cpu_ms_per_condition"] = round(c * 1e3, 2)
            figures[f"{cname}_{grid}_cpu_panel_only_ms"] = round((c - c_prop) * 1e3, 2)
            figures[f"{grid}_panels"] = res.n_panels
            cache = SolveCache()
            solve_condition(geom, cond, st, models, cache=cache)
            (key, (mesh, system)), = cache.systems.items()
            wake, other = np.array(key[3]), np.array(key[3]) * [1.0, 1.0, -1.0]
            _, c_fresh = median_time(lambda m=mesh, w=wake: PanelSystem.build(m, w),
                                     args.repeat)
            _, c_shared = median_time(lambda m=mesh, w=other, s=system.shared:
                                      PanelSystem.build(m, w, s), args.repeat)
            figures[f"{cname}_{grid}_system_cpu_ms"] = round(c_fresh * 1e3, 2)
            figures[f"{cname}_{grid}_system_shared_mesh_cpu_ms"] = round(c_shared * 1e3, 2)
            systems.append((cname, grid, c_fresh * 1e3, c_shared * 1e3))
        figures[f"{cname}_propellers_ms"] = round(t_prop * 1e3, 2)
        figures[f"{cname}_propellers_cpu_ms"] = round(c_prop * 1e3, 2)
    print("Panel method: all load cases of one flight condition (medians; wall, and CPU time "
          "of this process)")
    print(f"  {'condition':<16} {'grid':<7} {'panels':>6} {'cases':>5} {'total ms':>9} "
          f"{'w/o props ms':>12} {'cpu ms':>8} {'cpu w/o props':>13}")
    for c, g, n, k, t, tp, ct, ctp in rows:
        print(f"  {c:<16} {g:<7} {n:>6d} {k:>5d} {t:>9.1f} {tp:>12.1f} {ct:>8.1f} {ctp:>13.1f}")
    print("  targets: medium <= 25 ms per condition on one core; fine <= 1 s")
    print("Panel system alone (CPU ms): fresh (mesh block + wake) / one more wake on the mesh")
    for c, g, fresh, shared in systems:
        print(f"  {c:<16} {g:<7} {fresh:>9.1f} {shared:>9.1f}")
    import numba
    from threadpoolctl import threadpool_info

    blas = sorted({d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"})
    threads = {"numba": numba.get_num_threads(), "blas_outside_solver": blas,
               "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY")}
    print(f"  threads: {threads}")
    print(json.dumps({"benchmark": "panel", "figures": figures, "threads": threads,
                      "peer": None}))
    return 0


def threads_ab(rounds: int, busy: int) -> int:
    """``--threads-ab``: default threads vs one thread, interleaved in this process."""
    import subprocess

    import numba

    geom = load_vehicle("twing").aero
    models = tuple(P.discretise(p) for p in geom.propellers)
    st = CaseSettings(grid="medium")
    default = numba.get_num_threads()
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    try:
        for cond in CONDITIONS.values():  # compiled and warm on both counts
            for n in (default, 1):
                numba.set_num_threads(n)
                solve_condition(geom, cond, st, models)
        wall = {(c, n): [] for c in CONDITIONS for n in (default, 1)}
        for _ in range(rounds):
            for n in (default, 1):
                numba.set_num_threads(n)
                for cname, cond in CONDITIONS.items():
                    t0 = time.perf_counter()
                    solve_condition(geom, cond, st, models)
                    wall[(cname, n)].append(time.perf_counter() - t0)
        load = os.getloadavg()[0]
    finally:
        numba.set_num_threads(default)
        for proc in procs:
            proc.kill()
            proc.wait()
    figures = {"rounds": rounds, "busy_processes": busy, "numba_threads": default,
               "load_average_1min": round(load, 2)}
    print(f"Panel method, medium grid: {default} numba threads (default) vs 1, {rounds} "
          f"interleaved rounds in one process, {busy} busy processes beside (load {load:.1f})")
    print(f"  {'condition':<16} {'default ms':>10} {'one ms':>8} {'default/one':>11}")
    for cname in CONDITIONS:
        d, o = wall[(cname, default)], wall[(cname, 1)]
        ratio = statistics.median(a / b for a, b in zip(d, o, strict=True))
        figures[f"{cname}_default_ms"] = round(1e3 * statistics.median(d), 1)
        figures[f"{cname}_one_ms"] = round(1e3 * statistics.median(o), 1)
        figures[f"{cname}_default_over_one"] = round(ratio, 3)
        print(f"  {cname:<16} {1e3 * statistics.median(d):>10.1f} "
              f"{1e3 * statistics.median(o):>8.1f} {ratio:>11.2f}")
    print("  target (issue 17): default / one <= 1 (never slower)")
    print(json.dumps({"benchmark": "panel_threads", "figures": figures,
                      "peer": "one thread"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
