"""The aero-database cache: the one place where the plant calls the solver (docs/architecture.md).

Databases live in ``platformdirs.user_cache_dir("twing-sim")`` (or ``$TWING_SIM_CACHE_DIR``),
one file per aero content, ``aero-{n_span}x{n_chord}-{key}.nc`` (``cache_key``): the vehicle's
``aero_hash``, the solver fingerprint, the grid, the envelope's content hash and the solver's
model form (``model``: "default", or "paper" for the paper's method). Names (the
vehicle's, the envelope's) are not in it, so vehicles with the same aero share one file;
``REBUILD_TRIGGERS`` says what changes the key and what does not::

    load_or_build("twing")                      # -> Path of the medium-grid default database
    load_or_build(vehicle, grid="coarse", envelope="test", progress=False)
    load_or_build("twing", model="paper")       # the paper's form: a file of its own
    test_database()                             # the coarse test database of the test suite

The solver fingerprint (``aero.database.solver_fingerprint``: ``SOLVER_VERSION``, the
solver's numerical constants and shipped data) is the one the build stores in the file's
``solver_fingerprint`` attribute and keys its checkpoints with.

A missing database is built (saying so on stderr, with a progress bar), a killed build
resumes from its checkpoints, and concurrent callers wait for one another (a lock file).

Envelope files (``load_envelope``): TOML, validated like vehicle files (errors name the file,
the key, the value and what is allowed). Shipped: ``default`` (the paper's Table 4 extended
down to throttle 0) and ``test`` (same ranges, coarse axes) in ``twing_sim/database/envelopes``::

    name? = "default"                  (default: the file stem)
    deflections_deg? = [5.0, 15.0]     (tabulated control deflections, > 0; each surface is
                                        also tabulated at its full travel; both signs)
    [low] and [high], each:
      V_mps | V_fps      signed airspeed axis, m/s or ft/s (exactly one of the two)
      alpha_deg          angle-of-attack axis, -90..90
      beta_deg           sideslip axis, -90..90 (>= 0 with mirror_beta: the solved half)
      throttle           throttle axis, 0..1
      mirror_beta?       false (true: beta < 0 from the vehicle's left-right symmetry)

Each axis is an array (strictly increasing) or ``{ min = .., max = .., n = .. }`` (n evenly
spaced values, ends included). The high regime starts at the low regime's top speed.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from twing_sim.vehicle.validation import ConfigError, Table, content_hash, load_toml

if TYPE_CHECKING:  # the solver loads on first use, not with this module
    from aero.envelope import Envelope

__all__ = ["REBUILD_TRIGGERS", "EnvelopeFileError", "LoadedEnvelope", "build", "cache_dir",
           "cache_key", "cache_key_of_file", "database_path", "load_envelope", "load_or_build",
           "shipped_envelopes", "test_database"]

#: What makes the cache build a new database (the key changes) and what never does. The
#: CG is in the key: the rate derivatives are taken about it and a CG move changes them by
#: terms (dF/dv of the translational velocity omega x d) that the file does not store, so a
#: moment transfer alone would not reproduce a rebuild (docs/getting-started.md).
REBUILD_TRIGGERS = {
    "rebuild": ("surface geometry and sections", "control-surface layout and travel",
                "body", "propellers (geometry, blades, position, axis, sections)",
                "engine curves of the propellers", "CG position ([mass] cg_m)",
                "reference area/chord/span", "grid", "envelope content",
                "solver model form (default, paper)",
                "solver version or fingerprint (numerical constants, shipped data)"),
    "no rebuild": ("vehicle name and description", "mass", "inertia", "sensors", "bridge",
                   "contact points", "servo bandwidth and rate limits", "envelope name",
                   "file formatting (comments, key order, 1 vs 1.0)"),
}

FT = 0.3048
_NAME = r"[A-Za-z][A-Za-z0-9_\-]*"
_MAX_SPEED_MPS = 200.0


class EnvelopeFileError(ConfigError):
    """An envelope file is missing, malformed or has an invalid value."""


@dataclass(frozen=True)
class LoadedEnvelope:
    """An envelope file: the ``aero.envelope.Envelope``, its text, content hash and path."""

    envelope: Envelope
    text: str
    hash: str
    path: Path

    @property
    def name(self) -> str:
        return self.envelope.name


# --------------------------------------------------------------------------- envelope files
def _envelope_dir():
    return resources.files("twing_sim.database").joinpath("envelopes")


def shipped_envelopes() -> tuple[str, ...]:
    """Names of the envelope files shipped in ``twing_sim/database/envelopes``."""
    return tuple(sorted(p.name[:-5] for p in _envelope_dir().iterdir()
                        if p.name.endswith(".toml")))


def _axis(t: Table, key: str, *, lo: float, hi: float, scale: float = 1.0) -> tuple:
    import numpy as np

    value = t.data.get(key)
    if isinstance(value, dict):
        sub = t.table(key)
        sub.allow(("min", "max", "n"))
        start = sub.number("min", ge=lo, le=hi)
        stop = sub.number("max", ge=start, le=hi)
        n = sub.integer("n", ge=1 if stop == start else 2, le=1000)
        if n == 1:
            values = [start]
        else:
            if stop == start:
                sub.fail("max", stop, f"a number > min = {start:g}", "empty range")
            values = np.linspace(start, stop, n).tolist()
    else:
        if value is not None and not isinstance(value, list):
            t.fail(key, value, "an array of numbers or a table {min, max, n}",
                   f"wrong type {type(value).__name__}")
        values = list(t.numbers(key, ge=lo, le=hi, increasing=True))
    return tuple(float(v) * scale + 0.0 for v in values)


def _regime(t: Table, top_speed_mps: float | None):
    import numpy as np

    from aero.envelope import Regime

    t.allow(("alpha_deg", "beta_deg", "throttle"), ("V_mps", "V_fps", "mirror_beta"))
    keys = [k for k in ("V_mps", "V_fps") if t.has(k)]
    if len(keys) != 1:
        t.fail("V_mps", keys or None, "exactly one of V_mps (m/s) or V_fps (ft/s)",
               "missing key" if not keys else "airspeed given twice")
    vkey = keys[0]
    scale = FT if vkey == "V_fps" else 1.0
    lim = _MAX_SPEED_MPS / scale
    speeds = _axis(t, vkey, lo=-lim, hi=lim, scale=scale)
    if top_speed_mps is not None and speeds[0] != top_speed_mps:
        t.fail(vkey, [s / scale for s in speeds], f"an axis starting at the low regime's top "
               f"speed {top_speed_mps / scale:g}", "the regimes do not join")
    mirror = t.boolean("mirror_beta", False)
    alpha = _axis(t, "alpha_deg", lo=-90.0, hi=90.0)
    beta = _axis(t, "beta_deg", lo=0.0 if mirror else -90.0, hi=90.0)
    throttle = _axis(t, "throttle", lo=0.0, hi=1.0)
    return Regime(speeds, tuple(np.radians(alpha).tolist()), tuple(np.radians(beta).tolist()),
                  throttle, mirror)


def load_envelope(name_or_path: str | Path) -> LoadedEnvelope:
    """Load and validate an envelope: a shipped name (``"default"``, ``"test"``) or a path."""
    import numpy as np

    from aero.envelope import Envelope

    if isinstance(name_or_path, str) and name_or_path in shipped_envelopes():
        ctx = resources.as_file(_envelope_dir().joinpath(f"{name_or_path}.toml"))
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise EnvelopeFileError(str(path), "", str(name_or_path),
                                    "an envelope TOML file or a shipped envelope name ("
                                    + ", ".join(shipped_envelopes()) + ")",
                                    "no such file or shipped name")
        ctx = contextlib.nullcontext(path)
    with ctx as path:
        path = Path(path)
        root = load_toml(path, EnvelopeFileError)
        text = path.read_text(encoding="utf-8")
    root.allow(("low", "high"), ("name", "deflections_deg"))
    name = root.string("name", path.stem, pattern=_NAME,
                       pattern_words="(a letter, then letters, digits, '_' or '-')")
    defl = root.numbers("deflections_deg", (5.0, 15.0), gt=0.0, le=60.0, increasing=True)
    low = _regime(root.table("low"), None)
    high = _regime(root.table("high"), low.airspeed_mps[-1])
    env = Envelope(name, low, high, tuple(np.radians(defl).tolist()))
    digest = content_hash({"low": env.low, "high": env.high,
                           "deflections_rad": env.deflections_rad})
    return LoadedEnvelope(env, text, digest, path)


# --------------------------------------------------------------------------- the cache
def cache_dir() -> Path:
    """``$TWING_SIM_CACHE_DIR``, else ``platformdirs.user_cache_dir("twing-sim")``."""
    env = os.environ.get("TWING_SIM_CACHE_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("twing-sim"))


def _vehicle(vehicle):
    from twing_sim.vehicle.model import Vehicle, load_vehicle

    return vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)


def _envelope(envelope) -> LoadedEnvelope:
    return envelope if isinstance(envelope, LoadedEnvelope) else load_envelope(envelope)


def _model(model: str) -> str:
    from aero.cases import MODELS

    if model not in MODELS:
        raise ValueError(f"model {model!r}: expected one of {', '.join(MODELS)}")
    return model


def _key(aero_hash: str, fingerprint: str, n_span: int, n_chord: int,
         envelope_hash: str, model: str = "default") -> str:
    fields = {"aero_hash": aero_hash, "solver_fingerprint": fingerprint,
              "grid": [int(n_span), int(n_chord)], "envelope": envelope_hash}
    if model != "default":  # the default form keeps the key of the files made before models
        fields["model"] = model
    return content_hash(fields)


def _file_name(n_span: int, n_chord: int, key: str) -> str:
    return f"aero-{int(n_span)}x{int(n_chord)}-{key[:20]}.nc"


def cache_key(vehicle, grid: str = "medium",
              envelope: str | Path | LoadedEnvelope = "default", model: str = "default") -> str:
    """The content key of a database (sha256 hex): the vehicle's ``aero_hash``, the solver
    fingerprint, the grid's panel counts, the envelope's content hash and the solver's model
    form (``aero.cases.MODELS``; ValueError for another)."""
    from aero.database import solver_fingerprint
    from aero.mesh import Grid

    model = _model(model)
    vehicle, env = _vehicle(vehicle), _envelope(envelope)
    g = Grid.parse(grid)
    return _key(vehicle.aero_hash, solver_fingerprint(), g.n_span, g.n_chord, env.hash, model)


def cache_key_of_file(attrs) -> tuple[str, str] | None:
    """``(key, cache file name)`` from a database file's attributes, or None when they lack
    one of ``aero_hash``, ``solver_fingerprint``, ``grid_n_span``, ``grid_n_chord``,
    ``envelope_hash`` (a file without ``solver_model`` is of the default form)."""
    names = ("aero_hash", "solver_fingerprint", "grid_n_span", "grid_n_chord", "envelope_hash")
    if any(n not in attrs for n in names):
        return None
    a, f, n_span, n_chord, e = (attrs[n] for n in names)
    model = str(attrs.get("solver_model", "default"))
    key = _key(str(a), str(f), int(n_span), int(n_chord), str(e), model)
    return key, _file_name(n_span, n_chord, key)


def database_path(vehicle, grid: str = "medium",
                  envelope: str | Path | LoadedEnvelope = "default",
                  model: str = "default") -> Path:
    """Where the cache keeps (or will keep) the database of these inputs: a file named by
    the content key (``cache_key``), shared by every vehicle with the same aero."""
    from aero.mesh import Grid

    g = Grid.parse(grid)
    return cache_dir() / _file_name(g.n_span, g.n_chord,
                                    cache_key(vehicle, grid, envelope, model))


def build(vehicle, out: str | Path, grid: str = "medium",
          envelope: str | Path | LoadedEnvelope = "default", *,
          workers: int | None = None, executor=None, resume: bool = False,
          progress: bool = True, chunk_size: int = 64, model: str = "default") -> Path:
    """Build the database of ``vehicle`` over ``envelope`` with the solver's ``model`` form
    into ``out`` (atomically)."""
    from aero.database import build_database

    model = _model(model)
    vehicle, env = _vehicle(vehicle), _envelope(envelope)
    attrs = {"vehicle_name": vehicle.name, "vehicle_hash": vehicle.hash,
             "aero_hash": vehicle.aero_hash, "envelope_toml": env.text,
             "envelope_name": env.name, "envelope_hash": env.hash}
    return build_database(vehicle.aero, env.envelope, out, grid=grid, attrs=attrs,
                          executor=executor, workers=workers, resume=resume,
                          progress=progress, chunk_size=chunk_size, model=model)


@contextlib.contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover (not POSIX: no lock)
        yield
        return
    with open(path.with_name(path.name + ".lock"), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _valid(path: Path, say: bool = True) -> bool:
    from aero.database import DatabaseError, check_database

    if not path.is_file():
        return False
    try:
        check_database(path)
    except DatabaseError as exc:
        if say:
            print(f"twing-sim: {exc}: rebuilding it", file=sys.stderr, flush=True)
        return False
    return True


def load_or_build(vehicle, grid: str = "medium",
                  envelope: str | Path | LoadedEnvelope = "default", progress: bool = True,
                  *, workers: int | None = None, executor=None, model: str = "default") -> Path:
    """The cached database of these inputs (a Vehicle or a vehicle name/path, a grid spec,
    an envelope name/path, the solver's model form); built first when missing, resuming an
    interrupted build."""
    vehicle, env = _vehicle(vehicle), _envelope(envelope)
    path = database_path(vehicle, grid, env, model)
    if _valid(path, say=False):
        return path
    with _locked(path):
        if _valid(path):  # built meanwhile by another process, or damaged
            return path
        print(f"twing-sim: aero database of {vehicle.name!r} (grid {grid}, envelope "
              f"{env.name!r}, model {model}) not in the cache: building {path}",
              file=sys.stderr, flush=True)
        return build(vehicle, path, grid, env, workers=workers, executor=executor,
                     resume=True, progress=progress, model=model)


def test_database() -> Path:
    """The test suite's database: the ``twing`` vehicle, coarse grid, ``test`` envelope
    (built once, then cached)."""
    return load_or_build("twing", grid="coarse", envelope="test", progress=True)


test_database.__test__ = False  # not a pytest test when imported into a test module
