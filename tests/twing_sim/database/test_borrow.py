"""``twing_sim.database.borrow.field``: a structref's field read in compiled code with and
without reference counting gives numba's own ``ref.name``, and leaves the reference counts as
they were (a field read by counting code is a new reference, as numba's own; a read without
counting takes none), checked on the count of the structref's array's MemInfo."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest
from numba import types
from numba.core import errors
from numba.experimental import structref

from twing_sim.database.borrow import field


@structref.register
class _PairType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class _Pair(structref.StructRefProxy):
    pass


structref.define_proxy(_Pair, _PairType, ["values", "scale"])


@nb.njit
def _make(values, scale):
    return _Pair(values, scale)


@nb.njit
def _make_owned(n):
    return _Pair(np.arange(n * 1.0), 1.0)  # an array numba allocated: its MemInfo counts


@nb.njit(_nrt=False)
def _sum_without_counting(ref):
    values = field(ref, "values")
    total = 0.0
    for i in range(values.shape[0]):
        total += values[i]
    return total * field(ref, "scale")


@nb.njit
def _values_counting(ref):
    return field(ref, "values")  # a new reference, handed to Python


@nb.njit
def _values_numba(ref):
    return ref.values


def test_reads_the_fields_with_and_without_counting():
    ref = _make(np.arange(5.0), 2.0)
    assert _sum_without_counting(ref) == 20.0
    assert np.array_equal(_values_counting(ref), _values_numba(ref))


def test_reference_counts_stay_as_they_were():
    ref = _make_owned(1000)
    held = _values_numba(ref)
    before = held.base.refcount  # the MemInfo of the structref's array
    for _ in range(200):
        _sum_without_counting(ref)
        _values_counting(ref)  # dropped at once: freed again
    assert held.base.refcount == before
    kept = [_values_counting(ref) for _ in range(3)]
    assert held.base.refcount == before + 3
    del kept
    assert held.base.refcount == before
    assert np.array_equal(_values_numba(ref), np.arange(1000.0))


def test_a_name_that_is_not_a_field_is_a_typing_error():
    @nb.njit(_nrt=False)
    def bad(ref):
        return field(ref, "missing")

    with pytest.raises(errors.TypingError, match="not a field name"):
        bad(_make(np.zeros(2), 1.0))
