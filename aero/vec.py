"""Small vector helpers for the solver's hot paths."""

from __future__ import annotations

import numpy as np


def cross(a, b) -> np.ndarray:
    """a x b over the last axis (length 3), broadcast: ``np.cross``'s result (the same
    products and differences) without its axis bookkeeping, which dominates for small
    arrays."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
