"""The step compiles without numba's reference counting (``_nrt=False``, issue 17 item 5):
every compiled function the step reaches is marked so itself; so is the blade-element
kernel's element loop (``aero.bem_kernel._solve_condition``, issue 17 item 3). numba keeps
one compiled version per signature and an unmarked function inherits the flag of whichever
caller compiles it first, so an unmarked leaf would make the step's code depend on the
import order (and one that returns an array, compiled first inside the step, would be freed
twice by a later counting caller). Read from the dispatchers' options: nothing is compiled
here."""

from __future__ import annotations

import types

import numba
from numba.core.registry import CPUDispatcher

from aero import bem_kernel
from twing_sim.database import lookup
from twing_sim.sim import kernel

ROOTS = (kernel._run_steps, kernel._stage_rows, lookup._lookup_rows, lookup._forces_rows)


def reachable(roots) -> dict:
    """Every numba dispatcher a root's Python code names (directly or as ``module.name``),
    transitively, by (module, name)."""
    seen, stack = {}, list(roots)
    while stack:
        d = stack.pop()
        key = (d.py_func.__module__, d.py_func.__qualname__)
        if key in seen:
            continue
        seen[key] = d
        names, glob = d.py_func.__code__.co_names, d.py_func.__globals__
        for n in names:
            obj = glob.get(n)
            if isinstance(obj, CPUDispatcher):
                stack.append(obj)
            elif isinstance(obj, types.ModuleType):
                stack.extend(s for m in names
                             if isinstance(s := getattr(obj, m, None), CPUDispatcher))
    return seen


def unmarked(roots) -> list:
    """The reachable dispatchers neither compiled with ``_nrt=False`` nor inlined."""
    return sorted(k for k, d in reachable(roots).items()
                  if d.targetoptions.get("_nrt") is not False
                  and d.targetoptions.get("inline") != "always")


def test_every_function_the_step_reaches_is_compiled_without_reference_counting():
    found = reachable(ROOTS)
    # the walk reaches the leaves of every layer the step calls (else it proves nothing)
    for leaf in [("twing_sim.plant.rigid_body", "_derivative_row"),
                 ("twing_sim.plant.wind", "wind_kernel"),
                 ("twing_sim.plant.ground", "contact_row"),
                 ("twing_sim.plant.engine", "throttle_lag_into"),
                 ("twing_sim.plant.atmosphere", "isa_point"),
                 ("twing_sim.database.lookup", "_locate")]:
        assert leaf in found, leaf
    assert unmarked(ROOTS) == []


def test_the_blade_element_loop_is_compiled_without_reference_counting():
    """Each element's solve took its records' arrays (the section rows, the vortex-ring
    table) with an atomic increment and decrement at every call and field read: ~10 % of the
    kernel's time (``benchmarks/bench_propeller_share.py``). Its loop now counts nothing."""
    root = bem_kernel._solve_condition
    found = reachable([root])
    for leaf in [("aero.bem_kernel", "_solve_element"), ("aero.bem_kernel", "_row_at_reynolds"),
                 ("aero.bem_kernel", "_element_residual"),
                 ("aero.vortex_ring", "axial_flux_velocity")]:
        assert leaf in found, leaf
    assert root.targetoptions.get("_nrt") is False
    assert unmarked([root]) == []


def test_the_check_finds_an_unmarked_callee():
    leaf = numba.njit(lambda x: x + 1.0)
    globals()["_probe_leaf"] = leaf
    try:
        def root(x):
            return _probe_leaf(x)  # noqa: F821 (set above)

        probe = numba.njit(_nrt=False)(root)
        assert unmarked([probe]) == [(__name__, leaf.py_func.__qualname__)]
    finally:
        del globals()["_probe_leaf"]
