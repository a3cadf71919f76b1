"""Aero database lookup cost (twing_sim.database.lookup), float64, every control effect included.

One vehicle through the Python API (``AeroTables.forces``) and through the compiled kernel
(from Python, with numba's dispatch; from compiled code, what the simulator's compiled step
pays), and a batch of 10,000 vehicles (the API and ``lookup_kernel_parallel_into`` on all numba
threads, ``lookup_kernel_into`` on one). Random conditions over both regimes, all rates,
throttle_diff and every control surface deflected. The database is ``--db FILE`` or a
synthetic one of Table 4's ranges written in the file schema by the tests' generator
(tests/twing_sim/database/test_lookup.py). Prints a table, then one JSON line.

With ``--sizes 1,10,...,100000`` it sweeps the batch size instead: per size the Python API,
the kernel from Python on one thread and the parallel kernel on all numba threads, time per
call and per point (vehicle); a table, then one JSON line.

    python benchmarks/bench_lookup.py [--db FILE] [--seconds S] [--sizes N,N,...]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numba as nb
import numpy as np
from _timing import Column, print_sweep, seconds_per_call

from twing_sim.database.lookup import (
    PARALLEL_MIN_BATCH,
    AeroLoads,
    AeroTables,
    LookupInputs,
    flight_condition,
    lookup_kernel_into,
    lookup_kernel_parallel_into,
)

FT = 0.3048
D = np.pi / 180.0


@nb.njit  # not cached: a disk cache would not see edits of aero_tables' kernels
def _compiled_loop(tables, inputs, out, k):
    for _ in range(k):
        lookup_kernel_into(tables, inputs, out)


def _synthetic(folder: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.helpers.synthetic_database import LinearField, write_synthetic_db

    grids = {  # Table 4's ranges, 15 deg (low) and 5 deg (high) steps: 7,605 + 4,095 nodes
        "low": (np.arange(-10.0, 71.0, 10.0) * FT, np.arange(-90.0, 91.0, 15.0) * D,
                np.arange(-90.0, 91.0, 15.0) * D, np.array([0, 0.35, 0.55, 0.75, 1.0])),
        "high": (np.arange(70.0, 191.0, 20.0) * FT, np.arange(-10.0, 31.0, 5.0) * D,
                 np.arange(-30.0, 31.0, 5.0) * D, np.array([0, 0.15, 0.4, 0.7, 1.0])),
    }
    return write_synthetic_db(folder / "bench_db.nc", LinearField(), grids=grids)


def _inputs(tab: AeroTables, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    speed = rng.uniform(-3.0, 57.0, n)
    hi = speed > tab.V_top_low_mps
    a = np.where(hi, rng.uniform(-0.17, 0.52, n), rng.uniform(-1.5, 1.5, n))
    b = np.where(hi, rng.uniform(-0.5, 0.5, n), rng.uniform(-1.5, 1.5, n))
    vel = np.stack([speed * np.cos(a) * np.cos(b), speed * np.sin(b),
                    speed * np.sin(a) * np.cos(b)], -1)
    om = rng.normal(size=(n, 3)) * 0.5
    th = rng.uniform(0.2, 1.0, (n, len(tab.propellers)))
    de = rng.uniform(-0.4, 0.4, (n, len(tab.controls)))
    return vel, om, th, de


def _buffers(tab: AeroTables, n: int):
    """(velocity, rates, throttle, deflections, kernel inputs, kernel output) of n points."""
    vel, om, th, de = _inputs(tab, n)
    V, a, b = flight_condition(vel)
    inputs = LookupInputs(V, a, b, th.mean(1), *np.ascontiguousarray(om.T),
                          th[:, -1] - th[:, 0], np.ones(n), de)
    out = AeroLoads(np.empty((n, 3)), np.empty((n, 3)), np.empty(th.shape),
                    np.empty(th.shape), np.zeros(n, np.int64))
    return vel, om, th, de, inputs, out


def _callers(tab: AeroTables, vel, om, th, de, inputs, out) -> tuple:
    """``fn(k)`` making k calls: (Python API, kernel from Python, parallel kernel)."""
    tables = tab.kernel_tables

    def api(k):
        for _ in range(k):
            tab.forces(vel, om, th, de)

    def kernel_py(k):
        for _ in range(k):
            lookup_kernel_into(tables, inputs, out)

    def kernel_par(k):
        for _ in range(k):
            lookup_kernel_parallel_into(tables, inputs, out)

    return api, kernel_py, kernel_par


def _size_sweep(tab: AeroTables, sizes: list[int], seconds: float) -> int:
    """Lookup cost per batch size (module docstring); prints the table and the JSON line."""
    rows = []
    for n in sizes:
        api, kernel_py, kernel_par = _callers(tab, *_buffers(tab, n))

        row = {"n": n}
        for key, fn in (("python_api", api), ("kernel_one_thread", kernel_py),
                        ("kernel_parallel", kernel_par)):
            fn(1)
            sec = seconds_per_call(fn, seconds)
            row[f"{key}_us_per_call"] = round(sec * 1e6, 3)
            row[f"{key}_us_per_point"] = round(sec * 1e6 / n, 4)
        rows.append(row)
    threads = nb.get_num_threads()
    print_sweep(f"Aero lookup vs batch size, float64, every control effect (parallel: {threads} "
                f"numba threads; the API goes parallel from N = {PARALLEL_MIN_BATCH})",
                [Column("N", "n", 7),
                 Column("API/call", "python_api_us_per_call", 10, ".2f", unit=" us"),
                 Column("API/point", "python_api_us_per_point", 9, ".3f", unit=" us"),
                 Column("1 thread/point", "kernel_one_thread_us_per_point", 13, ".3f",
                        unit=" us"),
                 Column("parallel/point", "kernel_parallel_us_per_point", 13, ".3f",
                        unit=" us")],
                rows, "lookup_size_sweep",
                {"sizes": rows, "threads": threads, "parallel_min_batch": PARALLEL_MIN_BATCH},
                indent="  ")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="database file (default: a synthetic one)")
    ap.add_argument("--seconds", type=float, default=1.0, help="timing budget per figure")
    ap.add_argument("--sizes", type=lambda s: [int(x) for x in s.split(",")],
                    help="sweep the batch size instead (e.g. 1,10,100,1000,10000,100000)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tab = AeroTables.load(args.db or _synthetic(Path(tmp)))
    if args.sizes:
        return _size_sweep(tab, args.sizes, args.seconds)
    tables = tab.kernel_tables
    nodes = sum(d.shape[0] for d in tab.data.values())
    rows, figures = [], {}
    for n in (1, 10_000):
        buffers = _buffers(tab, n)
        inputs, out = buffers[4:]
        _compiled_loop(tables, inputs, out, 1)
        api, kernel_py, kernel_par = _callers(tab, *buffers)

        def kernel_jit(k, inputs=inputs, out=out):
            _compiled_loop(tables, inputs, out, k)

        cases = [("python_api", "Python API (forces)", api),
                 ("kernel_from_python", "kernel from Python", kernel_py),
                 ("kernel_from_compiled", "kernel from compiled code", kernel_jit)]
        if n > 1:
            cases.insert(2, ("kernel_parallel", "parallel kernel", kernel_par))
        for key, name, fn in cases:
            fn(1)
            sec = seconds_per_call(fn, args.seconds)
            rows.append((name, n, sec))
            figures[f"{key}_N{n}_us" if n == 1 else f"{key}_N{n}_ms"] = round(
                sec * 1e6 if n == 1 else sec * 1e3, 3)
    figures["threads"] = nb.get_num_threads()
    print(f"Aero lookup: {nodes:,} nodes, {tab.data['low'].shape[1]} channels per node, "
          f"{len(tab.controls)} controls x {tab.deflection_rad.size} deflections, float64")
    print(f"  {'path':<27} {'N':>6} {'per call':>12} {'per vehicle':>12}")
    for name, n, s in rows:
        print(f"  {name:<27} {n:>6} {s * 1e6:>9.2f} us {s * 1e6 / n:>9.3f} us")
    print(f"  (N >= {PARALLEL_MIN_BATCH}: Python API and parallel kernel on "
          f"{nb.get_num_threads()} numba threads)")
    print("  targets: <= 20 us for one vehicle through the Python API, <= 4 ms for N = 10,000 "
          "(issue 17; was 5 ms)")
    print(json.dumps({"benchmark": "lookup", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
