"""``twing_sim.plant.arrays.kernel_array``: what Python hands the compiled kernels is a
writeable C-contiguous float64 array, the caller's own where it already is one."""

from __future__ import annotations

import numpy as np

from twing_sim.plant.arrays import kernel_array


def _kernel_ready(a: np.ndarray) -> bool:
    return a.flags.writeable and a.flags.c_contiguous and a.dtype == np.float64


def test_an_array_that_is_ready_is_passed_as_it_is():
    a = np.zeros((4, 3))
    assert kernel_array(a) is a
    assert kernel_array(a, (4, 3)) is a


def test_views_and_other_types_are_copied_into_ready_arrays():
    frozen = np.arange(6.0).reshape(2, 3)
    frozen.flags.writeable = False
    cases = {
        "read-only": (frozen, None, frozen),
        "broadcast": (np.array([1.0, 2.0, 3.0]), (5, 3), np.tile([1.0, 2.0, 3.0], (5, 1))),
        "scalar broadcast": (2.5, (4,), np.full(4, 2.5)),
        "strided": (np.arange(12.0).reshape(3, 4)[:, ::2], None,
                    np.arange(12.0).reshape(3, 4)[:, ::2].copy()),
        "integer": (np.arange(3), None, np.arange(3.0)),
    }
    for name, (given, shape, want) in cases.items():
        got = kernel_array(given, shape)
        assert _kernel_ready(got), name
        assert got is not given and np.array_equal(got, want), name
        got[...] = -1.0  # a copy of its own: the caller's data stays as it was
    assert not frozen.flags.writeable and frozen[1, 2] == 5.0
