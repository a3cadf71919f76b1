"""twing_sim.database.simd.weighted_rows8/12/16 against the plain scalar loop they replace, and
the padded row layout of the aero tables that their 8-channel reads rely on."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from twing_sim.database.simd import (
    CORNERS,
    WIDTH,
    weighted_rows8,
    weighted_rows12,
    weighted_rows16,
)


@nb.njit
def _call(data, nodes, w, col, acc, dst):
    weighted_rows8(data, nodes, w, col, acc, dst)


@nb.njit
def _call12(data, nodes, w, col, acc, dst):
    weighted_rows12(data, nodes, w, col, acc, dst)


@nb.njit
def _call16(data, nodes, w, col, acc, dst):
    weighted_rows16(data, nodes, w, col, acc, dst)


CALLS = {8: _call, 12: _call12, 16: _call16}


def _scalar_reference(data, nodes, w, col, n=WIDTH):
    """s = 0; s = s + w_k * row_k[c] for k in order: the multiply-then-add loop, in numpy."""
    s = np.zeros(n)
    for k in range(CORNERS):
        s = s + w[k] * data[nodes[k], col:col + n]
    return s


@pytest.mark.parametrize("n", sorted(CALLS))
@pytest.mark.parametrize("index_dtype", [np.uint64, np.int64, np.int32])
def test_equals_scalar_loop_bit_for_bit(index_dtype, n):
    rng = np.random.default_rng(5)
    data = rng.normal(size=(300, 37)) * 10.0 ** rng.integers(-6, 6, size=(300, 37))
    acc = np.full(40, 7.0)
    for trial in range(20):
        nodes = rng.integers(0, 300, CORNERS).astype(index_dtype)
        w = rng.random(CORNERS)
        col, dst = int(rng.integers(0, 37 - n + 1)), int(rng.integers(0, 40 - n + 1))
        before = acc.copy()
        CALLS[n](data, nodes, w, col, acc, dst)
        want = _scalar_reference(data, nodes.astype(np.int64), w, col, n)
        assert np.array_equal(acc[dst:dst + n], want), trial
        keep = np.ones(40, bool)
        keep[dst:dst + n] = False
        assert np.array_equal(acc[keep], before[keep])  # writes its n channels only


def test_unit_weight_copies_the_row():
    data = np.arange(40.0).reshape(2, 20)
    w = np.zeros(CORNERS)
    w[3] = 1.0
    nodes = np.zeros(CORNERS, np.uint64)
    nodes[3] = 1
    acc = np.zeros(WIDTH)
    _call(data, nodes, w, 5, acc, 0)
    assert np.array_equal(acc, data[1, 5:13])


def test_rejects_wrong_array_kinds():
    with pytest.raises((TypeError, nb.core.errors.TypingError), match="C-contiguous"):
        _call(np.zeros((4, 16)).T, np.zeros(CORNERS, np.uint64), np.zeros(CORNERS), 0,
              np.zeros(WIDTH), 0)  # Fortran-ordered table


def test_aero_tables_rows_padded_and_line_aligned(tmp_path):
    from tests.helpers.synthetic_database import LinearField, write_synthetic_db
    from twing_sim.database.lookup import AeroTables

    path = write_synthetic_db(tmp_path / "t.nc", LinearField())
    tab = AeroTables.load(path)
    channels = 30 + 2 * len(tab.propellers) + 6 * len(tab.controls) * tab.deflection_rad.size
    for d in tab.data.values():
        assert d.shape[1] % WIDTH == 0 and channels <= d.shape[1] < channels + WIDTH
        assert d.ctypes.data % 64 == 0 and d.flags.c_contiguous and not d.flags.writeable
        assert np.all(d[:, channels:] == 0.0)
