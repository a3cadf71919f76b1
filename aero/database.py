"""The aero database: every flight condition of an envelope solved, one NetCDF file.

``build_database(geometry, envelope, out)`` solves the distinct conditions of
:func:`aero.envelope.plan` with :func:`aero.cases.solve_condition` through any
``concurrent.futures.Executor`` (default: a process pool of ``workers`` spawned processes,
each single-threaded, so they do not oversubscribe the cores; a ``dask.distributed``
client's ``get_executor()`` works the same), shows a progress bar (tqdm, stderr),
checkpoints the results in chunks (``chunk_size`` conditions, one ``.npz`` each, written
atomically into the work folder ``OUT.work`` next to the output) and, with ``resume=True``,
goes on from the chunks a killed build left. Conditions are solved in :func:`solve_order`:
those that share rotor solutions and meshes one after the other, in the same task
(``_tasks``), so that one worker's ``SolveCache`` finds what they share. It mirrors the
regimes with ``mirror_beta`` (when the vehicle is symmetric,
:func:`aero.envelope.mirror_map`) and writes the file of docs/database_schema.md atomically
(temporary name, then ``os.replace``). Nothing in the file depends on the clock, on the
worker count or on the order in which workers finish: the same inputs give identical data
(and identical bytes). Each task runs one numba and one BLAS thread in whatever executor
runs it (``solve_task``, ``aero.threads``), so a thread pool in this process writes the same
bytes as the process pool; a user's explicit BLAS thread count is kept, and multi-threaded
BLAS rounds the last bits differently (~1e-13 relative). The worker
processes are spawned, so a script that builds must guard its entry point with
``if __name__ == "__main__":`` (as for any spawning multiprocessing code).

``open_database(path)`` reads a file into memory (an ``xarray.Dataset``) and refuses anything
that is not one (``DatabaseError``, naming the file and what is wrong); ``check_database(path)``
does the same with the file read without xarray (``aero.netcdf``: ~0.1 s where xarray takes
~2 s in a fresh process).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
import pickle
import shutil
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

import aero
from aero import bem_kernel, panel
from aero.cases import (
    CaseSettings,
    FlightCondition,
    SolveCache,
    mesh_with_influence,
    solve_condition,
)
from aero.envelope import (
    RATE_CASES,
    REGIMES,
    Envelope,
    MirrorMap,
    Plan,
    control_deflections,
    deflection_axis,
    mirror_arrays,
    mirror_map,
    plan,
)
from aero.geometry import AeroGeometry
from aero.kernel_cache import compile_pending
from aero.mesh import Grid
from aero.propeller import flight_condition_velocity, propeller_frame
from aero.propeller import solve as solve_propeller
from aero.threads import configure as configure_threads
from aero.threads import single_thread_env

__all__ = ["FORMAT", "FORMAT_VERSION", "DatabaseError", "build_database", "check_database",
           "deflection_axis", "open_database", "required_variables", "validate"]

FORMAT = "twing-sim-aero-db"
FORMAT_VERSION = 1
DENSITY_KGPM3 = 1.225
_CHECKPOINT = "twing-sim-aero-db-checkpoint"
#: Per-condition arrays (leading axis: condition), their dims after the regime dims, units.
_FIELDS = {
    "force_viscous": (("axis",), "N"), "moment_viscous": (("axis",), "N m"),
    "force_inviscid": (("axis",), "N"), "moment_inviscid": (("axis",), "N m"),
    "rate_dforce": (("rate_case", "axis"), "N per unit of rate_case (rad/s; 1)"),
    "rate_dmoment": (("rate_case", "axis"), "N m per unit of rate_case (rad/s; 1)"),
    "control_dforce": (("control", "deflection", "axis"), "N"),
    "control_dmoment": (("control", "deflection", "axis"), "N m"),
    "prop_force": (("propeller", "axis"), "N"), "prop_moment": (("propeller", "axis"), "N m"),
    "prop_rpm": (("propeller",), "rev/min"), "prop_power": (("propeller",), "W"),
}
#: Seconds the workers compile the solver kernels before their first conditions, where
#: numba's cache lacks them (a 2-core AMD EPYC, 2026-12-22, the two largest kernels compiled
#: at once in two processes, ``warm_up``: ~10-14 s; 2026-12-21, each worker all: 25-35 s).
WORKER_COMPILE_S = 12
#: The largest kernels a worker process (one numba thread) compiles on its first condition,
#: by the part of the solver that ``warm_up`` compiles them with.
_WORKER_KERNELS = {"propeller": bem_kernel.solve_rows, "panel": panel.projected_influence}
_WORKER_ENV = {**single_thread_env(),  # one numba and one BLAS thread per worker process
               # glibc malloc: the per-condition arrays (0.1-6 MB) come from the heap, which
               # is kept, instead of fresh mmap pages that fault in at every condition
               "MALLOC_MMAP_THRESHOLD_": str(32 * 2**20), "MALLOC_TRIM_THRESHOLD_": str(2**30),
               "MALLOC_TOP_PAD_": str(64 * 2**20)}


class DatabaseError(ValueError):
    """A database file is unreadable or not one, or a build cannot go on."""


# --------------------------------------------------------------------------- solving
@dataclass(frozen=True, eq=False)
class Job:
    """What a worker needs (picklable): the geometry, the case settings and the axes."""

    key: str
    geometry: AeroGeometry
    settings: CaseSettings
    deflection: np.ndarray


_MODELS: dict[str, tuple] = {}  # per worker process: discretised propellers and the
_MODELS_LOCK = threading.Lock()  # SolveCache (aero.cases) by job key


def _models(job: Job) -> tuple:
    """(geometry, discretised propellers, SolveCache) of this worker for the job: the first
    task's geometry object is kept, because the SolveCache keys its meshes and systems by the
    geometry's ``id`` and every task of a process pool unpickles a new copy (equal content)."""
    from aero.propeller import discretise

    with _MODELS_LOCK:
        if job.key not in _MODELS:
            st = job.settings
            _MODELS[job.key] = (job.geometry,
                                tuple(discretise(p, st.n_radial, st.n_azimuth, model=st.model)
                                      for p in job.geometry.propellers), SolveCache())
        return _MODELS[job.key]


