"""Rigid-body RK4 kernel throughput (twing_sim.plant.rigid_body.rk4_step_into), demonstrator mass
properties, random states and constant loads.

Two ways of stepping: from Python (one compiled call per step: includes numba's dispatch,
what a Python-driven loop pays) and from compiled code (a jitted loop calling the kernel, what
the simulator's single compiled step will pay). Prints a table, then one JSON line.

    python benchmarks/bench_rigid_body.py [--seconds S]
"""

from __future__ import annotations

import argparse
import json

import numba as nb
import numpy as np
from _timing import seconds_per_call

from twing_sim.plant import quaternion as Q
from twing_sim.plant import rigid_body as rb
from twing_sim.vehicle.model import load_vehicle


@nb.njit  # not cached: a disk cache would not see edits of rigid_body's kernels
def _compiled_loop(x, dt, f, m, h, params, steps):
    for _ in range(steps):
        rb.rk4_step_into(x, dt, f, m, h, params, x)
    return x


def _inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = rb.pack_state(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                      Q.quat_normalize(rng.normal(size=(n, 4))), 0.1 * rng.normal(size=(n, 3)))
    f, m, h = (rng.normal(size=(n, 3)) for _ in range(3))
    return np.atleast_2d(x), f, m, h


def _rate(fn, seconds: float) -> float:
    """Calls of fn() per second (median of 5 blocks of about seconds/5)."""
    return 1.0 / seconds_per_call(fn, seconds)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="timing budget per figure")
    args = ap.parse_args()
    params = rb.RigidBodyParams.from_vehicle(load_vehicle("twing")).kernel_args()
    dt = 0.004
    figures = {}
    rows = []
    for n in (1, 1024):
        x, f, m, h = _inputs(n)
        rb.rk4_step_into(x, dt, f, m, h, params, x)
        _compiled_loop(x, dt, f, m, h, params, 1)

        def python_loop(k, x=x, f=f, m=m, h=h):
            step = rb.rk4_step_into
            for _ in range(k):
                step(x, dt, f, m, h, params, x)

        def compiled(k, x=x, f=f, m=m, h=h):
            _compiled_loop(x, dt, f, m, h, params, k)

        py = _rate(python_loop, args.seconds)
        jit = _rate(compiled, args.seconds)
        figures[f"python_loop_N{n}_vehicle_steps_per_s"] = round(py * n, 1)
        figures[f"compiled_loop_N{n}_vehicle_steps_per_s"] = round(jit * n, 1)
        rows.append((n, py, py * n, jit, jit * n))
    print("Rigid-body RK4 (rk4_step_into, in place, dt = 4 ms, constant loads)")
    print(f"  {'N':>5}  {'Python calls/s':>15}  {'veh-steps/s':>13}  {'compiled steps/s':>17}"
          f"  {'veh-steps/s':>13}")
    for n, py, pyv, jit, jitv in rows:
        print(f"  {n:>5}  {py:>15,.0f}  {pyv:>13,.0f}  {jit:>17,.0f}  {jitv:>13,.0f}")
    print("  targets for the whole simulator step: >= 66,000 steps/s (N = 1, from Python), "
          ">= 300,000 vehicle-steps/s (N = 1024)")
    print(json.dumps({"benchmark": "rigid_body", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
