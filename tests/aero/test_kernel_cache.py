"""numba's disk cache stamps a compiled function with its own source file only, while the
compiled code holds its callees' code from other files: ``aero.kernel_cache`` stamps the
project's kernels with the sources of the project modules their file imports too, so a
changed callee module recompiles its callers (a changed ``lookup.py`` left the step's cached
copy of the old lookup running)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from aero import kernel_cache

ROOT = Path(__file__).resolve().parents[2]


def _rel(paths) -> set[str]:
    return {p.relative_to(ROOT).as_posix() for p in paths}


def test_dependency_files_follow_the_imports_transitively():
    step = _rel(kernel_cache.dependency_files(ROOT / "twing_sim/sim/kernel.py"))
    # direct imports, and through them (lookup -> simd, structrefs; kernel_cache from all)
    assert {"twing_sim/database/lookup.py", "twing_sim/plant/ground.py",
            "twing_sim/plant/rigid_body.py", "twing_sim/database/simd.py",
            "twing_sim/database/structrefs.py", "aero/kernel_cache.py"} <= step
    assert "twing_sim/sim/kernel.py" not in step and "twing_sim/cli/main.py" not in step
    assert _rel(kernel_cache.dependency_files(ROOT / "aero/bem_kernel.py")) == {
        "aero/kernel_cache.py", "aero/vortex_ring.py"}
    # a relative import (aero/airfoil.py: from .geometry import ...)
    assert "aero/geometry.py" in _rel(kernel_cache.dependency_files(ROOT / "aero/airfoil.py"))


def test_the_stamp_changes_with_a_dependencys_content(monkeypatch):
    path = ROOT / "twing_sim/sim/kernel.py"
    before = kernel_cache.dependency_stamp(path)
    assert kernel_cache.dependency_stamp(path) == before  # deterministic
    real = kernel_cache._content_hash
    monkeypatch.setattr(kernel_cache, "_content_hash", lambda p: "edited" if p.name == "lookup.py"
                        else real(p))
    assert kernel_cache.dependency_stamp(path) != before


def test_project_kernels_use_the_project_locator_others_numbas():
    from twing_sim.sim import kernel

    loc = kernel._run_steps._cache._impl.locator
    assert type(loc).__name__.startswith("Project") and kernel_cache.PROJECT_LOCATORS
    own, deps = loc.get_source_stamp()
    assert deps == kernel_cache.dependency_stamp(ROOT / "twing_sim/sim/kernel.py")
    outside = numba.njit(cache=True)(lambda x: x + 1.0)  # a test file: not the project's
    assert not type(outside._cache._impl.locator).__name__.startswith("Project")


def test_a_changed_callee_module_makes_the_cached_caller_stale(tmp_path):
    """Through numba's own index: a kernel of aero/bem_kernel.py compiled into a fresh cache
    is found there by a second process, and is stale for a third that sees another content of
    aero/vortex_ring.py (one of the modules bem_kernel.py imports)."""
    script = textwrap.dedent("""
        import sys
        from aero import kernel_cache
        if sys.argv[1] == "edited":
            real = kernel_cache._content_hash
            kernel_cache._content_hash = lambda p: "x" if p.name == "vortex_ring.py" else real(p)
        from aero import bem_kernel
        import numpy as np
        pending = kernel_cache.compile_pending(bem_kernel.interp_scalar)
        bem_kernel.interp_scalar(0.5, np.array([0.0, 1.0]), np.array([0.0, 2.0]))
        print(pending)
    """)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(ROOT)}

    def pending(mode: str) -> str:
        out = subprocess.run([sys.executable, "-c", script, mode], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=300, check=True)
        return out.stdout.strip()

    assert pending("plain") == "True"  # an empty cache
    assert pending("plain") == "False"  # found
    assert pending("edited") == "True"  # its dependency changed: compiled again
