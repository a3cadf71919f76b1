"""Functions compiled without a CPython wrapper (numba's ``no_cpython_wrapper``: the step's
inner functions, whose wrappers would unbox hundreds of record members, compile time of a
fresh install, issue 17 item 1) must never be called from Python: numba raises no error for
such a call, the process crashes. Every Python function of the project (package, tests,
benchmarks, tools, examples, scenarios, controllers; not ``aero``, which imports nothing of
the project) is read for calls of them by name; compiled functions may call them. Nothing is
compiled here."""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

from numba.core.registry import CPUDispatcher

import twing_sim

ROOT = Path(__file__).resolve().parents[3]
SOURCES = ("twing_sim", "controllers", "scenarios", "tests", "benchmarks", "tools",
           "examples")
JIT_DECORATORS = {"njit", "jit", "generated_jit", "overload", "overload_method",
                  "register_jitable", "intrinsic"}


def unwrapped_dispatchers() -> set[str]:
    """Names of the package's dispatchers compiled without a CPython wrapper."""
    names = set()
    for info in pkgutil.walk_packages(twing_sim.__path__, "twing_sim."):
        if ".cli" in info.name or ".replay" in info.name:
            continue  # front ends: no kernels (and optional imports)
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if isinstance(obj, CPUDispatcher) and obj.targetoptions.get("no_cpython_wrapper"):
                names.add(obj.py_func.__name__)
    return names


def _is_jitted(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    for d in node.decorator_list:
        f = d.func if isinstance(d, ast.Call) else d
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        if name in JIT_DECORATORS:
            return True
    return False


def python_calls(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, name) of every call of one of ``names`` outside compiled functions."""
    found = []

    def visit(node, jitted):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            jitted = _is_jitted(node)
        if not jitted and isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            if name in names:
                found.append((node.lineno, name))
        for child in ast.iter_child_nodes(node):
            visit(child, jitted)

    visit(ast.parse(source), False)
    return found


def test_no_python_code_calls_a_function_without_its_wrapper():
    names = unwrapped_dispatchers()
    # the step's inner layers are among them (else this proves nothing)
    assert {"_run_steps", "_stage_rows", "_vehicle_step", "_lookup_rows"} <= names
    calls = []
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            calls += [(str(path.relative_to(ROOT)), line, name)
                      for line, name in python_calls(path.read_text(), names)]
    assert calls == []


def test_the_scan_finds_a_python_call():
    source = ("import numba\n"
              "@numba.njit\n"
              "def inner(x):\n"
              "    return _run_steps(x)\n"
              "def outer(x):\n"
              "    return kernel._run_steps(x)\n")
    assert python_calls(source, {"_run_steps"}) == [(6, "_run_steps")]
