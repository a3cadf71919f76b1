"""Simulator step throughput (twing_sim.Simulator) beside JSBSim's c172x, in the same run.

Peer: the JSBSim Python package (``pip install '.[bench]'``), its shipped Cessna 172
``c172x`` (``jsbsim.get_default_root_dir()``), trimmed in level flight at 3,000 ft and
100 kt, engine running, stepped by ``fdm.run()`` (one call per step, dt = 1/120 s) and
still flying at the end (``altitude_ft_after``).
twing-sim: the ``twing`` vehicle on an aero database (``--db FILE``, default the test
suite's, coarse grid: the lookup cost per step is the same multilinear interpolation on
any grid), hovering 50 m up in a 5 m/s wind with moderate Dryden turbulence at dt = 4 ms,
throttle 0.57, elevons and rudders deflected (every control table is read): full aero
lookup, engines, actuators, wind, ground check, every step recorded in the log. Ways
of stepping: one ``sim.step(commands)`` per step from Python (what a closed loop in Python
pays); ``sim.run(n)`` (steps inside one compiled call); a batch of 1,024 vehicles through
``run(n)`` (numba threads: ``NUMBA_NUM_THREADS``). The runs restart from the same state every
``RESTART_STEPS`` steps (4 s: the untrimmed vehicle is still in the air; it would reach the
ground after about 6 s, where the ground sub-steps make a step cost more). Standing on the
ground: ``sim.step(commands)`` of one vehicle on its feet at the start position, engines at
idle (``GROUND_THROTTLE``), the same wind and deflections: every step in the ground sub-steps
(the feet in contact; the largest drift of the feet in the last timed call is printed).
Targets (issue 17): single ``step()`` >= 1.5 x JSBSim's steps per second airborne and
>= 0.5 x standing on the ground; batch of 1,024 >= 600,000 vehicle-steps per second.
Prints a table, then one JSON line (``"peer"`` is null when jsbsim is not installed).

With ``--batches 1,4,...,16384`` it sweeps the batch size instead (no peer): ``run(n)`` on each
batch, restarted every ``RESTART_STEPS`` steps or every ``SWEEP_LOG_VEHICLE_STEPS`` vehicle-steps,
whichever comes first (the log of 16,384 vehicles would hold 5 GB after 1,000 steps), the
restart outside the timed calls; a table of vehicle-steps/s and us per step (whole batch) and
per vehicle-step, then one JSON line.

    python benchmarks/bench_sim.py [--db FILE] [--seconds S] [--batches N,N,...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numba as nb
import numpy as np
from _timing import Column, print_sweep, seconds_per_call

from twing_sim.database import cache as aero_cache
from twing_sim.plant.wind import WindParams
from twing_sim.sim.simulator import Commands, Simulator

DT = 0.004
BATCH = 1024
HOVER_THROTTLE = 0.57
GROUND_THROTTLE = 0.0  # standing: the engines at idle (at 0.3, 4 of 20 turbulent 4-s runs
#                        slid the vehicle ~2 m: not standing)
SURFACES_RAD = (0.05, -0.05, 0.03, -0.03)
RESTART_STEPS = 1000
SWEEP_LOG_VEHICLE_STEPS = 2**20  # ~320 MB of log rows (304 bytes per vehicle-step)


def _jsbsim(seconds: float) -> dict | None:
    """The c172x's fdm.run() calls per second, or None without the jsbsim package."""
    try:
        import jsbsim  # noqa: PLC0415 (optional peer)
    except ImportError:
        return None
    jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner on stdout
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.load_model("c172x")
    for key, value in (("ic/h-sl-ft", 3000.0), ("ic/vc-kts", 100.0), ("ic/gamma-deg", 0.0)):
        fdm[key] = value
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["fcs/throttle-cmd-norm"] = 0.8
    fdm["fcs/mixture-cmd-norm"] = 0.87
    fdm["simulation/do_simple_trim"] = 1  # then it flies on, trimmed (a reset loses the trim)

    def block(k: int) -> None:
        run = fdm.run
        for _ in range(k):
            run()

    rate = 1.0 / seconds_per_call(block, seconds)
    return {"name": "JSBSim", "version": jsbsim.__version__, "model": "c172x",
            "dt_s": fdm.get_delta_t(), "steps_per_s": round(rate, 1),
            "altitude_ft_after": round(float(fdm["position/h-sl-ft"]), 1)}


def _sim(db: Path, batch: int | None, height_m: float = 50.0) -> tuple[Simulator, object]:
    """The simulator and its start state ``height_m`` above the standing one (0: standing)."""
    n = 1 if batch is None else batch
    wind = WindParams.from_config(speed_mps=5.0, direction_from_deg=270.0,
                                  turbulence="moderate", batch=n)
    sim = Simulator.from_vehicle("twing", batch=batch, dt=DT, seed=0, database=db, wind=wind)
    start = sim.state()
    pos = np.array(start.position_ned_m, dtype=float)
    pos[..., 2] -= height_m
    return sim, dataclasses.replace(start, position_ned_m=pos)


def _stepping(sim: Simulator, start, cmd: Commands):
    """k ``sim.step(cmd)`` calls from ``start``, restarted every ``RESTART_STEPS``."""
    def stepping(k: int) -> None:
        step = sim.step
        for done in range(0, k, RESTART_STEPS):
            sim.reset(start)
            for _ in range(min(RESTART_STEPS, k - done)):
                step(cmd)
    return stepping


