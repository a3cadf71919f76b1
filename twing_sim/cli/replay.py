"""``twing-sim replay LOG_OR_RRD [--save FILE.rrd] [--web] [--spawn]``: flights in rerun.

A flight log (Parquet, ``Simulator.save_log``) becomes an ``.rrd`` (:mod:`twing_sim.replay`):
at ``--save FILE.rrd``, else beside the log (``LOG.rrd``); written to a temporary name and
renamed. The vehicle comes from ``--vehicle`` or the log's metadata (a warning on stderr when
the file's hash differs from the logged one); ``--database FILE`` adds the propellers' thrust
(arrows and a plot); ``--vehicle-index`` picks one vehicle of a batch log. An ``.rrd`` input
is only opened. The viewer opens with ``--spawn`` (native) or ``--web`` (served to a
browser), and when a log is replayed without ``--save``. ``--json``: one document
``{"input", "rrd", "vehicle", "vehicle_index", "steps", "sim_seconds", "entities",
"thrust", "viewer", "seconds"}`` on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from twing_sim.cli.common import CliError

__all__ = ["run_replay"]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _vehicle(args, meta: dict, source: Path):
    from twing_sim.vehicle.model import load_vehicle  # noqa: PLC0415

    name = args.vehicle or meta.get("vehicle")
    if not name:
        raise CliError(f"{source}: the log names no vehicle; pass --vehicle NAME|FILE")
    vehicle = load_vehicle(name)
    logged = meta.get("vehicle_hash")
    if logged and logged != vehicle.hash:
        _log(f"warning: vehicle {name!r} has hash {vehicle.hash[:16]}, the log was made with "
             f"{str(logged)[:16]}: the model shown may differ from the one flown")
    return vehicle


def run_replay(args: argparse.Namespace) -> int:
    """The ``replay`` handler (see the module docstring)."""
    from twing_sim.replay import recording as replay  # noqa: PLC0415 (rerun only when replaying)

    t0 = time.perf_counter()
    source = Path(args.file)
    if not source.is_file():
        raise CliError(f"{source}: no such file")
    doc = {"input": str(source), "rrd": None, "vehicle": None, "vehicle_index": None,
           "steps": None, "sim_seconds": None, "entities": None, "thrust": False,
           "viewer": None}
    if source.suffix.lower() == ".rrd":
        if args.save:
            raise CliError(f"{source} is an .rrd already; --save converts flight logs only")
        rrd = source
    else:
        from twing_sim.sim.flight_log import load_log  # noqa: PLC0415

        try:
            log, meta = load_log(source)
        except (ValueError, OSError) as exc:
            raise CliError(f"{source}: not a readable flight log ({exc})") from None
        vehicle = _vehicle(args, meta, source)
        n_veh = log["t_s"].shape[1]
        if not 0 <= args.vehicle_index < n_veh:
            raise CliError(f"--vehicle-index {args.vehicle_index}: the log has {n_veh} "
                           f"vehicle(s)")
        if args.database is not None and not Path(args.database).is_file():
            raise CliError(f"--database {args.database}: no such file")
        rrd = Path(args.save) if args.save else source.with_suffix(".rrd")
        _log(f"converting {source} ({log['t_s'].shape[0]} steps) -> {rrd}")
        try:
            replay.log_to_rrd(log, vehicle, rrd, database=args.database,
                              vehicle_index=args.vehicle_index)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        t = log["t_s"][:, args.vehicle_index]
        doc.update(vehicle=vehicle.name, vehicle_index=args.vehicle_index, steps=int(len(t)),
                   sim_seconds=float(t[-1] - t[0] + meta.get("dt_s", 0.0)) if len(t) else 0.0,
                   thrust=args.database is not None)
    doc["rrd"] = str(rrd)
    doc["entities"] = len(replay.read_rrd(rrd)) if args.json else None
    if args.web or args.spawn or not args.save:
        doc["viewer"] = "web" if args.web else "native"
        _log(f"opening {rrd} in rerun's {doc['viewer']} viewer")
        replay.open_viewer(rrd, web=args.web, wait=args.web)
    doc["seconds"] = time.perf_counter() - t0
    if args.json:
        sys.stdout.write(json.dumps(doc, allow_nan=False) + "\n")
    else:
        sys.stdout.write(f"{rrd}\n")
    sys.stdout.flush()
    return 0
