"""Functions compiled without a CPython wrapper (numba's ``no_cpython_wrapper``: the step's
inner functions, whose wrappers would unbox hundreds of record members, compile time of a
fresh install, issue 17 item 1) must never be called from Python: numba raises no error for
such a call, the process crashes. Every Python function of the project (aero, package, tests,
benchmarks, tools, examples, scenarios, controllers) is read for calls of them by name;
compiled functions may call them.

And the other way round, the options that keep a fresh install's compile small: every compiled
function of the project has no C-callable wrapper (``aero.kernel_cache.JIT``), and every
compiled function no Python code names (calls, or hands on as a value) has no CPython wrapper
(``aero.kernel_cache.JIT_INNER``, ``twing_sim.database.borrow.INNER``).

Also read: compiled code of the package must not pass an int literal (``0``, ``I_QUAT``) to a
compiled function of the package. numba types such an argument as ``Literal[int](0)`` and
compiles the callee once more per literal value (and once more for a run-time int): the
lookup's corner fill compiled three times, the quaternion normalisation and the turbulence
filter twice, seconds of a fresh install's first step. ``np.int64(0)`` passes a plain int64.
Nothing is compiled here."""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

from numba.core.registry import CPUDispatcher

import aero
import controllers
import scenarios
import twing_sim
from tests.twing_sim.sim.test_kernel_nrt import ROOTS, reachable

ROOT = Path(__file__).resolve().parents[3]
SOURCES = ("aero", "twing_sim", "controllers", "scenarios", "tests", "benchmarks", "tools",
           "examples")
JIT_DECORATORS = {"njit", "jit", "generated_jit", "overload", "overload_method",
                  "register_jitable", "intrinsic"}


def kernel_modules(packages=(twing_sim,)) -> list:
    """The modules of ``packages`` that may hold compiled functions (not the front ends)."""
    return [importlib.import_module(info.name) for package in packages
            for info in pkgutil.walk_packages(package.__path__, package.__name__ + ".")
            if ".cli" not in info.name and ".replay" not in info.name]


def unwrapped_dispatchers() -> set[str]:
    """Names (as their modules bind them) of the project's dispatchers compiled without a
    CPython wrapper."""
    return {name for module in kernel_modules((aero, twing_sim, controllers, scenarios))
            for name, obj in vars(module).items()
            if isinstance(obj, CPUDispatcher) and obj.targetoptions.get("no_cpython_wrapper")}


