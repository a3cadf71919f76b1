"""Handler of ``twing-sim sitl`` (docs/cli.md; the parser lives in
``twing_sim.cli``): a real autopilot flies the plant over MAVLink (PX4) or JSON (ArduPilot).

``--autopilot px4``: listens on TCP 4560 + ``--instance`` (or ``--port``) for PX4's
``simulator_mavlink`` (``--udp``: PX4's UDP mode, the bridge talks to that port first);
``--autopilot ardupilot``: the JSON backend on UDP 9002 (or ``--port``). Wind, the scenarios'
model (:mod:`twing_sim.plant.wind`): ``--wind M_S`` a steady wind from ``--wind-from DEG``
(default north), ``--turbulence LEVEL`` Dryden turbulence, ``--gust START_S,DURATION_S,N,E,D``
1 - cos gusts (repeatable); ``--seed``: the sensor and turbulence streams. stderr gets
the connection events as they happen and, every 5 s, the simulated time, the sim rate
(steps/s) and the real-time factor. The flight log (``--log FILE.parquet``, default
``sitl-<autopilot>.parquet``) is written on exit, Ctrl-C and SIGTERM included, with the
link events and counters in its metadata; ``--rerun FILE.rrd`` records the flight live into
a rerun recording (``twing_sim.replay.recording.LiveRecorder``, fed at every progress report and at
exit). stdout: one line (the log path) or, with
``--json``, one document ``{"autopilot", "port", "steps", "sim_seconds", "seconds",
"real_time_factor", "steps_per_second", "events": [...], "link": {...}, "log", "rerun"}``
(with ``--px4``: also ``"px4": {"dir", "console_log", "exit_code"}``).

``--px4 DIR`` (with ``--autopilot px4``) starts PX4 SITL itself from the build folder DIR
(``bin/px4`` + ``etc/``, :mod:`twing_sim.bridge.px4_process`) once the bridge listens, with the
vehicle's PX4 airframe (``[bridge.px4] parameters``; ``--px4-param NAME=VALUE`` adds or
overrides one) in a fresh root folder (``--px4-root DIR``: that empty folder, kept with PX4's
ULog flight log; default a temporary one, removed), its console in ``--px4-log`` (default: the
flight log's name with ``.px4.log``). PX4 is stopped on exit (SIGTERM, SIGKILL after 10 s). A
PX4 that dies or does not connect within ``--px4-boot-timeout`` s ends the command with exit
code 2 and PX4's last console lines on stderr (the flight log is still written). Without
``--px4`` the user starts PX4.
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


def _stop_on_signal(signum, frame):
    raise KeyboardInterrupt


def _gusts(specs: list[tuple[float, ...]] | None) -> list:
    """``--gust START_S,DURATION_S,N,E,D`` values as ``Gust`` records."""
    from twing_sim.plant.wind import Gust  # noqa: PLC0415

    out = []
    for g in specs or []:
        if len(g) != 5:
            raise CliError(f"--gust {','.join(f'{v:g}' for v in g)}: give START_S,DURATION_S,"
                           "N,E,D (5 numbers)")
        if g[0] < 0.0 or g[1] <= 0.0:
            raise CliError(f"--gust {','.join(f'{v:g}' for v in g)}: START_S must be >= 0 "
                           "and DURATION_S > 0")
        out.append(Gust(g[0], g[1], (g[2], g[3], g[4])))
    return out


def _build(args: argparse.Namespace):
    from twing_sim.bridge.lockstep import Lockstep  # noqa: PLC0415 (heavy: numba kernels)
    from twing_sim.plant.wind import WindParams  # noqa: PLC0415
    from twing_sim.sim.simulator import Simulator  # noqa: PLC0415

    wind = WindParams.from_config(speed_mps=args.wind, direction_from_deg=args.wind_from,
                                  turbulence=args.turbulence, gusts=_gusts(args.gust))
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


def _px4_options(args: argparse.Namespace):
    """The PX4 build of ``--px4`` (checked before anything starts), or None."""
    if args.px4 is None:
        if args.px4_param:
            raise CliError("--px4-param needs --px4 DIR")
        return None
    from twing_sim.bridge.px4_process import Px4Error, find_px4  # noqa: PLC0415

    if args.autopilot != "px4":
        raise CliError("--px4 DIR starts PX4: use it with --autopilot px4")
    if args.udp:
        raise CliError("--px4 starts PX4 with its TCP simulator link: drop --udp")
    if args.port is not None:
        raise CliError("--px4: PX4 connects to port 4560 + instance; use --instance, not "
                       "--port")
    try:
        return find_px4(args.px4)
    except Px4Error as e:
        raise CliError(str(e)) from None


def _parse_px4_params(items) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        try:
            value: float | int = int(text) if text.strip().lstrip("-").isdigit() else float(text)
        except ValueError:
            value = float("nan")
        if not sep or not name.strip().isupper() or not (value == value):  # NaN check
            raise CliError(f"--px4-param {item!r}: expected NAME=VALUE (a PX4 parameter name "
                           "and a number)")
        out[name.strip()] = value
    return out


def _start_px4(args, install, core, log_path: Path):
    """PX4 with the vehicle's airframe, started (the bridge already listens)."""
    from twing_sim.bridge.px4_process import Px4Error, Px4Process  # noqa: PLC0415

    vehicle = core.sim.vehicle
    airframe = None if vehicle.bridge is None else vehicle.bridge.px4_airframe
    if airframe is None:
        raise CliError(f"vehicle {vehicle.name!r} ({vehicle.source_path}) has no PX4 airframe: "
                       "add [bridge.px4] parameters = \"FILE.toml\" (docs/sitl.md)")
    params, extra = airframe.values(), _parse_px4_params(args.px4_param)
    console = Path(args.px4_log) if args.px4_log else log_path.with_suffix(".px4.log")
    try:
        px4 = Px4Process(install, airframe.autostart, params, overrides=extra,
                         instance=args.instance, log_path=console, root=args.px4_root,
                         name=vehicle.name)
        px4.start()
    except Px4Error as e:
        raise CliError(str(e)) from None
    _log(f"PX4 started (pid {px4.pid}, airframe {airframe.autostart}_{vehicle.name}: "
         f"{len(params)} parameters of {airframe.source}, {len(extra)} from --px4-param), "
         f"console {console}")
    return px4


