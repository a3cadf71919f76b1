"""Handler of ``twing-sim sitl`` (docs/cli.md; the parser lives in
``twing_sim.cli``): a real autopilot flies the plant over MAVLink (PX4) or JSON (ArduPilot).

``--autopilot px4``: listens on TCP 4560 + ``--instance`` (or ``--port``) for PX4's
``simulator_mavlink`` (``--udp``: PX4's UDP mode, the bridge talks to that port first);
``--autopilot ardupilot``: the JSON backend on UDP 9002 (or ``--port``). ``--wind M_S``: a
steady wind from the north (m/s); ``--seed``: the sensor and turbulence streams. stderr gets
the connection events as they happen and, every 5 s, the simulated time, the sim rate
(steps/s) and the real-time factor. The flight log (``--log FILE.parquet``, default
``sitl-<autopilot>.parquet``) is written on exit, Ctrl-C and SIGTERM included, with the
link events and counters in its metadata; ``--rerun FILE.rrd`` records the flight live into
a rerun recording (``twing_sim.replay.recording.LiveRecorder``, fed at every progress report and at
exit). stdout: one line (the log path) or, with
``--json``, one document ``{"autopilot", "port", "steps", "sim_seconds", "seconds",
"real_time_factor", "steps_per_second", "events": [...], "link": {...}, "log", "rerun"}``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from twing_sim.cli.common import CliError

__all__ = ["run_sitl"]


def _log(message: str) -> None:
    print(f"twing-sim sitl: {message}", file=sys.stderr, flush=True)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def _build(args: argparse.Namespace):
    from twing_sim.bridge.lockstep import Lockstep  # noqa: PLC0415 (heavy: numba kernels)
    from twing_sim.plant.wind import WindParams  # noqa: PLC0415
    from twing_sim.sim.simulator import Simulator  # noqa: PLC0415

    wind = WindParams.from_config(speed_mps=args.wind, direction_from_deg=0.0)
    home_alt_m = 488.0  # PX4 SITL's default home (47.397742 N, 8.545594 E, 488 m AMSL)
    sim = Simulator.from_vehicle(args.vehicle, seed=args.seed, database=args.database,
                                 wind=wind, sensors=True, origin_altitude_m=home_alt_m)
    core = Lockstep(sim, timeout_s=args.timeout,
                    freewheel=args.autopilot == "px4",
                    echo=lambda e: _log(f"[{e.kind}] step {e.step} ({e.sim_s:.3f} s): "
                                        f"{e.detail}"))
    if args.autopilot == "px4":
        from twing_sim.bridge.px4 import BASE_PORT, Px4Bridge  # noqa: PLC0415

        port = args.port if args.port is not None else BASE_PORT + args.instance
        bridge = Px4Bridge(core, host=args.host, port=port, udp=args.udp)
    else:
        from twing_sim.bridge.ardupilot import DEFAULT_PORT, ArduPilotBridge  # noqa: PLC0415

        if args.udp or args.instance:
            raise CliError("--udp and --instance are PX4 options (ArduPilot JSON is UDP, "
                           "use --port)")
        bridge = ArduPilotBridge(core, host=args.host,
                                 port=DEFAULT_PORT if args.port is None else args.port)
    return core, bridge


class _LiveRerun:
    """``--rerun FILE``: the plant's log goes to a rerun recording while the bridge runs (at
    every progress report, and at exit). A plant reset (an ArduPilot restart) closes the
    flight so far as ``<stem>.flight<k>.rrd`` and starts a new recording."""

    def __init__(self, path: Path, sim, database) -> None:
        from twing_sim.replay.recording import LiveRecorder

        self._cls, self.path, self.sim, self.database = LiveRecorder, Path(path), sim, database
        self.finished: list[str] = []
        self.rec = self._cls(self.path, sim.vehicle, database=database)

    def poll(self) -> None:
        if self.sim.steps < self.rec.rows:  # the plant was reset: a new flight
            self.rec.close()
            k = len(self.finished) + 1
            archived = self.path.with_name(f"{self.path.stem}.flight{k}{self.path.suffix}")
            self.path.replace(archived)
            self.finished.append(str(archived))
            self.rec = self._cls(self.path, self.sim.vehicle, database=self.database)
        self.rec.record(self.sim)

    def close(self) -> str:
        self.poll()
        return str(self.rec.close())


def run_sitl(args: argparse.Namespace) -> int:
    if args.wind < 0.0:
        raise CliError(f"--wind {args.wind}: must be >= 0 m/s")
    log_path = Path(args.log or f"sitl-{args.autopilot}.parquet")
    try:
        core, bridge = _build(args)
    except OSError as e:
        raise CliError(f"cannot open the {args.autopilot} port: {e}") from None
    live = _LiveRerun(Path(args.rerun), core.sim, args.database) if args.rerun else None
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    t0 = time.monotonic()
    next_report, last_steps, last_t = t0 + 5.0, 0, t0
    interrupted = False
    try:
        while True:
            bridge.serve_once()
            now = time.monotonic()
            if now >= next_report:
                steps = core.total_steps
                rate = (steps - last_steps) / (now - last_t)
                _log(f"{core.mode}: t_sim {core.steps * core.sim.dt:.2f} s, {rate:.0f} steps/s"
                     f", real-time factor {rate * core.sim.dt:.2f}")
                next_report, last_steps, last_t = now + 5.0, steps, now
                if live is not None:
                    live.poll()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGTERM, old)
        bridge.close()
        seconds = time.monotonic() - t0
        written = core.save_log(log_path, {"autopilot": args.autopilot})
        _log(f"flight log written: {written} ({core.total_steps} steps)")
    rrd = None if live is None else live.close()
    if rrd is not None:
        _log(f"rerun recording written: {rrd}")
    sim_s = core.total_steps * core.sim.dt
    doc = {"autopilot": args.autopilot, "port": bridge.port, "steps": core.total_steps,
           "sim_seconds": sim_s, "seconds": seconds,
           "real_time_factor": sim_s / seconds if seconds > 0 else None,
           "steps_per_second": core.total_steps / seconds if seconds > 0 else None,
           "events": [e.__dict__ for e in core.events], "link": core.counters.__dict__,
           "log": str(written), "rerun": rrd, "interrupted": interrupted}
    print(json.dumps(doc, allow_nan=False) if args.json else str(written), flush=True)
    return 0