def _is_jitted(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    for d in node.decorator_list:
        f = d.func if isinstance(d, ast.Call) else d
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        if name in JIT_DECORATORS:
            return True
    return False


def calls_of(source: str, names: set[str]) -> list[tuple[ast.Call, str, bool]]:
    """(call, name, inside a compiled function) of every call of one of ``names``."""
    found = []

    def visit(node, jitted):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            jitted = _is_jitted(node)
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            if name in names:
                found.append((node, name, jitted))
        for child in ast.iter_child_nodes(node):
            visit(child, jitted)

    visit(ast.parse(source), False)
    return found


def python_calls(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, name) of every call of one of ``names`` outside compiled functions."""
    return [(c.lineno, name) for c, name, jitted in calls_of(source, names) if not jitted]


def python_names(source: str, names: set[str]) -> set[str]:
    """Those of ``names`` that code outside compiled functions reads (calls, or takes as a
    value: a kernel chosen at run time, ``compiled_entry(kernel, ...)``), directly or as
    ``module.name``."""
    found = set()

    def visit(node, jitted):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            jitted = _is_jitted(node)
        if not jitted:
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load) \
                    and node.id in names:
                found.add(node.id)
            elif isinstance(node, ast.Attribute) and node.attr in names:
                found.add(node.attr)
        for child in ast.iter_child_nodes(node):
            visit(child, jitted)

    visit(ast.parse(source), False)
    return found


def test_no_python_code_calls_a_function_without_its_wrapper():
    names = unwrapped_dispatchers()
    # the step's inner layers are among them (else this proves nothing)
    assert {"_stage_rows", "_vehicle_step", "_lookup_rows"} <= names
    calls = []
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            calls += [(str(path.relative_to(ROOT)), line, name)
                      for line, name in python_calls(path.read_text(), names)]
    assert calls == []


def project_dispatchers() -> dict:
    """Every compiled function defined in the project's packages (``aero`` too), by
    (module, the name the module binds it to: ``make_stage_scratch``, the compiled twin of a
    Python function, by its own name), but those numba inlines into their callers (never
    compiled alone)."""
    return {(module.__name__, name): obj
            for module in kernel_modules((aero, twing_sim, controllers, scenarios))
            for name, obj in vars(module).items()
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == module.__name__
            and obj.targetoptions.get("inline") != "always"}


def test_no_compiled_function_has_the_c_callable_wrapper():
    found = project_dispatchers()
    # the walk reaches every layer's kernels (else it proves nothing)
    for key in [("aero.bem_kernel", "solve_rows"), ("aero.panel", "projected_influence"),
                ("twing_sim.sim.kernel", "_run_steps"), ("twing_sim.envs.core", "observe_kernel"),
                ("twing_sim.database.lookup", "_lookup_one"), ("controllers.lqr", "law_kernel")]:
        assert key in found, key
    assert sorted(k for k, d in found.items() if not d.targetoptions.get("no_cfunc_wrapper")) \
        == []


def test_step_functions_no_python_code_calls_have_no_cpython_wrapper():
    found = reachable(ROOTS)
    names = {name for (_, name), d in found.items() if d.targetoptions.get("inline") != "always"}
    called = {"_run_steps"}  # Python's entry into the step (through its compiled entry)
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            called |= {name for _, name in python_calls(path.read_text(), names)}
    assert {"wind_kernel", "_locate"} <= called  # the scan finds the step's Python callees
    wrapped = sorted(name for (_, name), d in found.items() if name in names - called
                     and not d.targetoptions.get("no_cpython_wrapper"))
    assert wrapped == []


def test_compiled_functions_no_python_code_names_have_no_cpython_wrapper():
    """The project's compiled functions (``project_dispatchers``) that no Python code of the
    project reads: no CPython wrapper (``JIT_INNER``), which would unbox every argument and box
    the result for calls that never come."""
    found = project_dispatchers()
    names = {name for _, name in found}
    read = set()
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            read |= python_names(path.read_text(), names)
    # the scan sees a kernel handed on as a value, and the walk reaches every layer
    assert {"solve_batch", "law_kernel", "observe_kernel"} <= read
    assert {("aero.bem_kernel", "_solve_condition"), ("twing_sim.sim.kernel",
            "make_stage_scratch"), ("twing_sim.database.lookup", "lookup_scratch")} <= set(found)
    wrapped = sorted(key for key, d in found.items() if key[1] not in read
                     and not d.targetoptions.get("no_cpython_wrapper"))
    assert wrapped == []


def test_the_scan_finds_what_python_code_names():
    source = ("import numba\n"
              "@numba.njit\n"
              "def inner(x):\n"
              "    return hidden(x)\n"
              "def pick(fast):\n"
              "    return kernel.chosen if fast else entry(other, 1)\n"
              "twin = numba.njit(plain)\n")
    assert python_names(source, {"hidden", "chosen", "other", "plain", "twin"}) \
        == {"chosen", "other", "plain"}


def test_the_scan_finds_a_python_call():
    source = ("import numba\n"
              "@numba.njit\n"
              "def inner(x):\n"
              "    return _run_steps(x)\n"
              "def outer(x):\n"
              "    return kernel._run_steps(x)\n")
    assert python_calls(source, {"_run_steps"}) == [(6, "_run_steps")]


def literal_int_calls(source: str, names: set[str], constants: dict) -> list[tuple[int, str]]:
    """(line, name) of every call of one of ``names`` inside compiled functions with an int
    literal argument: an int constant, or a name that ``constants`` (the module's globals)
    binds to an int (numba freezes globals as literals)."""

    def literal(arg) -> bool:
        value = arg.value if isinstance(arg, ast.Constant) else constants.get(
            arg.id) if isinstance(arg, ast.Name) else None
        return isinstance(value, int) and not isinstance(value, bool)

    return [(c.lineno, name) for c, name, jitted in calls_of(source, names)
            if jitted and any(literal(a) for a in [*c.args, *(k.value for k in c.keywords)])]


def test_compiled_code_passes_no_int_literal_to_a_compiled_function():
    modules = kernel_modules()
    names = {obj.py_func.__name__ for module in modules for obj in vars(module).values()
             if isinstance(obj, CPUDispatcher)}
    assert {"_plane_corners", "_normalize_row", "_second_order"} <= names
    calls = []
    for module in modules:
        path = Path(module.__file__)
        calls += [(str(path.relative_to(ROOT)), line, name)
                  for line, name in literal_int_calls(path.read_text(), names, vars(module))]
    assert calls == []


def test_the_scan_finds_literal_arguments():
    source = ("import numba\n"
              "@numba.njit\n"
              "def inner(x, i):\n"
              "    fill(x, 0)\n"
              "    fill(x, i)\n"
              "    fill(x, k=OFFSET)\n"
              "    fill(x, np.int64(0), True)\n"
              "def outer(x):\n"
              "    return fill(x, 0)\n")
    assert literal_int_calls(source, {"fill"}, {"OFFSET": 6}) == [(4, "fill"), (6, "fill")]
