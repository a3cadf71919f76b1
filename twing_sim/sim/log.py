"""The Simulator's in-memory flight log: rows written by the compiled kernel into blocks.

One row per step and vehicle: ``LOG_KEYS`` (see ``Simulator.log``). The kernel writes rows
straight into preallocated blocks (one array per key, leading axes (rows, N)) from a given
row on, so a ``step()`` call costs no allocation. A new block holds what the call asks for
or half the rows logged so far, whichever is more, but at least ``MIN_BLOCK_ROWS`` and at
most ``MAX_BLOCK_BYTES`` worth of rows (a longer ``run`` fills several): the memory stays within
about 1.5 x the raw data (the unfilled tail of the last block) and a long session
(150,000 steps) takes a few dozen blocks, so ``log()`` is one concatenation of them.

``keep=False`` (sensors without recording) reuses one block, overwritten by every call.
"""

from __future__ import annotations

import numpy as np

from twing_sim.plant.rigid_body import STATE_SIZE

__all__ = ["LOG_KEYS", "MAX_BLOCK_BYTES", "MIN_BLOCK_ROWS", "LogBlocks"]

LOG_KEYS = ("t_s", "state", "rpm", "surface_deflection_rad", "throttle_effective",
            "cmd_throttle", "cmd_surfaces_rad", "aero_force_body_N", "aero_moment_body_Nm",
            "wind_ned_mps", "out_of_table")
MIN_BLOCK_ROWS = 256
MAX_BLOCK_BYTES = 32 * 2 ** 20


class LogBlocks:
    """Log rows of ``n`` vehicles with ``n_prop`` propellers and ``n_surf`` surfaces."""

    def __init__(self, n: int, n_prop: int, n_surf: int, *, keep: bool = True) -> None:
        self.n, self.n_prop, self.n_surf, self.keep = n, n_prop, n_surf, keep
        self.row_bytes = 8 * n * (1 + STATE_SIZE + 3 * n_prop + 2 * n_surf + 9 + 1)
        self.max_rows = max(MIN_BLOCK_ROWS, MAX_BLOCK_BYTES // self.row_bytes)
        self.blocks: list[tuple] = []  # full blocks, then the one being filled
        self.filled: list[int] = []  # rows used in each block
        self.rows = 0  # rows logged
        self._block, self._row, self._room = (), 0, 0  # the block being filled, its next row

    def empty(self, rows: int) -> tuple:
        """A new block of ``rows`` rows (uninitialised), in ``LOG_KEYS`` order."""
        n, p, s = self.n, self.n_prop, self.n_surf
        return (np.empty((rows, n)), np.empty((rows, n, STATE_SIZE)), np.empty((rows, n, p)),
                np.empty((rows, n, s)), np.empty((rows, n, p)), np.empty((rows, n, p)),
                np.empty((rows, n, s)), np.empty((rows, n, 3)), np.empty((rows, n, 3)),
                np.empty((rows, n, 3)), np.empty((rows, n), dtype=np.int64))

    def reserve(self, k: int) -> tuple[tuple, int, int]:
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
        self._room = len(self._block[0])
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
        """Bytes held by the blocks (filled or not)."""
        return sum(a.nbytes for block in self.blocks for a in block)

    def arrays(self, start: int = 0) -> dict[str, np.ndarray]:
        """The rows from ``start`` on (0-based), one array per key, at a cost of the rows
        returned (a live recorder polls the new rows)."""
        parts, rows = [], self.rows
        for block, used in zip(reversed(self.blocks), reversed(self.filled), strict=True):
            if rows <= start:
                break
            rows -= used
            first = max(start - rows, 0)
            parts.append(tuple(a[first:used] for a in block))
        parts = parts[::-1] or [self.empty(0)]
        return {key: np.concatenate([p[j] for p in parts]) for j, key in enumerate(LOG_KEYS)}
