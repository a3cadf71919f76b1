"""``twing_sim.database.structrefs.define_proxy``: numba's structref proxy with its compiled
constructor built without wrappers. The structref it builds is numba's (same type, fields,
boxing, fields held by reference); the constructor's compiled form has no CPython and no
C-callable wrapper (seen failing with numba's own ``structref.define_proxy``); bad field
lists are refused. The tests use a two-field structref type of their own."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba import types
from numba.core import event
from numba.experimental import structref

from twing_sim.database.record_box import RecordBox
from twing_sim.database.structrefs import CONSTRUCTOR_OPTIONS, define_proxy


@structref.register
class _PairType(types.StructRef):
    """A structref of an array and a float, for these tests."""


class _Pair(structref.StructRefProxy):
    pass


define_proxy(_Pair, _PairType, ["first", "second"])


@numba.njit
def _make_pair(a, b):
    return _Pair(a, b)


@numba.njit
def _sum_pair(pair):
    return pair.first.sum() + pair.second


def test_the_built_structref_holds_its_fields_by_reference():
    a = np.arange(4.0)
    pair = _make_pair(a, 2.5)
    assert isinstance(pair, _Pair)  # boxed as the proxy class
    assert numba.typeof(pair) == _PairType([("first", numba.typeof(a)),
                                            ("second", types.float64)])
    assert _sum_pair(pair) == 8.5
    a[0] = 10.0  # the array is shared, not copied
    assert _sum_pair(pair) == 18.5
    assert _sum_pair(_Pair(np.ones(2), 1.0)) == 3.0  # Python construction (numba's __new__)


def test_the_compiled_constructor_has_no_wrappers():
    @numba.njit
    def make(a, b):
        return _Pair(a, b)

    ctors = _constructors_compiled_in(lambda: make(np.zeros((1, 1)), 0.0))
    assert ctors  # else this proves nothing
    for d in ctors:
        for key, value in CONSTRUCTOR_OPTIONS.items():
            assert d.targetoptions.get(key) is value


def test_the_project_records_use_it():
    """A project record's constructor (``RecordBox``, built in compiled code) compiles without
    wrappers too."""

    @numba.njit
    def box(x):
        return RecordBox(x)

    ctors = _constructors_compiled_in(lambda: box((np.zeros(2), np.zeros((1, 1, 1)))))
    assert ctors and all(d.targetoptions.get("no_cpython_wrapper") for d in ctors)


@pytest.mark.parametrize("fields", [[], ["ok", "not ok"], ["ok", 3]])
def test_bad_field_lists_are_refused(fields):
    with pytest.raises(ValueError, match="fields must be identifiers"):
        define_proxy(_Pair, _PairType, fields)


def _constructors_compiled_in(call) -> list:
    """The structref constructors (``ctor.<locals>.impl``) numba compiles during ``call()``
    (its ``numba:compile`` events)."""
    recording = event.RecordingListener()
    with event.install_listener("numba:compile", recording):
        call()
    return [e.data["dispatcher"] for _, e in recording.buffer if e.is_start
            and e.data["dispatcher"].py_func.__qualname__ == "ctor.<locals>.impl"]
