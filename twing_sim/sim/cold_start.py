"""A fresh install's first compile of the plant kernels: the notice and the compile helper.

The notice: one stderr line when a path users wait on is about to compile the plant kernels
(a first ``step()`` that compiles for ~half a minute would look hung), nothing when numba's
on-disk cache has them. Checked against the kernel the path will call first (``Simulator``
checks its serial or parallel step kernel; ``compile_pending`` is ``aero.kernel_cache``'s,
which the database build's notice uses too).

The helper: numba compiles under one process-wide lock, so a process compiles on one core.
``compile_ahead`` starts a child process that compiles the step kernel for the signature the
simulator will call it with, into numba's on-disk cache, while the simulator's process goes
on with everything else it compiles before the first step (its set-up kernels, the lookup
through the Python API, trim, the env's kernels); the first step waits for the child, then
loads the kernel from the cache (issue 17 item 1: the step's tree is about half of a first
step's compile). Where the child fails or predicted another signature the process compiles
the kernel itself, as it would without a helper. ``TWING_SIM_COMPILE_HELPER=0`` turns it off;
it is off on one CPU. ``spawn_helper`` starts the child before the signature is known (it
imports numba and the kernel's module, ~1 s, while the process builds what gives the
signature); the child leaves without the interpreter's teardown once numba has saved the
kernel (freeing the compiled modules took ~1 s of the first step's wait).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import weakref

from aero.kernel_cache import compile_pending

__all__ = ["COLD_COMPILE_S", "HELPER_ENV", "CompileHelper", "compile_ahead", "compile_notice",
           "compile_pending", "job_bytes", "spawn_helper"]

#: Seconds of the plant kernels' first compilation on a 2-core AMD EPYC (the first env,
#: vector env and scenario steps' 12-15 s with the compile helper, medians, 2026-12-21:
#: ``benchmarks/bench_cold_start.py``).
COLD_COMPILE_S = 15
#: Environment variable: "0" compiles in the calling process only (no helper process).
HELPER_ENV = "TWING_SIM_COMPILE_HELPER"

# The child: import the kernel's module (argv[1]) while the parent works out the signature,
# then compile one of its dispatchers for one signature (its name and numba types, pickled as
# numba's own cache index pickles types, on stdin; nothing: exit) and leave at once (numba has
# written the cache files; the teardown would only free the compiled modules).
_CHILD = ("import importlib, os, pickle, sys\n"
          "module = importlib.import_module(sys.argv[1])\n"
          "job = sys.stdin.buffer.read()\n"
          "if job:\n"
          "    name, signature = pickle.loads(job)\n"
          "    getattr(module, name).compile(signature)\n"
          "sys.stderr.flush()\n"
          "os._exit(0)\n")


def compile_notice(dispatcher, what: str = "the plant kernels",
                   seconds: float = COLD_COMPILE_S) -> bool:
    """One stderr line, "twing-sim: compiling the plant kernels (first run only, ~N s)",
    when ``compile_pending(dispatcher)``: a first step that compiles would look hung.
    Returns whether it printed."""
    if not compile_pending(dispatcher):
        return False
    print(f"twing-sim: compiling {what} (first run only, ~{seconds:.0f} s)", file=sys.stderr,
          flush=True)
    return True


class CompileHelper:
    """A child process compiling one dispatcher for one signature into numba's disk cache
    (``spawn_helper``, then ``compile``; or ``compile_ahead``). ``wait()`` before the first
    call: the call then loads what the child compiled. The child is terminated if this
    process exits first (numba writes its cache files atomically: nothing half-written
    stays); a child given no job exits when this process ends or ``cancel``s it."""

    def __init__(self, process: subprocess.Popen, log) -> None:
        self.process, self._log = process, log
        self._finalizer = weakref.finalize(self, _terminate, process, log)  # also at exit

    def compile(self, job: bytes) -> bool:
        """Hand the child its job (``job_bytes``: compile a dispatcher of its module for a
        signature). False where the child had its job already or is gone: the caller compiles
        the kernel itself."""
        return self._send(job)

    def cancel(self) -> None:
        """No job after all: the child exits."""
        self._send(b"")

    def _send(self, job: bytes) -> bool:
        """Write ``job`` and close the child's input (it reads to the end, then compiles or
        leaves); False where it had its job already or is gone."""
        pipe = self.process.stdin
        if pipe is None or pipe.closed:
            return False
        try:
            pipe.write(job)
            pipe.close()
            return True
        except OSError:  # the child died at start
            return False

    def wait(self, timeout_s: float = 900.0) -> bool:
        """Block until the child is done (at most ``timeout_s``, then it is terminated);
        whether it compiled (exit status 0)."""
        try:
            ok = self.process.wait(timeout_s) == 0
        except subprocess.TimeoutExpired:
            ok = False
        self._finalizer()
        return ok


def _terminate(process: subprocess.Popen, log) -> None:
    if process.poll() is None:
        process.terminate()
        process.wait()
    log.close()


# The helpers this process started, by their job: a second simulator of the same types
# (a trim model's, built while the first one's helper runs) joins the running helper
# instead of starting another compile of the same kernel; and the children spawned without a
# job yet, by module. Process-wide like numba's own table of compiled kernels, which they
# stand in for until the child is done.
_STARTED: dict[tuple[str, bytes], CompileHelper] = {}
_SPARE: dict[str, CompileHelper] = {}


def _helpers_allowed() -> bool:
    if os.environ.get(HELPER_ENV, "1").strip() == "0":
        return False
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    return cpus >= 2


def spawn_helper(dispatcher) -> CompileHelper | None:
    """Start a compile helper for ``dispatcher`` before its signature is known: the child
    imports numba and the dispatcher's module meanwhile (~1 s), and ``compile_ahead`` hands
    it the signature. None where ``compile_ahead`` would start none (nothing pending,
    helpers off, one CPU) or a helper of the module is compiling (a simulator built
    meanwhile most likely joins it: ``compile_ahead`` starts a child if not); a spare child
    already started is returned again."""
    if not (compile_pending(dispatcher) and _helpers_allowed()):
        return None
    module = dispatcher.py_func.__module__
    spare = _SPARE.get(module)
    if spare is not None and spare.process.poll() is None:
        return spare
    if any(key[0] == module and h.process.poll() is None for key, h in _STARTED.items()):
        return None
    helper = _spawn(module)
    if helper is not None:
        _SPARE[module] = helper
    return helper


def _spawn(module: str) -> CompileHelper | None:
    """A child importing ``module``, waiting for its job; None where none starts."""
    env = dict(os.environ)  # the same numba settings and cache; this process's import path
    env["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
    log = tempfile.TemporaryFile()
    try:
        return CompileHelper(subprocess.Popen([sys.executable, "-c", _CHILD, module],
                                              stdin=subprocess.PIPE,
                                              stdout=subprocess.DEVNULL, stderr=log, env=env),
                             log)
    except OSError:  # no process to start: compile here
        log.close()
        return None


def job_bytes(name: str, signature: tuple) -> bytes:
    """A helper's job: compile dispatcher ``name`` of its module for ``signature`` (numba
    types, pickled as numba's own cache index pickles them; raises where they cannot be)."""
    return pickle.dumps((name, tuple(signature)))


