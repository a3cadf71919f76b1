"""Cost of rerun replay (twing_sim.replay): live recording during a run, and converting a log.

The run: one vehicle, 30 s of simulated time at dt = 4 ms (7,500 steps), stepped one
``sim.step(commands)`` at a time by a closed loop as ``twing-sim run`` does (a proportional
climb-rate hold on the throttle, so it hovers about where it lifted off), recording the log
in memory and saving it as Parquet at the end (``--log``; an .rrd is never the only record
of a run, DESIGN.md). "Live" adds a ``LiveRecorder`` whose ``record(sim)`` runs every N steps
(``--every``, default 250 and 1000 = 1 s and 4 s of sim time) and is closed at the end (the
.rrd is complete). A record call costs about a fixed 5 ms (one ``send_columns`` per entity)
plus ~10 us per step (rerun's writer thread included), so the overhead falls with N.
The overhead is (live - plain) / plain in
process CPU time (every thread, rerun's file writer included; wall-clock is shown too but on
a shared machine it is mostly noise), the medians of ``--repeats`` interleaved runs of each;
the issue's target is <= 20 %.
Then what ``twing-sim run SCENARIO --rerun FILE`` pays: the ``hover-crosswind`` scenario (its
designed controller in the loop, a record every 10 s of sim time, thrust arrows from the
database, as the command does) with and without the live recorder: the flight loop's
wall-clock time, medians of interleaved runs (``--repeats``), on the cached medium database.
Then the conversion of a 60 s log (``log_to_rrd``), with and without the
thrust lookup. The database is the test suite's (``aero_cache.test_database()``) unless
``--db FILE``. Prints a table, then one JSON line.

    python benchmarks/bench_replay.py [--db FILE] [--every N] [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from scenarios.runner import run_scenario
from twing_sim.database import cache as aero_cache
from twing_sim.replay.recording import LiveRecorder, log_to_rrd
from twing_sim.sim.simulator import Commands, Simulator

DT = 0.004
RUN_S = 30.0
HOVER_THROTTLE = 0.57
CLIMB_GAIN_PER_MPS = 0.1


def _fly(sim: Simulator, steps: int, recorder: LiveRecorder | None, every: int,
         log_path: Path) -> tuple[float, float]:
    """A climb-rate hold flown step by step, its log saved: (wall-clock s, process CPU s)."""
    sim.reset()
    surfaces = np.zeros(sim.n_surf)
    t0, c0 = time.perf_counter(), time.process_time()
    state = sim.state()
    for k in range(steps):
        climb = -state.velocity_ned_mps[2]
        thr = float(np.clip(HOVER_THROTTLE - CLIMB_GAIN_PER_MPS * (climb - 0.2 * (k < 500)),
                            0.0, 1.0))
        state = sim.step(Commands(throttle=np.full(sim.n_prop, thr), surfaces_rad=surfaces))
        if recorder is not None and (k + 1) % every == 0:
            recorder.record(sim)
    if recorder is not None:
        recorder.record(sim)
        recorder.close()
    sim.save_log(log_path)  # an .rrd is never the only record of a run (DESIGN.md)
    return time.perf_counter() - t0, time.process_time() - c0


def _scenario_overhead(repeats: int, tmp: Path) -> tuple[float, float]:
    """``twing-sim run hover-crosswind`` with and without ``--rerun``: the median flight-loop
    process CPU seconds (all threads: rerun's writer included; the recorder's close too) of
    (plain, live)."""
    db = aero_cache.load_or_build("twing", grid="medium")
    vehicle = Simulator.from_vehicle("twing", database=db).vehicle
    plain, live = [], []
    for r in range(repeats + 1):
        a = run_scenario("hover-crosswind", database=db)
        rec = LiveRecorder(tmp / f"scenario{r}.rrd", vehicle, database=db)
        b = run_scenario("hover-crosswind", database=db, live=rec.record)
        c0 = time.process_time()
        rec.close()
        if r:  # the first pair warms the caches
            plain.append(a.cpu_seconds)
            live.append(b.cpu_seconds + time.process_time() - c0)
    return statistics.median(plain), statistics.median(live)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="aero database (default: the test database)")
    ap.add_argument("--every", default="250,1000",
                    help="steps between live records (comma-separated: one figure each)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each kind (median)")
    args = ap.parse_args()
    db = args.db or aero_cache.test_database()
    sim = Simulator.from_vehicle("twing", database=db, seed=0, dt=DT)
    steps = int(round(RUN_S / DT))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _fly(sim, 10, LiveRecorder(tmp / "warm.rrd", sim.vehicle), 5, tmp / "log.parquet")
        every = [int(e) for e in args.every.split(",")]
        plain, live = [], {e: [] for e in every}
        for r in range(args.repeats):
            plain.append(_fly(sim, steps, None, 1, tmp / "log.parquet"))
            for e in every:
                live[e].append(_fly(sim, steps, LiveRecorder(tmp / f"live{e}_{r}.rrd",
                                                             sim.vehicle), e,
                                  tmp / "log.parquet"))
        size = (tmp / f"live{every[0]}_0.rrd").stat().st_size
        sc_plain, sc_live = _scenario_overhead(args.repeats, tmp)
        cpu_plain = statistics.median(c for _, c in plain)
        t_plain = statistics.median(w for w, _ in plain)
        t_live = {e: statistics.median(w for w, _ in v) for e, v in live.items()}
        cpu_live = {e: statistics.median(c for _, c in v) for e, v in live.items()}
        sim.reset()
        sim.run(int(round(60.0 / DT)), Commands(throttle=[HOVER_THROTTLE] * sim.n_prop))
        log = sim.log()
        conv = {}
        for name, database in (("no_thrust", None), ("thrust", db)):
            t0 = time.perf_counter()
            log_to_rrd(log, sim.vehicle, tmp / f"conv_{name}.rrd", database=database)
            conv[name] = time.perf_counter() - t0
    print(f"rerun replay, {RUN_S:g} s run at dt = {DT * 1e3:g} ms ({steps} steps, step by "
          f"step), median of {args.repeats}")
    print(f"  {'':<32}{'wall s':>9}{'CPU s':>9}{'CPU overhead':>14}")
    print(f"  {'plain run':<32}{t_plain:9.3f}{cpu_plain:9.3f}{'':>14}  "
          f"({steps / t_plain:,.0f} steps/s)")
    figures = {"run_plain_s": round(t_plain, 4), "run_plain_cpu_s": round(cpu_plain, 4)}
    for e, t in t_live.items():
        overhead = (cpu_live[e] - cpu_plain) / cpu_plain
        print(f"  {f'live, record every {e} steps':<32}{t:9.3f}{cpu_live[e]:9.3f}"
              f"{100 * overhead:13.1f}%  (wall {100 * (t - t_plain) / t_plain:+.1f} %)")
        figures[f"run_live_every{e}_s"] = round(t, 4)
        figures[f"run_live_every{e}_cpu_s"] = round(cpu_live[e], 4)
        figures[f"live_overhead_every{e}_fraction"] = round(overhead, 4)
    print("  overhead: process CPU time (all threads, rerun's writer included), the less noisy "
          "measure on a shared machine; target <= 20 %")
    sc_over = (sc_live - sc_plain) / sc_plain
    print(f"  twing-sim run hover-crosswind: flight {sc_plain:.3f} CPU s plain, {sc_live:.3f} "
          f"CPU s with --rerun (record every 10 s sim): overhead {100 * sc_over:.1f} % "
          "(target <= 20 %)")
    figures.update(scenario_run_plain_cpu_s=round(sc_plain, 4),
                   scenario_run_live_cpu_s=round(sc_live, 4),
                   scenario_live_overhead_fraction=round(sc_over, 4))
    print(f"  live .rrd of the run            {size / 1e6:8.1f} MB")
    print(f"  convert a 60 s log              {conv['no_thrust']:8.3f} s  "
          f"(with thrust lookup {conv['thrust']:.3f} s)")
    figures.update(live_rrd_bytes=size, convert_60s_log_s=round(conv["no_thrust"], 4),
                   convert_60s_log_with_thrust_s=round(conv["thrust"], 4))
    print(json.dumps({"benchmark": "replay", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
