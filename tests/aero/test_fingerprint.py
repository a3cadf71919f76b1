"""``aero.database.solver_fingerprint``: the solver's version, numerical constants, case
defaults and shipped data, not its source text (issue 16, item 8)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import aero
from aero import database, panel

ROOT = Path(aero.__file__).resolve().parents[1]


def _fingerprint_of(tree: Path) -> str:
    """The fingerprint that a fresh interpreter computes from the ``aero`` package in tree."""
    code = "from aero.database import solver_fingerprint; print(solver_fingerprint())"
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env={"PYTHONPATH": str(tree)},
                         capture_output=True, text=True, check=True)
    return out.stdout.strip()


@pytest.fixture(scope="module")
def copied(tmp_path_factory) -> Path:
    """A copy of the ``aero`` package (no compiled caches) to edit."""
    tree = tmp_path_factory.mktemp("tree")
    shutil.copytree(ROOT / "aero", tree / "aero",
                    ignore=shutil.ignore_patterns("__pycache__", "plotting"))
    return tree


def test_docstring_and_comment_edits_keep_it(copied):
    before = _fingerprint_of(copied)
    assert before == database.solver_fingerprint()
    src = copied / "aero" / "panel.py"
    text = src.read_text(encoding="utf-8")
    text = text.replace('"""Fixed-wake vortex-ring panel method', '"""A fixed-wake panel method', 1)
    src.write_text(text + "\n# a comment at the end\n", encoding="utf-8")
    assert _fingerprint_of(copied) == before


def test_a_data_file_edit_changes_it(copied):
    before = _fingerprint_of(copied)
    csv = sorted((copied / "aero" / "data").glob("*.csv"))[0]
    csv.write_bytes(csv.read_bytes() + b"\n")
    assert _fingerprint_of(copied) != before


@pytest.mark.parametrize(("module", "name", "value"), [
    (panel, "CORE_FRACTION", 0.06), (aero, "SOLVER_VERSION", "0.0.0-test")])
def test_a_changed_setting_or_version_changes_it(monkeypatch, module, name, value):
    database.solver_fingerprint.cache_clear()
    before = database.solver_fingerprint()
    monkeypatch.setattr(module, name, value)
    database.solver_fingerprint.cache_clear()
    try:
        assert database.solver_fingerprint() != before
    finally:
        monkeypatch.undo()
        database.solver_fingerprint.cache_clear()
    assert database.solver_fingerprint() == before


def test_every_listed_constant_exists():
    import importlib

    for module, name in database.NUMERICAL_CONSTANTS:
        assert hasattr(importlib.import_module(module), name), (module, name)
