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
it is off on one CPU.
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
           "compile_pending"]

#: Seconds of the plant kernels' first compilation on a 2-core AMD EPYC (the first env step's
#: ~21 s wall with the compile helper, 2026-12-21: ``benchmarks/bench_cold_start.py``).
COLD_COMPILE_S = 20
#: Environment variable: "0" compiles in the calling process only (no helper process).
HELPER_ENV = "TWING_SIM_COMPILE_HELPER"

# The child: compile one dispatcher for one signature (numba types, pickled as numba's own
# cache index pickles them) and exit; nothing else is imported or run.
_CHILD = ("import importlib, pickle, sys\n"
          "module, name, signature = pickle.load(sys.stdin.buffer)\n"
          "getattr(importlib.import_module(module), name).compile(signature)\n")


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
    (``compile_ahead``). ``wait()`` before the first call: the call then loads what the
    child compiled. The child is terminated if this process exits first (numba writes its
    cache files atomically: nothing half-written stays)."""

    def __init__(self, process: subprocess.Popen, log) -> None:
        self.process, self._log = process, log
        self._finalizer = weakref.finalize(self, _terminate, process, log)  # also at exit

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


# The helpers this process started, by their payload: a second simulator of the same types
# (a trim model's, built while the first one's helper runs) joins the running helper
# instead of starting another compile of the same kernel. Process-wide like numba's own
# table of compiled kernels, which it stands in for until the child is done.
_STARTED: dict[bytes, CompileHelper] = {}


def _helpers_allowed() -> bool:
    if os.environ.get(HELPER_ENV, "1").strip() == "0":
        return False
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    return cpus >= 2


def compile_ahead(dispatcher, signature: tuple) -> CompileHelper | None:
    """Start compiling ``dispatcher`` (a module-level compiled function cached on disk,
    ``numba.njit(**aero.kernel_cache.JIT)``) for ``signature`` (a tuple of numba types, what
    ``numba.typeof`` gives the arguments it will be called with) in a child process, into
    numba's on-disk cache.

    Returns the ``CompileHelper``, or None where there is nothing to gain: the kernel is
    compiled in this process or cached on disk (``compile_pending``), helpers are off
    (``TWING_SIM_COMPILE_HELPER=0``) or the process has one CPU."""
    if not (compile_pending(dispatcher) and _helpers_allowed()):
        return None
    func = dispatcher.py_func
    try:
        payload = pickle.dumps((func.__module__, func.__name__, tuple(signature)))
    except Exception:  # a type numba cannot pickle: it cannot cache the kernel either
        return None
    if payload in _STARTED:
        return _STARTED[payload]
    env = dict(os.environ)  # the same numba settings and cache; this process's import path
    env["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
    log = tempfile.TemporaryFile()
    try:
        process = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, stderr=log, env=env)
    except OSError:  # no process to start: compile here
        log.close()
        return None
    try:  # the child reads the signature first thing, so this does not block for long
        process.stdin.write(payload)  # pyright: ignore[reportOptionalMemberAccess]
        process.stdin.close()  # pyright: ignore[reportOptionalMemberAccess]
    except OSError:  # the child died at start: this process compiles the kernel itself
        pass
    helper = _STARTED[payload] = CompileHelper(process, log)
    return helper