def solve_conditions(job: Job, conditions: np.ndarray) -> dict[str, np.ndarray]:
    """The task: conditions (n, 4) -> the per-condition arrays of ``_FIELDS``."""
    geometry, models, cache = _models(job)
    expect = control_deflections(geometry, job.settings)
    rows: dict[str, list] = {k: [] for k in _FIELDS}
    for v, a, b, t in np.asarray(conditions, dtype=float):
        where = (f"V = {v:g} m/s, alpha = {np.degrees(a):g} deg, beta = {np.degrees(b):g} deg, "
                 f"throttle = {t:g}")
        try:
            r = solve_condition(geometry, FlightCondition(float(v), float(a), float(b),
                                                              float(t), DENSITY_KGPM3),
                                job.settings, models, cache=cache, flow_cases=RATE_CASES)
        except Exception as exc:
            raise RuntimeError(f"solving {where}: {type(exc).__name__}: {exc}") from exc
        if r.strips["controls"] != expect:
            raise RuntimeError("solve_condition tabulated other deflections than expected")
        if not np.all(np.isfinite([r.viscous_force_N, r.viscous_moment_Nm])):
            raise RuntimeError(f"non-finite loads at {where}")
        rows["force_viscous"].append(r.viscous_force_N[0])
        rows["moment_viscous"].append(r.viscous_moment_Nm[0])
        rows["force_inviscid"].append(r.inviscid_force_N[0])
        rows["moment_inviscid"].append(r.inviscid_moment_Nm[0])
        der = r.derivatives(viscous=True)
        rows["rate_dforce"].append([der[c]["force_body"] for c in RATE_CASES])
        rows["rate_dmoment"].append([der[c]["moment_body"] for c in RATE_CASES])
        inc = r.control_increments(viscous=True)
        for key, what in (("control_dforce", "force_body_N"),
                          ("control_dmoment", "moment_body_Nm")):
            per = np.zeros((len(expect), len(job.deflection), 3))
            for c, name in enumerate(expect):
                x = np.concatenate([[-d for d in expect[name][::-1]], [0.0], expect[name]])
                y = np.insert(inc[name][what], len(expect[name]), 0.0, axis=0)
                for i in range(3):  # exact at its own deflections, held beyond its travel
                    per[c, :, i] = np.interp(job.deflection, x, y[:, i])
            rows[key].append(per)
        sols = r.strips["propellers"]
        rows["prop_force"].append([s.force_body_N[0] for s in sols])
        rows["prop_moment"].append([s.moment_body_Nm[0] for s in sols])
        rows["prop_rpm"].append([s.rpm[0] for s in sols])
        rows["prop_power"].append([s.power_W[0] for s in sols])
    n_prop = len(job.geometry.propellers)  # (shapes also with no propeller)
    tail = {"prop_force": (n_prop, 3), "prop_moment": (n_prop, 3), "prop_rpm": (n_prop,),
            "prop_power": (n_prop,)}
    return {k: np.asarray(v, dtype=float).reshape((len(v), *tail.get(k, np.shape(v)[1:])))
            for k, v in rows.items()}


