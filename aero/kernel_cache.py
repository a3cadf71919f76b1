"""The project's compiled kernels and numba's on-disk cache: the options every kernel is
compiled with (``JIT``), whether calling one will compile it (``compile_pending``: the cache
index is read, nothing is loaded; the notices a first run prints before it compiles for a
while), and what stamps a cached kernel: numba stamps it with its own source file only, yet
its machine code holds its callees' code from other files, so a changed callee module left
its callers' cached code as it was; the project's kernels are stamped with the sources of the
project modules their file imports, transitively, too (``dependency_stamp``, through cache
locators put first in numba's list when this module is imported, before any kernel is
defined)."""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

__all__ = ["JIT", "JIT_INNER", "JIT_INNER_NO_NRT", "JIT_NO_NRT", "NUMPY_ERRORS", "PACKAGES",
           "compile_pending", "dependency_files", "dependency_stamp"]

#: numba options of every compiled function of the project (``@numba.njit(**JIT, ...)``):
#: cached on disk, and without the C-callable wrapper numba otherwise compiles into each
#: function for its use as a first-class function value (``cfunc``-style addresses, which
#: nothing of the project takes): a third of the IR numba lowered for a fresh install's first
#: env step (issue 17 item 1).
JIT: dict = {"cache": True, "no_cfunc_wrapper": True}
#: ``JIT`` for functions only compiled code calls: no CPython wrapper either (it unboxes every
#: argument and boxes the result: every member where they are records; a Python call of one
#: crashes the process, ``tests/twing_sim/sim/test_kernel_wrappers.py``).
JIT_INNER: dict = {**JIT, "no_cpython_wrapper": True}
#: ``JIT`` without numba's reference counting (``_nrt``, a numba option its type stubs do not
#: list): no atomic increment and decrement of every array a record holds at each call and
#: field read, in loops where those were a tenth of the time (the blade-element loop, the
#: simulator's step). Such a function allocates nothing, and every compiled function it calls
#: is marked so too or inlined (``tests/twing_sim/sim/test_kernel_nrt.py``).
JIT_NO_NRT: dict = {**JIT, "_nrt": False}
#: ``JIT_NO_NRT`` for functions only compiled code calls (no CPython wrapper, as ``JIT_INNER``).
JIT_INNER_NO_NRT: dict = {**JIT_INNER, "_nrt": False}
#: numba's "numpy" error model, added to one of the above: a float division by zero gives
#: IEEE inf or nan instead of the divisor test and ZeroDivisionError of its default ("python")
#: model. For kernels whose divisors are guarded or nonzero by construction and whose callers
#: check that the results are finite (the blade-element kernel, ``aero.bem_kernel``: 0.95-0.98x
#: its time, the same bits); the plant's kernels keep the default.
NUMPY_ERRORS: dict = {"error_model": "numpy"}


def compile_pending(dispatcher) -> bool:
    """Whether calling ``dispatcher`` (``cache=True``) will compile: nothing compiled in
    this process and no usable entry in numba's on-disk cache (its index is missing, or
    stale: another source or numba version). Reads the small index file only."""
    if dispatcher.overloads:
        return False
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    try:
        return not cache_file._load_index()  # type: ignore[union-attr]
    except Exception:  # numba's cache internals moved, or no cache: say nothing
        return False


# --------------------------------------------------------------------------- cache stamps
#: The project's top-level packages: a kernel's cached code is stamped with the sources of the
#: modules of these it imports (``dependency_files``).
PACKAGES = ("aero", "twing_sim", "controllers", "scenarios")
_ROOT = Path(__file__).resolve().parents[1]


def _module_file(name: str) -> Path | None:
    """The source file of project module ``name`` (a module or a package), or None."""
    base = _ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


@functools.cache
def _imported_files(path: Path) -> frozenset[Path]:
    """The project modules the source at ``path`` imports (absolute and relative imports;
    ``from a import b`` names a.b too where that is a module)."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = path.parent.relative_to(_ROOT).parts if path.is_relative_to(_ROOT) else ()
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            parts = tuple(package[:len(package) - node.level + 1]) if node.level else ()
            module = ".".join((*parts, *(node.module.split(".") if node.module else ())))
            names += [module] + [f"{module}.{a.name}" for a in node.names]
    found = (_module_file(n) for n in names if n.split(".")[0] in PACKAGES)
    return frozenset(f for f in found if f is not None and f != path)


def dependency_files(path: str | Path) -> tuple[Path, ...]:
    """Every project module the source at ``path`` imports, directly or through others,
    sorted (itself not included)."""
    start = Path(path).resolve()
    seen, todo = set(), [start]
    while todo:
        for f in _imported_files(todo.pop()):
            if f not in seen and f != start:
                seen.add(f)
                todo.append(f)
    return tuple(sorted(seen))


@functools.cache
def _content_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def dependency_stamp(path: str | Path) -> str:
    """A hash of the contents of ``dependency_files(path)``: part of the source stamp of the
    cached code of the kernels defined at ``path``. numba's own stamp is of that file alone,
    so a caller whose callee in another file changed would keep its cached, old machine
    code (numba links the callee's code into the caller's)."""
    h = hashlib.sha256()
    for f in dependency_files(path):
        h.update(f"{f.relative_to(_ROOT).as_posix()}:{_content_hash(f)};".encode())
    return h.hexdigest()


def _project_locator(base: type) -> type:
    """``base`` (a numba cache locator) for the project's files, with ``dependency_stamp``
    in the source stamp; other files are left to numba's own locators."""

    class ProjectLocator(base):
        @classmethod
        def from_function(cls, py_func, py_file):
            path = Path(py_file).resolve()
            if not any(path.is_relative_to(_ROOT / p) for p in PACKAGES):
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return super().get_source_stamp(), dependency_stamp(self._py_file)

    ProjectLocator.__name__ = ProjectLocator.__qualname__ = f"Project{base.__name__}"
    return ProjectLocator


def _install_locators() -> tuple[type, ...]:
    """Put the project's locators first in numba's list (``NUMBA_CACHE_DIR`` set, then the
    source tree's ``__pycache__``, as numba's own order); none where numba's internals moved
    (then only the kernel's own file stamps its cache, as numba does)."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    bases = [getattr(caching, n, None) or getattr(caching, "_" + n, None)
             for n in ("UserProvidedCacheLocator", "InTreeCacheLocator")]
    if impl is None or None in bases or not isinstance(getattr(impl, "_locator_classes",
                                                               None), list):
        return ()
    mine = tuple(_project_locator(b) for b in bases)
    impl._locator_classes[:0] = [c for c in mine if c.__name__ not in
                                 {k.__name__ for k in impl._locator_classes}]
    return mine


PROJECT_LOCATORS = _install_locators()
