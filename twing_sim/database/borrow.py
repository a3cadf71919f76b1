"""``field(ref, "name")``: a structref's field, read in compiled code with or without numba's
reference counting.

numba reads a structref's field (``ref.name``) by taking a new reference to it, which needs
the reference-counting runtime; code compiled with ``_nrt=False`` (the simulator's step, the
lookup's rows) cannot read one at all. ``field`` loads the same value and takes the new
reference only where the calling function counts references; without counting it is a
borrowed value, valid while the structref is, which the caller holds for the whole call.
This lets the step read its held arguments itself (``twing_sim.sim.kernel._run_steps``)
instead of through a counting layer above it that numba would compile, optimise and emit
with the whole step again (issue 17 item 1).

Also here: the numba options of the functions the step reaches (``NO_NRT``, ``INNER``), one
rule for the plant, database and simulator layers that compile them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

from numba import types
from numba.core import cgutils, errors
from numba.core.runtime.nrtdynmod import _meminfo_struct_type
from numba.extending import intrinsic

from aero.kernel_cache import JIT_INNER_NO_NRT, JIT_NO_NRT

__all__ = ["INNER", "NO_NRT", "field"]

# numba options of every function the step reaches: the project's, compiled without reference
# counting (``aero.kernel_cache.JIT_NO_NRT``; twing_sim.sim.kernel's docstring).
NO_NRT: dict = JIT_NO_NRT
#: ``NO_NRT`` for functions only compiled code calls: no CPython wrapper either (never called
#: from Python, ``tests/twing_sim/sim/test_kernel_wrappers.py``; a wrapper unboxes every
#: argument, hundreds of record members where the function takes records).
INNER: dict = JIT_INNER_NO_NRT


@intrinsic
def _field(typingctx, ref, name):
    """``ref.<name>`` of a structref ``ref``, ``name`` a string literal."""
    if not isinstance(ref, types.StructRef):
        raise errors.TypingError(f"field: {ref} is not a structref")
    if not isinstance(name, types.StringLiteral) or name.literal_value not in ref.field_dict:
        raise errors.TypingError(f"field: {name} is not a field name of {ref}")
    attr = name.literal_value
    value_type = ref.field_dict[attr]

    def codegen(context, builder, signature, args):
        meminfo = cgutils.create_struct_proxy(ref)(context, builder, value=args[0]).meminfo
        # the payload pointer, as the runtime's NRT_MemInfo_data_fast reads it (field 3 of
        # the MemInfo struct), which code compiled without the runtime cannot call
        info = builder.bitcast(meminfo, _meminfo_struct_type.as_pointer())
        payload_type = ref.get_data_type()
        payload = builder.bitcast(builder.load(cgutils.gep(builder, info, 0, 3)),
                                  context.get_value_type(payload_type).as_pointer())
        value = getattr(cgutils.create_struct_proxy(payload_type)(context, builder, ref=payload),
                        attr)
        if context.enable_nrt:  # a new reference, as numba's own ref.name gives
            context.nrt.incref(builder, value_type, value)
        return value

    return value_type(ref, name), codegen


#: the intrinsic, typed as compiled code calls it: ``field(ref, "name")``
field = cast(Callable[[Any, str], Any], _field)
