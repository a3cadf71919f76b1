"""``RecordBox``: a nested record (NamedTuples of NamedTuples of arrays) carried into a
``numba.prange`` loop.

numba's parallel loops take tuple variables apart one level deep only; a record nested deeper
(e.g. the lookup tables' per-regime grids inside ``LookupTables``) fails to compile there. A
``RecordBox(record)`` made before the loop is one reference (a structref); the loop body reads
``box.value`` and gets the record back unchanged (no copy of its arrays).
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.experimental import structref

from twing_sim.database.structrefs import define_proxy

__all__ = ["RecordBox", "RecordBoxType"]


@structref.register
class RecordBoxType(types.StructRef):
    """numba type of ``RecordBox`` (one field, ``value``, typed from the record)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class RecordBox(structref.StructRefProxy):
    """Holds one record (``value``) by reference."""

    value: Any  # the record (read in compiled code)


define_proxy(RecordBox, RecordBoxType, ["value"])
