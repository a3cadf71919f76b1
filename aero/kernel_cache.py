"""The project's compiled kernels and numba's on-disk cache: the options every kernel is
compiled with (``JIT``), and whether calling one will compile it (``compile_pending``: the
cache index is read, nothing is loaded; the notices a first run prints before it compiles for
a while)."""

from __future__ import annotations

__all__ = ["JIT", "JIT_INNER", "JIT_INNER_NO_NRT", "JIT_NO_NRT", "compile_pending"]

#: numba options of every compiled function of the project (``@numba.njit(**JIT, ...)``):
#: cached on disk, and without the C-callable wrapper numba otherwise compiles into each
#: function for its use as a first-class function value (``cfunc``-style addresses, which
#: nothing of the project takes): a third of the IR numba lowered for a fresh install's first
#: env step (issue 17 item 1).
JIT: dict = {"cache": True, "no_cfunc_wrapper": True}
#: ``JIT`` for functions only compiled code calls: no CPython wrapper either (it unboxes every
#: argument and boxes the result: every member where they are records; a Python call of one
#: crashes the process, ``tests/twing_sim/sim/test_kernel_wrappers.py``).
JIT_INNER: dict = {**JIT, "no_cpython_wrapper": True}
#: ``JIT`` without numba's reference counting (``_nrt``, a numba option its type stubs do not
#: list): no atomic increment and decrement of every array a record holds at each call and
#: field read, in loops where those were a tenth of the time (the blade-element loop, the
#: simulator's step). Such a function allocates nothing, and every compiled function it calls
#: is marked so too or inlined (``tests/twing_sim/sim/test_kernel_nrt.py``).
JIT_NO_NRT: dict = {**JIT, "_nrt": False}
#: ``JIT_NO_NRT`` for functions only compiled code calls (no CPython wrapper, as ``JIT_INNER``).
JIT_INNER_NO_NRT: dict = {**JIT_INNER, "_nrt": False}


def compile_pending(dispatcher) -> bool:
    """Whether calling ``dispatcher`` (``cache=True``) will compile: nothing compiled in
    this process and no usable entry in numba's on-disk cache (its index is missing, or
    stale: another source or numba version). Reads the small index file only."""
    if dispatcher.overloads:
        return False
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    try:
        return not cache_file._load_index()  # type: ignore[union-attr]
    except Exception:  # numba's cache internals moved, or no cache: say nothing
        return False
