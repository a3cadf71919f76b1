"""The package's front door: ``import twing_sim`` is light and its public names load lazily
(PEP 562) to the objects of their home modules."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("gymnasium", "numba", "rerun", "matplotlib")
PUBLIC = {"Simulator": "twing_sim.sim.simulator", "Commands": "twing_sim.sim.simulator",
          "State": "twing_sim.sim.simulator", "load_vehicle": "twing_sim.vehicle.model",
          "AeroTables": "twing_sim.database.lookup", "run_scenario": "scenarios.runner"}


def _fresh(code: str):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out)


def test_import_twing_sim_loads_nothing_heavy():
    loaded = _fresh(f"import json, sys, twing_sim; print(json.dumps("
                    f"[m for m in {HEAVY!r} if m in sys.modules] + "
                    f"[m for m in sys.modules if m.startswith('twing_sim.')]))")
    assert loaded == []


def test_public_names_are_the_home_modules_objects():
    import importlib

    import twing_sim

    assert isinstance(twing_sim.__version__, str) and twing_sim.__version__
    assert set(PUBLIC) | {"__version__"} == set(twing_sim.__all__)
    assert set(PUBLIC) <= set(dir(twing_sim))
    for name, module in PUBLIC.items():
        assert getattr(twing_sim, name) is getattr(importlib.import_module(module), name), name


def test_one_lazy_name_loads_its_module_only():
    loaded = _fresh("import json, sys, twing_sim; twing_sim.load_vehicle; print(json.dumps("
                    "['numba' in sys.modules, 'twing_sim.vehicle.model' in sys.modules, "
                    "'gymnasium' in sys.modules]))")
    assert loaded == [False, True, False]


def test_unknown_name_raises_attribute_error():
    import pytest

    import twing_sim

    with pytest.raises(AttributeError, match="no attribute 'Simulatr'"):
        twing_sim.Simulatr  # noqa: B018
