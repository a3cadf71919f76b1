"""``define_proxy``: numba's ``structref.define_proxy`` (a Python class that builds and boxes a
structref), with the compiled constructor built as the project builds its inner functions.

numba's own constructor is an ``overload`` compiled with numba's default options: besides its
body (allocate, store each field) it compiles a CPython wrapper (unboxing every field's value:
every member of the nested records a ``KernelArgs`` or ``PlantParams`` holds) and a
C-callable one, though only compiled code calls it (the project's ``make_*`` functions, cached
on disk; a Python ``cls(...)`` goes through numba's own compiled ``__new__``, which has its
wrapper). Here it has neither (issue 17 item 1: the three constructors of a first env step,
``LookupTables``, ``PlantParams`` and ``KernelArgs``, lowered ~1,450 of its process's 29,100
lines of IR in wrappers). The structref is the same: the same type, fields, boxing and field
stores.
"""

from __future__ import annotations

from numba.experimental import structref
from numba.extending import overload

__all__ = ["CONSTRUCTOR_OPTIONS", "define_proxy"]

#: numba options of the compiled constructors: no wrappers (only compiled code calls them).
CONSTRUCTOR_OPTIONS: dict = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}


def define_proxy(py_class, struct_typeclass, fields) -> None:
    """Make ``py_class`` (a ``structref.StructRefProxy``) build and box a
    ``struct_typeclass`` of ``fields`` (names, in the constructor's argument order), as
    ``numba.experimental.structref.define_proxy`` does, the compiled constructor with
    ``CONSTRUCTOR_OPTIONS``."""
    names = list(fields)
    if not all(isinstance(n, str) and n.isidentifier() for n in names) or not names:
        raise ValueError(f"define_proxy: fields must be identifiers, got {names!r}")
    params = ", ".join(names)
    stores = "\n".join(f"        st.{n} = {n}" for n in names)
    source = (f"def ctor({params}):\n"
              f"    struct_type = struct_typeclass(list(zip({names!r}, [{params}])))\n"
              f"    def impl({params}):\n"
              f"        st = new(struct_type)\n"
              f"{stores}\n"
              f"        return st\n"
              f"    return impl\n")
    scope = {"struct_typeclass": struct_typeclass, "new": structref.new}
    exec(source, scope)  # the signature must list the fields: numba binds them by position
    overload(py_class, jit_options=CONSTRUCTOR_OPTIONS)(scope["ctor"])
    structref.define_boxing(struct_typeclass, py_class)