def solve_task(job: Job, conditions: np.ndarray) -> dict[str, np.ndarray]:
    """``solve_conditions`` on one numba thread (one BLAS thread: ``solve_condition``), in
    whatever worker runs it (a pool process, a dask worker's thread): the workers are the
    parallelism, and their results do not depend on the executor's threads."""
    import numba

    before = numba.get_num_threads()  # numba's count is per calling thread
    numba.set_num_threads(1)
    try:
        return solve_conditions(job, conditions)
    finally:
        numba.set_num_threads(before)


def _worker_init(parent_pid: int) -> None:
    """Process-pool initializer: single-threaded kernels; exit when the parent dies (a
    killed build must not leave its workers behind)."""
    os.environ.update(_WORKER_ENV)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


@contextmanager
def _executor(executor: Executor | None, workers: int, wait_on_exit: bool = True):
    """(submit, window): the executor's submit and how many tasks to keep in flight; without
    ``wait_on_exit`` a pool's processes leave in the background (after their tasks)."""
    if executor is not None:
        yield executor.submit, None
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))

    def submit(fn, *args):  # processes spawn on demand inside submit: give them the env
        saved = {k: os.environ.get(k) for k in _WORKER_ENV}
        os.environ.update(_WORKER_ENV)
        try:
            return pool.submit(fn, *args)
        finally:  # this process keeps its own thread settings
            os.environ.update({k: v for k, v in saved.items() if v is not None})
            for k in (k for k, v in saved.items() if v is None):
                del os.environ[k]

    try:
        yield submit, 4 * workers
    finally:
        pool.shutdown(wait=wait_on_exit, cancel_futures=True)


def compile_notice(log: Callable[[str], None], pending: tuple[str, ...] | None = None) -> bool:
    """Log that the workers compile the solver kernels first (the progress bar stands still
    meanwhile) when numba's cache lacks them: ``pending``, the ``warm_up`` parts to compile
    (default ``warm_up_parts()``, which reads the cache's index files); returns whether it
    did."""
    if not (warm_up_parts() if pending is None else pending):
        return False
    log(f"compiling the solver kernels in the workers (first run only, ~{WORKER_COMPILE_S} s "
        "before the first conditions are done)")
    return True


def warm_up_parts() -> tuple[str, ...]:
    """The ``warm_up`` parts whose kernel numba's cache lacks (``compile_pending``): what a
    local pool's build compiles before its first conditions."""
    return tuple(part for part, k in _WORKER_KERNELS.items() if compile_pending(k))


def warm_up(part: str, job: Job) -> str:
    """Compile one part of the solver kernels into numba's cache in this process: "propeller"
    the blade-element kernel (a power-matched solve of the job's first rotor), "panel" the
    panel influence kernel (the job's mesh without slipstream edges); returns ``part``.

    A local build with a fresh cache runs the parts in processes of their own, in its
    workers' environment (one numba thread: the serial blade-element kernel they call),
    before its workers start (``build_database``): two compile the two largest kernels at
    once (~6 s each on a 2-core AMD EPYC), where each worker's first condition compiled both,
    one after the other; the workers then load them from the cache."""
    if part not in _WORKER_KERNELS:
        raise ValueError(f"warm_up: unknown part {part!r}; expected one of "
                         f"{', '.join(_WORKER_KERNELS)}")
    geometry, models, _ = _models(job)
    if part == "propeller" and models and models[0].propeller.engine is not None:
        solve_propeller(models[0], np.array([[10.0, 0.0, 0.0]]), throttle=0.5)
    elif part == "panel":
        mesh_with_influence(geometry, job.settings.grid, ())
    return part


