"""The Simulator's in-memory flight log: rows written by the compiled kernel into blocks.

One row per step and vehicle: ``LOG_KEYS`` (see ``Simulator.log``). The kernel writes rows
straight into preallocated blocks (one array per key, leading axes (rows, N)) from a given
row on, so a ``step()`` call costs no allocation. A new block holds what the call asks for
or half the rows logged so far, whichever is more, but at least ``MIN_BLOCK_ROWS`` and at
most ``MAX_BLOCK_BYTES`` worth of rows (a longer ``run`` fills several): the memory stays within
about 1.5 x the raw data (the unfilled tail of the last block) and a long session
(150,000 steps) takes a few dozen blocks, so ``log()`` is one concatenation of them.

``keep=False`` (sensors without recording) reuses one block, overwritten by every call.
``recycled()`` (the Simulator's reset) starts an empty log that takes the old one's blocks
again as it grows (a block at least as long as it asks for): a fresh block's first rows
fault in zeroed pages (~6 % of a recorded batch's step, 311 kB of log a step for 1,024
vehicles), a reused one's do not. ``log()`` copies the rows out: nothing outside holds a
block.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from twing_sim.plant.rigid_body import STATE_SIZE

__all__ = ["LOG_KEYS", "MAX_BLOCK_BYTES", "MIN_BLOCK_ROWS", "LogBlock", "LogBlocks"]


class LogBlock(NamedTuple):
    """One block of log rows, one array per key, leading axes (rows, N)."""

    t_s: np.ndarray  # (rows, N) at the step's end
    state: np.ndarray  # (rows, N, 13) after the step
    rpm: np.ndarray  # (rows, N, n_prop)
    surface_deflection_rad: np.ndarray  # (rows, N, n_surf)
    throttle_effective: np.ndarray  # (rows, N, n_prop)
    cmd_throttle: np.ndarray  # (rows, N, n_prop)
    cmd_surfaces_rad: np.ndarray  # (rows, N, n_surf)
    aero_force_body_N: np.ndarray  # (rows, N, 3) at the step's start
    aero_moment_body_Nm: np.ndarray  # (rows, N, 3)
    wind_ned_mps: np.ndarray  # (rows, N, 3) held over the step
    out_of_table: np.ndarray  # (rows, N) int64: clamped lookups in the step


LOG_KEYS = LogBlock._fields
MIN_BLOCK_ROWS = 256
MAX_BLOCK_BYTES = 32 * 2 ** 20


class LogBlocks:
    """Log rows of ``n`` vehicles with ``n_prop`` propellers and ``n_surf`` surfaces."""

    def __init__(self, n: int, n_prop: int, n_surf: int, *, keep: bool = True,
                 spare: tuple[LogBlock, ...] = ()) -> None:
        self.n, self.n_prop, self.n_surf, self.keep = n, n_prop, n_surf, keep
        self._spare = list(spare)  # an earlier log's blocks, reused by ``empty``
        self.row_bytes = 8 * n * (1 + STATE_SIZE + 3 * n_prop + 2 * n_surf + 9 + 1)
        self.max_rows = max(MIN_BLOCK_ROWS, MAX_BLOCK_BYTES // self.row_bytes)
        self.blocks: list[LogBlock] = []  # full blocks, then the one being filled
        self.filled: list[int] = []  # rows used in each block
        self.rows = 0  # rows logged
        self._block, self._row, self._room = (), 0, 0  # the block being filled, its next row

    def recycled(self) -> LogBlocks:
        """An empty log of the same vehicles that reuses this one's blocks (this one is
        dropped: its rows are gone)."""
        return LogBlocks(self.n, self.n_prop, self.n_surf, keep=self.keep,
                         spare=(*self.blocks, *self._spare))

    def empty(self, rows: int) -> LogBlock:
        """A block of at least ``rows`` rows (uninitialised): the smallest spare one that
        holds them (``recycled``), else a new one of ``rows``."""
        fits = [j for j, b in enumerate(self._spare) if b.t_s.shape[0] >= rows > 0]
        if fits:
            return self._spare.pop(min(fits, key=lambda j: self._spare[j].t_s.shape[0]))
        n, p, s = self.n, self.n_prop, self.n_surf
        return LogBlock(t_s=np.empty((rows, n)), state=np.empty((rows, n, STATE_SIZE)),
                        rpm=np.empty((rows, n, p)), surface_deflection_rad=np.empty((rows, n, s)),
                        throttle_effective=np.empty((rows, n, p)),
                        cmd_throttle=np.empty((rows, n, p)),
                        cmd_surfaces_rad=np.empty((rows, n, s)),
                        aero_force_body_N=np.empty((rows, n, 3)),
                        aero_moment_body_Nm=np.empty((rows, n, 3)),
                        wind_ned_mps=np.empty((rows, n, 3)),
                        out_of_table=np.empty((rows, n), dtype=np.int64))

    def reserve(self, k: int) -> tuple[LogBlock, int, int]:
        """Room for up to ``k`` rows: (block, first free row, rows that fit, 1..k)."""
        room = self._room
        if room > 0:  # the block being filled has room (every step() but one in many)
            return self._block, self._row, k if k <= room else room
        if not self.keep:
            self.blocks, self.filled = [self.empty(max(k, MIN_BLOCK_ROWS))], [0]
        else:
            grow = min(max(self.rows // 2, MIN_BLOCK_ROWS), self.max_rows)
            self.blocks.append(self.empty(max(min(k, self.max_rows), grow)))
            self.filled.append(0)
        self._block, self._row = self.blocks[-1], 0
        self._room = len(self._block.t_s)
        return self._block, 0, min(k, self._room)

    def commit(self, rows: int) -> None:
        """The kernel wrote ``rows`` rows at the reserved place."""
        if self.keep:
            self._row += rows
            self._room -= rows
            self.filled[-1] = self._row
            self.rows += rows

    @property
    def nbytes(self) -> int:
        """Bytes held by the blocks (filled or not, and the spare ones)."""
        return sum(a.nbytes for block in (*self.blocks, *self._spare) for a in block)

    def arrays(self, start: int = 0) -> dict[str, np.ndarray]:
        """The rows from ``start`` on (0-based), one array per key, at a cost of the rows
        returned (a live recorder polls the new rows)."""
        parts, rows = [], self.rows
        for block, used in zip(reversed(self.blocks), reversed(self.filled), strict=True):
            if rows <= start:
                break
            rows -= used
            first = max(start - rows, 0)
            parts.append(LogBlock(*(a[first:used] for a in block)))
        parts = parts[::-1] or [self.empty(0)]
        return {key: np.concatenate([getattr(p, key) for p in parts]) for key in LOG_KEYS}