def _batch_sweep(db: Path, batches: list[int], seconds: float) -> int:
    """``run(n)`` throughput per batch size (module docstring); prints the table and JSON."""
    rows = []
    for n in batches:
        sim, start = _sim(db, n)
        cmd = Commands(throttle=[HOVER_THROTTLE] * sim.n_prop, surfaces_rad=SURFACES_RAD)
        restart = max(1, min(RESTART_STEPS, SWEEP_LOG_VEHICLE_STEPS // n))
        used = [restart]  # steps since the last restart: restart before the first call

        def running(k: int, sim=sim, start=start, cmd=cmd, restart=restart, used=used) -> None:
            while k > 0:
                if used[0] >= restart:
                    sim.reset(start)
                    used[0] = 0
                m = min(k, restart - used[0])
                sim.run(m, cmd)
                used[0] += m
                k -= m

        running(2)  # compiled already (numba cache), warm
        sec = seconds_per_call(running, seconds)
        rows.append({"batch": n, "vehicle_steps_per_s": round(n / sec, 1),
                     "us_per_step": round(sec * 1e6, 2),
                     "us_per_vehicle_step": round(sec * 1e6 / n, 3),
                     "restart_steps": restart})
        del sim, start
    threads = nb.get_num_threads()
    print_sweep(f"Simulator run(n) vs batch size, twing at dt = {DT * 1e3:g} ms, hover in wind + "
                f"turbulence, every step logged (numba threads: {threads})",
                [Column("batch", "batch", 7), Column("vehicle-steps/s", "vehicle_steps_per_s", 17,
                                                     ",.0f"),
                 Column("us/step", "us_per_step", 12, ",.1f"),
                 Column("us/vehicle-step", "us_per_vehicle_step", 17, ".3f")],
                rows, "sim_batch_sweep",
                {"batches": rows, "numba_threads": threads, "seconds_per_point": seconds},
                indent="  ")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="aero database (default: the test database)")
    ap.add_argument("--seconds", type=float, default=2.0, help="timing budget per figure")
    ap.add_argument("--batches", type=lambda s: [int(x) for x in s.split(",")],
                    help="sweep run(n) over these batch sizes instead (e.g. 1,16,256,4096)")
    args = ap.parse_args()
    db = args.db or aero_cache.test_database()
    if args.batches:
        return _batch_sweep(db, args.batches, args.seconds)
    peer = _jsbsim(args.seconds)
    sim, start = _sim(db, None)
    n_prop = sim.n_prop
    cmd = Commands(throttle=[HOVER_THROTTLE] * n_prop, surfaces_rad=SURFACES_RAD)

    stepping = _stepping(sim, start, cmd)

    def running(k: int) -> None:
        for done in range(0, k, RESTART_STEPS):
            sim.reset(start)
            sim.run(min(RESTART_STEPS, k - done), cmd)

    stepping(2)
    running(2)  # compiled already (numba cache), warm
    step_rate = 1.0 / seconds_per_call(stepping, args.seconds)
    run_rate = 1.0 / seconds_per_call(running, args.seconds)
    gsim, gstart = _sim(db, None, height_m=0.0)
    ground_stepping = _stepping(gsim, gstart, Commands(throttle=[GROUND_THROTTLE] * n_prop,
                                                       surfaces_rad=SURFACES_RAD))
    ground_stepping(2)
    ground_rate = 1.0 / seconds_per_call(ground_stepping, args.seconds)
    ground_drift_m = float(np.max(np.abs(np.asarray(gsim.state().position_ned_m)
                                         - np.asarray(gstart.position_ned_m))))
    del gsim
    bsim, bstart = _sim(db, BATCH)

    def batch_running(k: int) -> None:
        for done in range(0, k, RESTART_STEPS):
            bsim.reset(bstart)
            bsim.run(min(RESTART_STEPS, k - done), cmd)

    batch_running(2)
    batch_rate = BATCH / seconds_per_call(batch_running, args.seconds)
    figures = {"single_step_steps_per_s": round(step_rate, 1),
               "single_run_steps_per_s": round(run_rate, 1),
               "ground_step_steps_per_s": round(ground_rate, 1),
               "ground_max_drift_m": round(ground_drift_m, 4),
               f"batch{BATCH}_run_vehicle_steps_per_s": round(batch_rate, 1),
               "numba_threads": nb.get_num_threads()}
    if peer is not None:
        figures["single_step_vs_jsbsim_ratio"] = round(step_rate / peer["steps_per_s"], 3)
        figures["single_run_vs_jsbsim_ratio"] = round(run_rate / peer["steps_per_s"], 3)
        figures["ground_step_vs_jsbsim_ratio"] = round(ground_rate / peer["steps_per_s"], 3)
    print(f"Simulator throughput, twing at dt = {DT * 1e3:g} ms, hover in wind + turbulence "
          f"(numba threads: {nb.get_num_threads()})")
    print(f"  {'case':<44}{'steps/s':>14}{'vs JSBSim':>11}")
    ref = peer["steps_per_s"] if peer else None
    for label, rate in ((f"JSBSim {peer['version']} c172x fdm.run()" if peer else
                         "JSBSim (not installed)", ref),
                        ("twing-sim sim.step(cmd), one vehicle", step_rate),
                        ("twing-sim sim.run(n), one vehicle", run_rate),
                        ("twing-sim sim.step(cmd), on the ground", ground_rate),
                        (f"twing-sim run(n), batch {BATCH} (vehicle-steps)", batch_rate)):
        ratio = f"{rate / ref:>10.2f}x" if ref and rate else f"{'-':>11}"
        print(f"  {label:<44}{rate or float('nan'):>14,.0f}{ratio}")
    print(f"  targets (issue 17): sim.step >= 1.5 x JSBSim airborne, >= 0.5 x standing on the "
          f"ground; batch {BATCH} >= 600,000 vehicle-steps/s on 2 cores")
    print(f"  standing: the feet moved <= {ground_drift_m:.4f} m in the last timed call")
    print(json.dumps({"benchmark": "sim", "figures": figures, "peer": peer}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