# --------------------------------------------------------------------------- scheduling
def solve_order(geometry: AeroGeometry, conditions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(order, group): the order in which to solve ``conditions`` (N, 4) and, in that order,
    a group number per condition. A group is the conditions with the same throttle and the
    same fundamental rotor problem of every propeller (the axial and in-plane inflow at its
    disc; ``aero.propeller_cache``): they share that rotor solution, hence the slipstream
    edges and the mesh (``aero.cases.SolveCache``), and most perturbed rotor problems
    (the throttle steps; alpha -> -alpha, beta -> -beta; every alpha at beta = +-90 deg and
    every alpha and beta at V = 0 are one condition already, ``aero.envelope.same_flow``).
    Solving a group together, on one worker (``_tasks``), lets the worker's cache find what
    the group shares; a plain index order spreads a group over both workers and far apart
    (each solved 36 % of the default envelope's rotor problems instead of 27.5 % and built
    every mesh afresh). Only the order changes: every condition's result is the same."""
    c = np.asarray(conditions, dtype=float)
    vel = flight_condition_velocity(c[:, 0], c[:, 1], c[:, 2])
    cols = [c[:, 3]]
    for prop in geometry.propellers:
        e1 = propeller_frame(prop.axis)[0]
        axial = vel @ e1
        cols += [axial, np.linalg.norm(vel - axial[:, None] * e1, axis=1)]
    keys = np.round(np.column_stack(cols), 9) + 0.0
    order = np.lexsort(keys.T[::-1])  # stable: index order within a group
    srt = keys[order]
    group = np.cumsum(np.r_[True, np.any(srt[1:] != srt[:-1], axis=1)]) - 1
    return order, group


def _tasks(chunks: list[range], group: np.ndarray, task_size: int, skip) -> list[tuple]:
    """(chunk, start, stop) tasks of at most ``task_size`` consecutive conditions (in solve
    order) within each chunk not in ``skip``, cut at group boundaries where a group fits in
    one task (a larger group is cut into full tasks)."""
    tasks = []
    for k, rng in enumerate(chunks):
        if k in skip:
            continue
        s = rng.start
        while s < rng.stop:
            e = min(s + task_size, rng.stop)
            if e < rng.stop and group[e] == group[e - 1]:  # cut before the group, if it fits
                g0 = int(np.searchsorted(group, group[e - 1]))
                if g0 > s and e - g0 < task_size and int(np.searchsorted(
                        group, group[e - 1], side="right")) - g0 <= task_size:
                    e = g0
            tasks.append((k, s, e))
            s = e
    return tasks


# --------------------------------------------------------------------------- checkpoints
class _WorkDir:
    """Chunk checkpoints of one build (``OUT.work/``): a manifest and ``chunk_NNNNN.npz``."""

    def __init__(self, folder: Path, key: str, conditions: np.ndarray, chunk_size: int):
        self.folder, self.key, self.conditions = folder, key, conditions
        self.chunk_size = chunk_size

    def chunks(self) -> list[range]:
        n, cs = len(self.conditions), self.chunk_size
        return [range(s, min(n, s + cs)) for s in range(0, n, cs)]

    def _path(self, k: int) -> Path:
        return self.folder / f"chunk_{k:05d}.npz"

    def open(self, resume: bool, log) -> dict[int, dict]:
        """Chunks done so far (resume) or a fresh folder; refuses to overwrite checkpoints."""
        manifest = self.folder / "manifest.json"
        old = sorted(self.folder.glob("chunk_*.npz")) if self.folder.is_dir() else []
        if old and not resume:
            raise DatabaseError(f"{self.folder}: checkpoints of an unfinished build are there; "
                                "resume it (--resume) or delete the folder")
        done: dict[int, dict] = {}
        if old:
            try:
                info = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                info = {}
            if info.get("format") != _CHECKPOINT or info.get("key") != self.key:
                raise DatabaseError(f"{self.folder}: its checkpoints belong to another build "
                                    "(vehicle, grid, envelope or solver differ); delete it")
            self.chunk_size = int(info["chunk_size"])
            for k, rng in enumerate(self.chunks()):
                arrays = self._load(k, rng)
                if arrays is not None:
                    done[k] = arrays
            log(f"resuming: {sum(len(self.chunks()[k]) for k in done)} of "
                f"{len(self.conditions)} conditions from the checkpoints in {self.folder}")
        self.folder.mkdir(parents=True, exist_ok=True)
        _atomic_write(manifest, json.dumps({"format": _CHECKPOINT, "key": self.key,
                                            "chunk_size": self.chunk_size}).encode())
        return done

    def _load(self, k: int, rng: range) -> dict | None:
        try:
            with np.load(self._path(k)) as z:
                arrays = {name: z[name] for name in z.files}
        except (OSError, ValueError, EOFError):
            return None
        ok = "conditions" in arrays and np.array_equal(
            arrays["conditions"], self.conditions[rng.start:rng.stop]) and all(
            arrays.get(f, np.empty(0)).shape[:1] == (len(rng),) for f in _FIELDS)
        return {k: v for k, v in arrays.items() if k != "conditions"} if ok else None

    def save(self, k: int, arrays: dict) -> None:
        rng = self.chunks()[k]
        import io

        buf = io.BytesIO()
        np.savez(buf, conditions=self.conditions[rng.start:rng.stop], **arrays)
        _atomic_write(self._path(k), buf.getvalue())

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


# --------------------------------------------------------------------------- build
#: The module-level constants that change the solver's results, as (module, name): with
#: ``SOLVER_VERSION``, the ``CaseSettings`` defaults and the shipped data files they make up
#: ``solver_fingerprint``. A new constant of that kind is added here.
NUMERICAL_CONSTANTS = (
    ("aero.airfoil", "ALPHA_STEP_DEG"), ("aero.airfoil", "MACH_CLIP"),
    ("aero.airfoil", "_ETA_CF"), ("aero.airfoil", "_ETA_DELTA_DEG"), ("aero.airfoil", "_ETA"),
    ("aero.airfoil", "_DELTA_MAX_DEG"), ("aero.airfoil", "_DCLMAX_BASE"),
    ("aero.airfoil", "_K1_CF"), ("aero.airfoil", "_K1"), ("aero.airfoil", "_K2_DELTA_DEG"),
    ("aero.airfoil", "_K2"), ("aero.airfoil", "BLADE_N_CRIT"),
    ("aero.propeller", "RHO0_KGPM3"), ("aero.propeller", "MU0_PAS"),
    ("aero.propeller", "SOUND_SPEED0_MPS"),
    ("aero.vortex_ring", "VRS_COEFFICIENTS"), ("aero.vortex_ring", "_N_VRS_TABLE"),
    ("aero.propeller_cache", "KEY_DECIMALS"),
    ("aero.slipstream", "K_V_MIN"), ("aero.slipstream", "K_V_MAX"),
    ("aero.slipstream", "SLIPSTREAM_VALIDITY_LIMIT"),
    ("aero.mesh", "NAMED_GRIDS"), ("aero.panel", "CORE_FRACTION"),
    ("aero.viscous", "MU_AIR_PAS"), ("aero.viscous", "STILL_AIR_MPS"),
    ("aero.viscous", "STALL_RAMP_RAD"), ("aero.viscous", "LIFT_FLOOR"),
    ("aero.viscous", "CD_CROSSFLOW_ROUND"), ("aero.viscous", "CD_CROSSFLOW_DIAMOND"),
    ("aero.cases", "FLOW_CASES"),
    ("aero.envelope", "FORCE_MIRROR"), ("aero.envelope", "MOMENT_MIRROR"),
    ("aero.envelope", "RATE_CASES"), ("aero.envelope", "RATE_PARITY"),
    ("aero.database", "DENSITY_KGPM3"), ("aero.database", "FORMAT_VERSION"),
)


def _value_bytes(value) -> bytes:
    """A value's exact content: an array's dtype, shape and bytes, else its repr (floats
    round-trip exactly)."""
    if isinstance(value, np.ndarray):
        return f"{value.dtype.str}{value.shape}".encode() + value.tobytes()
    return repr(value).encode()


@functools.lru_cache(maxsize=1)
def solver_fingerprint() -> str:
    """sha256 of what the solver's results depend on besides its inputs: ``SOLVER_VERSION``,
    the ``NUMERICAL_CONSTANTS``, the ``CaseSettings`` defaults and the content of the
    shipped data files (``aero/data``). Cached databases and build checkpoints are keyed by
    it; a docstring, comment or refactoring edit leaves it (and them) alone.

    A developer who changes the numerics in any other way (an algorithm, a tolerance or
    iteration limit inside a kernel, a discretisation) bumps ``aero.SOLVER_VERSION``: nothing
    else tells the caches that the results changed. (Computed once per process:
    ``solver_fingerprint.cache_clear()`` after changing a constant at run time.)
    """
    digest = hashlib.sha256(b"solver " + aero.SOLVER_VERSION.encode() + b"\0")
    for module, name in NUMERICAL_CONSTANTS:
        value = getattr(importlib.import_module(module), name)
        digest.update(f"{module}.{name}=".encode() + _value_bytes(value) + b"\0")
    digest.update(b"CaseSettings=" + repr(CaseSettings()).encode() + b"\0")
    root = Path(aero.__file__).resolve().parent / "data"
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return digest.hexdigest()


def build_key(geometry: AeroGeometry, settings: CaseSettings, p: Plan, aero_hash: str = ""
              ) -> str:
    """Identity of a build's results (checkpoints are resumed only under the same key)."""
    geo = aero_hash or hashlib.sha256(pickle.dumps(geometry)).hexdigest()
    grid = Grid.parse(settings.grid)
    text = json.dumps({"geometry": geo, "solver": aero.SOLVER_VERSION,
                       "fingerprint": solver_fingerprint(),
                       "grid": [grid.n_span, grid.n_chord], "settings": repr(settings),
                       "conditions": hashlib.sha256(p.conditions.tobytes()).hexdigest()})
    return hashlib.sha256(text.encode()).hexdigest()


def build_database(geometry: AeroGeometry, envelope: Envelope, out: str | Path, *,
                   grid: str = "medium", attrs: dict | None = None,
                   executor: Executor | None = None, workers: int | None = None,
                   resume: bool = False, progress: bool = True, chunk_size: int = 64,
                   task_size: int = 12, log: Callable[[str], None] | None = None,
                   model: str = "default") -> Path:
    """Solve ``envelope`` for ``geometry`` and write the database file ``out``.

    Parameters
    ----------
    geometry : AeroGeometry
        The vehicle's aero geometry (``Vehicle.aero``).
    envelope : Envelope
        The flight conditions to solve (``aero.envelope``; the cache's envelope files).
    out : str or Path
        The NetCDF file to write (to a temporary name, renamed when complete).
    grid : str
        Panel grid: ``coarse``, ``medium``, ``fine`` or ``NxM`` per semispan.
    attrs : dict or None
        Provenance attributes to store (``vehicle_name``, ``aero_hash``, ``envelope_toml``,
        ``envelope_hash``, ...).
    executor : concurrent.futures.Executor or None
        Where to solve (not shut down here; a ``dask.distributed`` client scales out); None:
        ``workers`` spawned single-threaded processes (default ``os.cpu_count()``), so the
        data do not depend on the worker count.
    resume : bool
        Continue from the checkpoints of an interrupted build of the same inputs.
    progress : bool
        Show a progress bar on stderr.
    chunk_size, task_size : int
        Conditions per checkpoint chunk and per task.
    log : callable or None
        Where log lines go (default: stderr).
    model : str
        The solver's model form (``aero.cases.MODELS``: "default", or "paper" for the paper's
        method where the models differ); stored in the ``solver_model`` attribute.

    Returns
    -------
    Path
        ``out``.
    """
    log = log or (lambda message: print(f"twing-sim: {message}", file=sys.stderr, flush=True))
    configure_threads()  # idle OpenMP threads asleep, here and in the spawned workers
    out = Path(out)
    attrs = dict(attrs or {})
    settings = CaseSettings(grid=grid, deflections_rad=tuple(envelope.deflections_rad),
                            model=model)  # an unknown model fails here, before any solve
    Grid.parse(grid)  # a bad grid fails before anything is solved
    try:
        mirror: MirrorMap | None = mirror_map(geometry)
    except ValueError as exc:
        mirror = None
        if envelope.low.mirror_beta or envelope.high.mirror_beta:
            log(f"not mirroring beta: the vehicle is not symmetric ({exc}); solving both signs")
    p = plan(envelope, symmetric=mirror is not None)
    key = build_key(geometry, settings, p, attrs.get("aero_hash", ""))
    job = Job(key, geometry, settings, deflection_axis(geometry, settings))
    order, group = solve_order(geometry, p.conditions)
    conditions = p.conditions[order]  # solve order; checkpoints hold them in this order
    work = _WorkDir(out.with_name(out.name + ".work"), key, conditions, max(1, chunk_size))
    done = work.open(resume, log)
    chunks = work.chunks()
    tasks = _tasks(chunks, group, max(1, task_size), done)
    workers = max(1, workers or os.cpu_count() or 1)
    n_done = sum(len(chunks[k]) for k in done)
    log(f"aero database: {len(p.conditions)} conditions ({len(p.conditions) - n_done} to "
        f"solve), grid {grid}, model {model}, "
        + ("executor " + type(executor).__name__ if executor else f"{workers} workers"))
    warm = warm_up_parts() if executor is None and tasks else ()  # what a fresh cache lacks
    compile_notice(log, warm)
    from tqdm import tqdm

    bar = tqdm(total=len(p.conditions), initial=n_done, unit="cond", desc="aero database",
               file=sys.stderr, disable=not progress, smoothing=0.1,
               mininterval=0.1 if sys.stderr.isatty() else 5.0)
    pending: dict[Future, tuple] = {}
    parts: dict[int, dict[int, dict]] = {}
    try:
        if warm:  # a fresh cache: the kernels compiled first, in processes of their own
            # (``warm_up``), which leave while the workers start
            with _executor(None, min(len(warm), workers), wait_on_exit=False) as (submit, _):
                for fut in [submit(warm_up, part, job) for part in warm]:
                    fut.result()
        with _executor(executor, workers) as (submit, window):
            todo = list(reversed(tasks))
            while todo or pending:
                while todo and (window is None or len(pending) < window):
                    task = todo.pop()
                    pending[submit(solve_task, job, conditions[task[1]:task[2]])] = task
                finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for fut in finished:
                    k, s, e = pending.pop(fut)
                    parts.setdefault(k, {})[s] = fut.result()
                    bar.update(e - s)
                    if sum(len(a["prop_rpm"]) for a in parts[k].values()) == len(chunks[k]):
                        got = parts.pop(k)
                        done[k] = {f: np.concatenate([got[s0][f] for s0 in sorted(got)])
                                   for f in _FIELDS}
                        work.save(k, done[k])
    except BaseException:
        for fut in pending:
            fut.cancel()
        bar.close()
        kept = sum(len(chunks[k]) for k in done)
        log(f"build stopped: {kept} of {len(p.conditions)} conditions are checkpointed in "
            f"{work.folder}; run it again with --resume (resume=True) to go on")
        raise
    bar.close()
    data = {}
    for f in _FIELDS:  # back from the solve order to the plan's
        data[f] = np.empty_like(np.concatenate([done[k][f] for k in range(len(chunks))]))
        data[f][order] = np.concatenate([done[k][f] for k in range(len(chunks))])
    ds = assemble(p, data, job, mirror, attrs)
    write_dataset(ds, out)
    work.remove()
    return out


# --------------------------------------------------------------------------- the file
def assemble(p: Plan, data: dict, job: Job, mirror: MirrorMap | None, attrs: dict):
    """The xarray Dataset of docs/database_schema.md from the per-condition arrays."""
    import xarray as xr

    geo = job.geometry
    n = len(p.conditions)
    full = data
    if mirror is not None:
        mirrored = mirror_arrays(data, mirror, job.deflection)
        full = {k: np.concatenate([data[k], mirrored[k]]) for k in data}
    coords = {"axis": ("axis", ["x", "y", "z"]),
              "propeller": ("propeller", [pr.name for pr in geo.propellers]),
              "propeller_y_m": ("propeller", [float(pr.position_m[1]) for pr in geo.propellers],
                                {"units": "m", "description": "body y of the disc centre"}),
              "control": ("control", [c.name for s in geo.surfaces for c in s.control_surfaces]),
              "deflection": ("deflection", job.deflection, {"units": "rad"}),
              "rate_case": ("rate_case", list(RATE_CASES))}
    variables = {}
    for name in REGIMES:
        rp = p.regimes[name]
        dims = (f"V_{name}", f"alpha_{name}", f"beta_{name}", f"throttle_{name}")
        for dim, values, unit in zip(dims, (rp.airspeed_mps, rp.alpha_rad, rp.beta_rad,
                                            rp.throttle), ("m/s", "rad", "rad", "1"),
                                     strict=True):
            coords[dim] = (dim, values, {"units": unit})
        coords[dims[2]][2]["mirrored_beta"] = int(rp.mirrored_beta)
        index = np.where(rp.mirrored, rp.index + n, rp.index)
        for key, (extra, unit) in _FIELDS.items():
            values = full[key][index]  # regime dims first, then the field's own
            lead = [d for d in extra if d != "axis"]
            values = np.moveaxis(values, list(range(4, 4 + len(lead))), list(range(len(lead))))
            variables[f"{key}_{name}"] = (tuple(lead) + dims + (("axis",) if "axis" in extra
                                                                 else ()),
                                          values, {"units": unit})
        variables[f"solved_{name}"] = (dims, (~rp.mirrored).astype(np.int8),
                                       {"units": "1", "description": "1 solved, 0 mirrored"})
    grid = Grid.parse(job.settings.grid)
    st = job.settings
    base = {"vehicle_name": "", "vehicle_hash": "", "aero_hash": "", "envelope_toml": "",
            "envelope_name": "", "envelope_hash": ""}
    ds_attrs = {**base, **{k: v for k, v in attrs.items() if v is not None},
                "solver_version": aero.SOLVER_VERSION, "solver_fingerprint": solver_fingerprint(),
                "grid": str(st.grid), "solver_model": str(st.model),
                "grid_n_span": grid.n_span, "grid_n_chord": grid.n_chord,
                "density_kgpm3": DENSITY_KGPM3, "conditions": int(n),
                "mirrored_beta": int(mirror is not None),
                "case_settings": json.dumps({f.name: getattr(getattr(st, f.name), "name",
                                                                 getattr(st, f.name))
                                             for f in fields(st) if f.name != "grid"}),
                "format": FORMAT, "format_version": FORMAT_VERSION}
    return xr.Dataset(variables, coords=coords, attrs=ds_attrs)


def write_dataset(ds, path: str | Path) -> None:
    """Write ``ds`` to ``path`` atomically (a temporary name in the same folder, renamed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def required_variables() -> dict[str, tuple[str, ...]]:
    """{variable: dims} every database file has (coordinates included)."""
    req: dict[str, tuple[str, ...]] = {c: (c,) for c in ("axis", "propeller", "control",
                                                          "deflection", "rate_case")}
    req["propeller_y_m"] = ("propeller",)
    for name in REGIMES:
        dims = (f"V_{name}", f"alpha_{name}", f"beta_{name}", f"throttle_{name}")
        req.update({d: (d,) for d in dims})
        for key, (extra, _) in _FIELDS.items():
            lead = tuple(d for d in extra if d != "axis")
            req[f"{key}_{name}"] = lead + dims + (("axis",) if "axis" in extra else ())
        req[f"solved_{name}"] = dims
    return req


_ATTRS = ("vehicle_name", "vehicle_hash", "aero_hash", "solver_version", "grid",
          "envelope_toml", "density_kgpm3", "conditions", "format", "format_version")


def validate(ds, source: str | Path = "dataset") -> None:
    """Raise ``DatabaseError`` unless ``ds`` (an ``xarray.Dataset`` or an
    ``aero.netcdf.StoredFile``) is a database of this format."""
    fmt = ds.attrs.get("format")
    if fmt != FORMAT:
        raise DatabaseError(f"{source}: not a twing-sim aero database (attribute format = "
                            f"{fmt!r}, expected {FORMAT!r})")
    version = ds.attrs.get("format_version")
    if version != FORMAT_VERSION:
        raise DatabaseError(f"{source}: format_version {version!r} is not supported (this "
                            f"version reads {FORMAT_VERSION})")
    missing = [a for a in _ATTRS if a not in ds.attrs]
    if missing:
        raise DatabaseError(f"{source}: missing attributes {', '.join(missing)}")
    bad = [f"{v} (dims {tuple(ds[v].dims)}, expected {d})" if v in ds.variables else v
           for v, d in required_variables().items()
           if v not in ds.variables or tuple(ds[v].dims) != d]
    if bad:
        raise DatabaseError(f"{source}: damaged or foreign database: missing or malformed "
                            f"variables {', '.join(bad)}")
    for v in ds.data_vars:
        if ds[v].dtype.kind == "f" and not np.all(np.isfinite(ds[v].values)):
            raise DatabaseError(f"{source}: variable {v} holds non-finite values")


def _read_checked(path: str | Path, read):
    """``read(path)`` of an existing file, validated; ``DatabaseError`` on any failure."""
    path = Path(path)
    if not path.is_file():
        raise DatabaseError(f"{path}: no such database file")
    try:
        ds = read(path)
    except Exception as exc:  # h5py / xarray raise many kinds on a damaged file
        raise DatabaseError(f"{path}: cannot be read as a NetCDF4 database file "
                            f"({type(exc).__name__}: {exc})") from None
    validate(ds, path)
    return ds


def _read_xarray(path: Path):
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def open_database(path: str | Path):
    """Read a database file into memory as an ``xarray.Dataset`` (the file is closed again)
    and validate it."""
    return _read_checked(path, _read_xarray)


def check_database(path: str | Path):
    """``open_database`` without xarray: the file read by ``aero.netcdf.read_netcdf`` and
    validated; returns the ``aero.netcdf.StoredFile``."""
    from aero.netcdf import read_netcdf

    return _read_checked(path, read_netcdf)
