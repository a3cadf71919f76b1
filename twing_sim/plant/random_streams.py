"""Random streams shared by the stochastic plant models (wind turbulence, sensor noise).

Every model is (a) a frozen dataclass of float64 parameter arrays, (b) pure
``@numba.njit(cache=True)`` kernels on batched arrays (leading axis N vehicles) and (c) a thin
Python wrapper. Kernels draw no random numbers: they read standard normals that a
:class:`NormalBlocks` pre-draws, in blocks, outside the compiled code.

Seeds (docs/conventions.md): ``seed`` is an int, a ``numpy.random.SeedSequence``, or a sequence of
them, one per vehicle. :func:`vehicle_seed_sequences` turns it into one SeedSequence per
vehicle (an int or SeedSequence with ``batch > 1`` is spawned into ``batch`` children; a
sequence must have ``batch`` entries; ``None`` draws fresh OS entropy). Each consumer takes its
own child stream of a vehicle's SeedSequence by *name* (:func:`stream_generator`: the child's
spawn key is the vehicle's key plus the CRC-32 of the name), so adding, removing or
reconfiguring one stream never changes another's numbers, and spawning never mutates the
caller's SeedSequence. A :class:`NormalBlocks` consumes each (vehicle, stream) sequence of
normals strictly in order, one row per event, however it is chunked into blocks
(``Generator.standard_normal`` is chunking-invariant), so a batch seeded [s0 .. sN-1] equals N
single runs seeded s0 .. sN-1 bit for bit.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

SeedLike = int | np.random.SeedSequence | Sequence[int | np.random.SeedSequence] | None

__all__ = ["NormalBlocks", "SeedLike", "stream_generator", "vehicle_seed_sequences"]

def vehicle_seed_sequences(seed: SeedLike, batch: int) -> list[np.random.SeedSequence]:
    """One SeedSequence per vehicle from a ``seed`` (see the module docstring)."""
    if batch < 1:
        raise ValueError(f"batch = {batch!r}: must be an int >= 1")
    if seed is None or isinstance(seed, int | np.integer | np.random.SeedSequence):
        root = _as_seed_sequence(seed, "seed")
        return [root] if batch == 1 else [_child(root, i) for i in range(batch)]
    try:
        seeds = list(seed)
    except TypeError:
        raise ValueError(f"seed = {seed!r}: must be an int, a numpy.random.SeedSequence, a "
                         "sequence of them (one per vehicle) or None") from None
    if len(seeds) != batch:
        raise ValueError(f"seed: a sequence of {len(seeds)} seeds for a batch of {batch}; "
                         "give one seed per vehicle (or a single int / SeedSequence)")
    return [_as_seed_sequence(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def stream_generator(ss: np.random.SeedSequence, name: str) -> np.random.Generator:
    """The Generator of the child stream ``name`` of a vehicle's SeedSequence (PCG64)."""
    return np.random.Generator(np.random.PCG64(_child(ss, zlib.crc32(name.encode()))))


def _as_seed_sequence(s: Any, what: str) -> np.random.SeedSequence:
    if isinstance(s, np.random.SeedSequence):
        return s
    if s is None:
        return np.random.SeedSequence()
    if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
        raise ValueError(f"{what} = {s!r}: must be a non-negative int, a "
                         "numpy.random.SeedSequence or None")
    return np.random.SeedSequence(int(s))


def _child(ss: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """The child with spawn key ``ss.spawn_key + (key,)`` without mutating ``ss``."""
    return np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, key),
                                  pool_size=ss.pool_size)


class NormalBlocks:
    """Pre-drawn standard normals for N vehicles x S streams, consumed row by row.

    ``buffer`` is (N, S, rows, max(widths)) float64 and ``cursor`` (N, S) int64: a kernel reads
    row ``buffer[i, s, cursor[i, s], :widths[s]]`` and increments the cursor, one row per event
    (an update or a reset). :meth:`refill` moves the unread rows of every stream that has used
    at least half its block to the front and draws the used ones anew from that stream's
    Generator, so the stream's numbers are read in order whatever the block boundaries. Call it
    when a kernel reports a cursor past ``rows - margin`` (each kernel documents how many rows
    one step may use at most).
    """

    def __init__(self, generators: Sequence[Sequence[np.random.Generator]],
                 widths: Sequence[int], rows: int) -> None:
        self.widths = tuple(int(w) for w in widths)
        if rows < 4 or not self.widths or min(self.widths) < 1:
            raise ValueError(f"NormalBlocks: rows = {rows!r} (>= 4) and widths = {widths!r} "
                             "(each >= 1) required")
        self.rows = int(rows)
        self.generators = [list(g) for g in generators]
        n, s = len(self.generators), len(self.widths)
        if any(len(g) != s for g in self.generators):
            raise ValueError(f"NormalBlocks: every vehicle needs {s} generators")
        self.buffer = np.zeros((n, s, self.rows, max(self.widths)))
        self.cursor = np.zeros((n, s), dtype=np.int64)
        for i in range(n):
            self._draw_all(i)

    def _draw_all(self, i: int) -> None:
        for s, w in enumerate(self.widths):
            self.buffer[i, s, :, :w] = self.generators[i][s].standard_normal((self.rows, w))
        self.cursor[i] = 0

    def refill(self) -> None:
        """Top up every stream that has read at least half of its block."""
        rows = self.rows
        for i, s in zip(*np.nonzero(self.cursor >= rows // 2), strict=True):
            used, w = int(self.cursor[i, s]), self.widths[s]
            block = self.buffer[i, s]
            block[: rows - used] = block[used:]
            block[rows - used:, :w] = self.generators[i][s].standard_normal((used, w))
            self.cursor[i, s] = 0

    def reseed(self, i: int, generators: Sequence[np.random.Generator]) -> None:
        """Replace vehicle ``i``'s generators and discard its pre-drawn numbers."""
        if len(generators) != len(self.widths):
            raise ValueError(f"NormalBlocks.reseed: {len(self.widths)} generators required")
        self.generators[i] = list(generators)
        self._draw_all(i)
