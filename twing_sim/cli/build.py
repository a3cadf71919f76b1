"""Handlers of ``twing-sim aero build`` and ``aero info`` (docs/cli.md; the
parsers live in ``twing_sim.cli``).

``aero build``: solve an envelope (default: the shipped ``default``, the paper's Table 4)
for a vehicle into one database file (``--out``, else the user cache of
``twing_sim.database.cache``, where an existing database is reported and kept), in parallel
(``--workers N`` processes, or a dask.distributed scheduler with ``--dask ADDRESS``), with a
progress bar and checkpoints in ``OUT.work``; an interrupted build (Ctrl-C, SIGTERM, a kill)
goes on with ``--resume``; ``--model paper`` solves with the paper's form of the solver (its
own cache file; the file's ``solver_model`` attribute says which). stdout gets one line: the
file written.

``aero info FILE``: a summary of a database file (axes, counts, provenance with the solver's
model form, its cache key and
what would make the cache rebuild it); ``--json`` prints ``{"conditions", "axes": {NAME:
{"min", "max", "n", "unit"}}, "cache_key", "cache_file", "rebuild_triggers": {"rebuild",
"no rebuild"}, ...provenance}``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import time
from pathlib import Path

from twing_sim.cli.common import CliError
from twing_sim.cli.common import log_line as _log


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM stops the build like Ctrl-C: the checkpoints stay, the exit code is 130."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _dask_executor(address: str | None):
    if address is None:
        yield None
        return
    try:
        from dask.distributed import Client
    except ImportError:
        raise CliError("--dask needs dask.distributed: pip install 'twing-sim[dask]'") from None
    try:
        client = Client(address, timeout=10)
    except Exception as exc:
        raise CliError(f"--dask {address}: cannot connect to the scheduler ({exc})") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


def run_build(args: argparse.Namespace) -> int:
    """``twing-sim aero build``: see the module docstring."""
    from aero.database import DatabaseError
    from aero.mesh import Grid
    from twing_sim.database import cache as aero_cache
    from twing_sim.vehicle.model import load_vehicle

    t0 = time.perf_counter()
    try:
        Grid.parse(args.grid)
    except ValueError as exc:
        raise CliError(f"--grid: {exc}") from None
    if args.workers is not None and args.dask is not None:
        raise CliError("--workers and --dask exclude each other (dask has its own workers)")
    vehicle = load_vehicle(args.vehicle)
    env = aero_cache.load_envelope(args.envelope)
    if args.out is None:
        out = aero_cache.database_path(vehicle, args.grid, env, args.model)
        if out.is_file():
            try:
                from aero.database import check_database

                check_database(out)
                _log(f"up to date in the cache (delete the file to rebuild): {out}")
                print(out)
                return 0
            except DatabaseError as exc:
                _log(f"{exc}: rebuilding it")
    else:
        out = Path(args.out)
        if out.is_dir():
            raise CliError(f"--out {out}: a folder, expected a file name")
    try:
        with _sigterm_interrupts(), _dask_executor(args.dask) as executor:
            path = aero_cache.build(vehicle, out, args.grid, env, workers=args.workers,
                                    executor=executor, resume=args.resume,
                                    progress=True, chunk_size=args.chunk, model=args.model)
    except DatabaseError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"--out {out}: {exc}") from None
    size = path.stat().st_size
    _log(f"wrote {path} ({size / 1e6:.2f} MB) in {time.perf_counter() - t0:.1f} s")
    print(path)
    return 0


# --------------------------------------------------------------------------- aero info
_AXIS_UNITS = {"V": ("m/s", 1.0), "alpha": ("deg", None), "beta": ("deg", None),
               "throttle": ("1", 1.0)}
_PROVENANCE = ("vehicle_name", "vehicle_hash", "aero_hash", "solver_version", "solver_model",
               "grid",
               "grid_n_span", "grid_n_chord", "envelope_name", "envelope_hash",
               "density_kgpm3", "mirrored_beta", "format", "format_version", "case_settings",
               "envelope_toml")


def _plain(value):
    return value.item() if hasattr(value, "item") else value


def _round(x) -> float:
    """12 significant digits: degrees(radians(30)) is 30, not 29.999999999999996."""
    return float(f"{float(x):.12g}") + 0.0


def info_document(ds, path: Path) -> dict:
    """The ``aero info --json`` document of an opened database."""
    import numpy as np

    axes = {}
    for regime in ("low", "high"):
        for axis, (unit, scale) in _AXIS_UNITS.items():
            values = ds[f"{axis}_{regime}"].values
            values = np.degrees(values) if scale is None else values * scale
            axes[f"{axis}_{regime}"] = {"min": _round(values.min()), "max": _round(values.max()),
                                        "n": int(values.size), "unit": unit}
    doc = {"file": str(path), "size_bytes": path.stat().st_size,
           "conditions": int(ds.attrs["conditions"]), "axes": axes}
    doc.update({k: _plain(ds.attrs[k]) for k in _PROVENANCE if k in ds.attrs})
    doc.setdefault("solver_model", "default")  # files made before the model forms
    doc["nodes"] = {r: int(ds[f"solved_{r}"].size) for r in ("low", "high")}
    doc["solved"] = {r: int(ds[f"solved_{r}"].values.sum()) for r in ("low", "high")}
    doc["controls"] = [str(c) for c in ds["control"].values]
    doc["propellers"] = [str(p) for p in ds["propeller"].values]
    doc["deflection_deg"] = [_round(d) for d in np.degrees(ds["deflection"].values)]
    doc["rate_cases"] = [str(c) for c in ds["rate_case"].values]
    doc["variables"] = {v: list(ds[v].dims) for v in ds.data_vars}
    from twing_sim.database.cache import REBUILD_TRIGGERS, cache_key_of_file

    key = cache_key_of_file(ds.attrs)
    doc["cache_key"], doc["cache_file"] = key if key is not None else ("", "")
    doc["rebuild_triggers"] = {k: list(v) for k, v in REBUILD_TRIGGERS.items()}
    return doc


def _info_table(doc: dict) -> str:
    lines = [f"{doc['file']}: aero database of {doc['vehicle_name']!r}, "
             f"{doc['size_bytes'] / 1e6:.2f} MB",
             f"  solver {doc['solver_version']} (model {doc['solver_model']}), grid "
             f"{doc['grid']} ({doc.get('grid_n_span')}x"
             f"{doc.get('grid_n_chord')}), envelope {doc.get('envelope_name', '')!r}, "
             f"density {doc['density_kgpm3']} kg/m^3",
             f"  aero hash {doc['aero_hash'][:16]}, vehicle hash {doc['vehicle_hash'][:16]}",
             f"  {doc['conditions']} solved conditions; nodes: low {doc['nodes']['low']}, high "
             f"{doc['nodes']['high']} (mirrored beta: {'yes' if doc['mirrored_beta'] else 'no'})",
             "", f"  {'axis':<16}{'min':>10}{'max':>10}{'n':>6}  unit"]
    for name, a in doc["axes"].items():
        lines.append(f"  {name:<16}{a['min']:>10.4g}{a['max']:>10.4g}{a['n']:>6}  {a['unit']}")
    lines += ["", "  controls: " + ", ".join(doc["controls"]),
              "  deflections, deg: " + ", ".join(f"{d:g}" for d in doc["deflection_deg"]),
              "  propellers: " + ", ".join(doc["propellers"]),
              "  rate derivatives: " + ", ".join(doc["rate_cases"]), "",
              f"  cache key {doc['cache_key'][:16] or '(none: attributes missing)'}"
              + (f" (cache file name {doc['cache_file']})" if doc["cache_file"] else ""),
              "  rebuilt on a change of: " + "; ".join(doc["rebuild_triggers"]["rebuild"]),
              "  shared, not rebuilt, across: "
              + "; ".join(doc["rebuild_triggers"]["no rebuild"])]
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    """``twing-sim aero info``: see the module docstring."""
    from aero.database import DatabaseError, open_database

    path = Path(args.file)
    try:
        ds = open_database(path)
    except DatabaseError as exc:
        raise CliError(str(exc)) from None
    doc = info_document(ds, path)
    if args.json:
        sys.stdout.write(json.dumps(doc, allow_nan=False) + "\n")
    else:
        sys.stdout.write(_info_table(doc) + "\n")
    sys.stdout.flush()
    return 0


def _condition(values) -> tuple[float, float, float, float]:
    """A ``--condition V,ALPHA,BETA,THROTTLE`` value (m/s, deg, deg, 1), checked."""
    text = ",".join(f"{v:g}" for v in values)
    if len(values) != 4:
        raise CliError(f"--condition {text}: expected 4 numbers V,ALPHA,BETA,THROTTLE "
                       "(m/s, deg, deg, 1)")
    speed, alpha, beta, throttle = values
    if abs(alpha) > 90.0 or abs(beta) > 90.0:
        raise CliError(f"--condition {text}: alpha and beta must lie in -90..90 deg (the "
                       "airspeed is signed instead)")
    if not 0.0 <= throttle <= 1.0:
        raise CliError(f"--condition {text}: throttle {throttle:g} outside 0..1")
    return speed, alpha, beta, throttle


def spanwise_sheet(path: Path, attrs, vehicle, condition, folder: Path) -> dict:
    """Solve ``condition`` (V m/s, alpha deg, beta deg, throttle) for the database's vehicle
    on its grid with its model form and draw the spanwise-load sheet; returns the ``--json``
    entry."""
    import math

    from aero.cases import CaseSettings, FlightCondition, solve_condition
    from aero.plotting.span import plot_spanwise_sheet, spanwise_loads

    speed, alpha, beta, throttle = condition
    t0 = time.perf_counter()
    result = solve_condition(vehicle.aero, FlightCondition(
        speed, math.radians(alpha), math.radians(beta), throttle),
        CaseSettings(grid=str(attrs["grid"]), model=str(attrs.get("solver_model", "default"))))
    loads = spanwise_loads(result.mesh, result.strips["viscous"],
                           [s.name for s in vehicle.aero.surfaces])
    out = folder / f"spanwise_V{speed:g}_a{alpha:g}_b{beta:g}_t{throttle:g}.png"
    label = (f"{vehicle.name} (grid {attrs['grid']}, {path.name}): V = {speed:g} m/s, "
             f"alpha = {alpha:g} deg, beta = {beta:g} deg, throttle = {throttle:g}")
    plot_spanwise_sheet(result.mesh, loads, out, label)
    _log(f"wrote {out} (solved in {time.perf_counter() - t0:.2f} s)")
    return {"condition": {"airspeed_mps": speed, "alpha_deg": alpha, "beta_deg": beta,
                          "throttle": throttle},
            "file": str(out), "grid": str(attrs["grid"]),
            "surfaces": [{"surface": ld.surface, "side": ld.side, "coordinate": ld.coordinate,
                          "lift_inviscid_N": ld.total_inviscid_N,
                          "lift_viscous_N": ld.total_viscous_N} for ld in loads]}


def _database_vehicle(path: Path, attrs, spec: str | None):
    """The vehicle of a database: ``--vehicle`` or its ``vehicle_name``; aero hashes match."""
    from twing_sim.vehicle.model import load_vehicle

    name = spec or str(attrs.get("vehicle_name", ""))
    if not name:
        raise CliError(f"{path}: no vehicle_name attribute; pass --vehicle NAME|FILE")
    vehicle = load_vehicle(name)
    want = str(attrs.get("aero_hash", ""))
    if vehicle.aero_hash != want:
        raise CliError(f"{path}: attribute aero_hash = {want[:16]!r} is not the aero hash of "
                       f"vehicle {name!r} ({vehicle.aero_hash[:16]}); pass --vehicle with the "
                       "database's vehicle")
    return vehicle


def run_plot(args: argparse.Namespace) -> int:
    """``twing-sim aero plot FILE --plot DIR [--condition V,ALPHA,BETA,THROTTLE ...]``: the
    paper's Figs. 26-28 of a database and a spanwise-load sheet per condition (solved
    afresh with the database's vehicle and grid, ``aero.plotting.span``). ``--json``:
    ``{"figures": [PATH], "spanwise": [{"condition", "file", "grid", "surfaces": [{"surface",
    "side", "coordinate", "lift_inviscid_N", "lift_viscous_N"}]}]}``."""
    from aero.database import DatabaseError, open_database
    from aero.plotting.database import plot_database

    conditions = [_condition(c) for c in args.condition or ()]
    path, folder = Path(args.file), Path(args.plot)
    try:
        ds = open_database(path)
        vehicle = _database_vehicle(path, ds.attrs, args.vehicle) if conditions else None
        paths = plot_database(path, folder, ds)
    except DatabaseError as exc:
        raise CliError(str(exc)) from None
    for p in paths:
        _log(f"wrote {p}")
    sheets = [spanwise_sheet(path, ds.attrs, vehicle, c, folder) for c in conditions]
    if args.json:
        doc = {"figures": [str(p) for p in paths] + [s["file"] for s in sheets],
               "spanwise": sheets}
        sys.stdout.write(json.dumps(doc, allow_nan=False) + "\n")
        sys.stdout.flush()
    return 0