def run_sitl(args: argparse.Namespace) -> int:
    if args.wind < 0.0:
        raise CliError(f"--wind {args.wind}: must be >= 0 m/s")
    _gusts(args.gust)  # checked before anything starts
    install = _px4_options(args)
    _parse_px4_params(args.px4_param)
    log_path = Path(args.log or f"sitl-{args.autopilot}.parquet")
    try:
        core, bridge = _build(args)
    except OSError as e:
        raise CliError(f"cannot open the {args.autopilot} port: {e}") from None
    try:
        px4 = None if install is None else _start_px4(args, install, core, log_path)
    except BaseException:
        bridge.close()
        raise
    live = _LiveRerun(Path(args.rerun), core.sim, args.database) if args.rerun else None
    # Ctrl-C and SIGTERM stop the loop, whatever the process inherited (a parent that ignores
    # SIGINT passes SIG_IGN on to its children) or a library installed before it
    old = signal.signal(signal.SIGTERM, _stop_on_signal)
    old_int = signal.signal(signal.SIGINT, _stop_on_signal)
    t0 = time.monotonic()
    next_report, last_steps, last_t = t0 + 5.0, 0, t0
    next_check, boot_deadline = t0, t0 + args.px4_boot_timeout
    interrupted, failure = False, None
    try:
        while True:
            bridge.serve_once()
            now = time.monotonic()
            if px4 is not None and now >= next_check:
                next_check = now + 0.2
                if px4.poll() is not None:
                    failure = px4.died()
                    break
                if core.counters.connections == 0 and now > boot_deadline:
                    failure = (f"PX4 did not connect to the simulator port {bridge.port} "
                               f"within --px4-boot-timeout {args.px4_boot_timeout:g} s "
                               f"(console log {px4.log_path}); its last lines:\n"
                               + "\n".join("  | " + s for s in px4.tail()))
                    break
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
        signal.signal(signal.SIGINT, old_int)
        px4_code = None if px4 is None else px4.stop()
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
    if px4 is not None:
        doc["px4"] = {"dir": str(args.px4), "console_log": str(px4.log_path),
                      "exit_code": px4_code}
    if failure is not None:
        for line in failure.splitlines():
            _log(line)
        raise CliError(failure.splitlines()[0])
    print(json.dumps(doc, allow_nan=False) if args.json else str(written), flush=True)
    return 0
