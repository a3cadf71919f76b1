"""Arrays handed from Python to the compiled kernels.

numba types a read-only array (a broadcast view, a frozen record's field) apart from a
writeable one, so a kernel handed one compiles a second time, with everything it calls (the
stage evaluation below ``stage_derivative``: ~10 s of a fresh install). ``kernel_array`` gives
every such call the writeable C-contiguous float64 array the step itself passes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["kernel_array"]


def kernel_array(a, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``a`` (broadcast to ``shape`` where given and different) as a writeable C-contiguous
    float64 array: ``a`` itself where it is one, else a copy."""
    a = np.asarray(a, dtype=np.float64)
    if shape is not None and a.shape != tuple(shape):
        a = np.broadcast_to(a, shape)
    return np.require(a, np.float64, ("C_CONTIGUOUS", "WRITEABLE"))