def compile_ahead(dispatcher, signature: tuple) -> CompileHelper | None:
    """Start compiling ``dispatcher`` (a module-level compiled function cached on disk,
    ``numba.njit(**aero.kernel_cache.JIT)``) for ``signature`` (a tuple of numba types, what
    ``numba.typeof`` gives the arguments it will be called with) in a child process, into
    numba's on-disk cache: the child ``spawn_helper`` started for its module, or a new one.

    Returns the ``CompileHelper``, or None where there is nothing to gain: the kernel is
    compiled in this process or cached on disk (``compile_pending``), helpers are off
    (``TWING_SIM_COMPILE_HELPER=0``) or the process has one CPU."""
    func = dispatcher.py_func
    if not (compile_pending(dispatcher) and _helpers_allowed()):
        spare = _SPARE.pop(func.__module__, None)
        if spare is not None:
            spare.cancel()
        return None
    try:
        job = job_bytes(func.__name__, signature)
    except Exception:  # a type numba cannot pickle: it cannot cache the kernel either
        return None
    key = (func.__module__, job)
    if key in _STARTED:
        return _STARTED[key]
    helper = _SPARE.pop(func.__module__, None)
    if helper is None or helper.process.poll() is not None:
        helper = _spawn(func.__module__)
    if helper is None or not helper.compile(job):
        return None  # this process compiles the kernel itself
    _STARTED[key] = helper
    return helper
