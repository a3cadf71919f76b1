"""tools/make_validation_figures.py --quick writes every validation figure as a real PNG and a
README.md that lists them all, atomically (no temporary files left behind)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "make_validation_figures.py"
PNG_MAGIC = b"\x89PNG"
EXPECTED = ("apc17x12_ct_cp.png", "hover_point.png", "glauert_slipstream.png",
            "flat_wing_lift_slope.png", "table3_grid_convergence.png",
            "fig19_generic_twing.png", "hover_spanwise_lift.png")


def _load_script():
    spec = importlib.util.spec_from_file_location("make_validation_figures", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(spec.name, None)
        raise
    return module


def test_quick_run_writes_every_figure_and_the_index(tmp_path):
    script = _load_script()
    assert tuple(name for name, _ in script.FIGURES) == EXPECTED
    assert script.main(["--quick", "--out", str(tmp_path)]) == 0
    readme = (tmp_path / "README.md").read_text()
    for name in EXPECTED:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_MAGIC), name
        assert len(data) > 10_000, (name, len(data))
        assert f"({name})" in readme, name  # linked from the index
    assert "make_validation_figures.py --quick" in readme
    assert "paper" in readme and " vs " in readme  # ours vs reference numbers
    leftovers = sorted(p.name for p in tmp_path.iterdir()
                       if p.name.endswith(".tmp") or p.name.startswith("."))
    assert not leftovers, leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*EXPECTED, "README.md"])
