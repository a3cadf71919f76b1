"""Thread defaults of the solver: one pool of threads (numba's), BLAS single-threaded.

A flight condition alternates numba-parallel kernels (influence matrices, the blade-element
solve) with BLAS calls (the LU factorisation and solves of scipy, matrix products of numpy).
numpy and scipy each ship their own OpenBLAS, each with its own threads, and an OpenBLAS
thread busy-waits for a while after every call, as numba's OpenMP threads do after a
parallel region: on a 2-core machine the three pools' spinning threads take the cores from
the threads that work, and the 2-thread default was slower than one thread (docs/performance.md).
So the solver runs its BLAS on one thread inside numba's pool (``solver_threads``), and numba's
OpenMP threads (numba's ``omp`` threading layer, libgomp) sleep when idle: ``configure()``
sets ``OMP_WAIT_POLICY=PASSIVE``, which libgomp reads once, when numba's first parallel kernel
loads it. Nothing happens on import: the entry points that solve call ``configure()`` first
(the CLI through ``set_process_defaults``, ``aero.database.build_database``, the benchmarks);
a script that calls ``aero.cases.solve_condition`` itself calls it before its first parallel
kernel (``configure()`` returns False when that is too late).
A process that runs one thread per worker (the database build's pool, ``single_thread_env``)
gets one numba and one BLAS thread.

Explicit settings win: a BLAS thread count in the environment (``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ...) leaves BLAS alone, an ``OMP_WAIT_POLICY`` or
``GOMP_SPINCOUNT`` leaves the OpenMP wait alone, and ``NUMBA_NUM_THREADS`` is numba's own.
"""
from __future__ import annotations

import functools
import os
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["BLAS_THREAD_VARS", "blas_threads_explicit", "configure", "one_numba_thread",
           "openmp_loaded", "set_process_defaults", "single_thread_env", "solver_threads"]

#: Environment variables that set a BLAS library's thread count (threadpoolctl's list).
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "GOTO_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
_WAIT_VARS = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")

F = TypeVar("F", bound=Callable[..., Any])


def blas_threads_explicit(environ=None) -> bool:
    """Whether the environment sets a BLAS thread count (then it is left alone)."""
    env = os.environ if environ is None else environ
    return any(env.get(v) for v in BLAS_THREAD_VARS)


def single_thread_env() -> dict[str, str]:
    """The environment of a one-thread worker process (numba, OpenMP and BLAS)."""
    return {"NUMBA_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
            "MKL_NUM_THREADS": "1"}


def one_numba_thread() -> bool:
    """Whether numba is configured for one thread (``NUMBA_NUM_THREADS=1``, as in the
    database build's workers): the kernels with a serial twin then run it and never compile
    their parallel target. By the configured count, which reading does not start numba's
    threads (``numba.set_num_threads(1)`` later keeps the parallel kernels, on one thread)."""
    import numba  # noqa: PLC0415 (numba's config, read at the call)

    return numba.config.NUMBA_NUM_THREADS <= 1  # type: ignore[attr-defined]


def openmp_loaded() -> bool:
    """Whether libgomp is loaded in this process (then its wait policy is fixed); False
    where ``/proc/self/maps`` cannot be read (not Linux)."""
    try:
        with open("/proc/self/maps", encoding="ascii", errors="replace") as maps:
            return any("libgomp" in line for line in maps)
    except OSError:
        return False


def configure() -> bool:
    """Set the process up for the solver: ``OMP_WAIT_POLICY=PASSIVE`` (idle OpenMP threads
    sleep) unless a wait setting is given. Call it before the process's first numba-parallel
    kernel; returns whether the policy in the environment is the one libgomp will use (False:
    libgomp was loaded before the call, with the environment of then)."""
    if any(os.environ.get(v) for v in _WAIT_VARS):
        return not openmp_loaded()
    if openmp_loaded():
        return False
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    return True


def set_process_defaults() -> None:
    """Defaults for a whole process (the CLI calls it first): ``configure()`` and one BLAS
    thread (for BLAS libraries loaded later too); explicit settings win."""
    configure()
    if blas_threads_explicit():
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"  # libraries not loaded yet read it
    if "numpy" in sys.modules:  # and those already loaded (without importing any here)
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # pragma: no cover (threadpoolctl is a dependency)
            return
        threadpool_limits(limits=1, user_api="blas")


@functools.lru_cache(maxsize=1)
def _controller():
    """threadpoolctl's view of the loaded BLAS libraries (numpy's and scipy's), or None
    without threadpoolctl. Made once: scanning the loaded libraries takes milliseconds."""
    try:
        import numpy  # noqa: F401  (their BLAS libraries must be loaded to be seen)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover (threadpoolctl is a dependency)
        return None
    return ThreadpoolController().select(user_api="blas")


class _BlasLimit:
    """The process-wide one-thread BLAS limit, shared by the threads inside the solver: the
    first caller in sets it, the last one out restores the libraries' own counts."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.callers = 0
        self.limiter: Any = None

    @contextmanager
    def held(self) -> Iterator[None]:
        if blas_threads_explicit():
            yield
            return
        with self.lock:
            if self.callers == 0:
                ctl = _controller()
                self.limiter = ctl.limit(limits=1) if ctl is not None else None
            self.callers += 1
        try:
            yield
        finally:
            with self.lock:
                self.callers -= 1
                if self.callers == 0 and self.limiter is not None:
                    self.limiter.restore_original_limits()
                    self.limiter = None


_BLAS_LIMIT = _BlasLimit()


def solver_threads(fn: F) -> F:
    """Decorator of a solver entry point: its BLAS runs on one thread (unless the user set a
    BLAS thread count; the OpenMP wait is ``configure``'s, once per process)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _BLAS_LIMIT.held():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]

