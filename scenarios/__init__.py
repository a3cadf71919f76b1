"""Scenarios users run (TOML files in ``scenarios/data``), their pass/fail metrics and the
runner: ``load_scenario(name)``, ``list_scenarios()``, ``run_scenario(name_or_scenario)`` ->
``ScenarioResult`` (exported lazily)."""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {"load_scenario": "scenarios.spec", "list_scenarios": "scenarios.spec",
            "Scenario": "scenarios.spec", "run_scenario": "scenarios.runner",
            "ScenarioResult": "scenarios.runner"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'scenarios' has no attribute {name!r}")
