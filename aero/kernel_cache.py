"""Whether calling a compiled kernel will compile it: numba's on-disk cache index is read,
nothing is loaded (the notices a first run prints before it compiles for a while)."""

from __future__ import annotations

__all__ = ["compile_pending"]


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
