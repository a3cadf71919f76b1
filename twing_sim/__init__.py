"""twing-sim: plant model of a twin-engine tail-sitter UAV.

Importing ``twing_sim`` loads nothing heavy (no numba, gymnasium, rerun or matplotlib): the
public names load on first access (PEP 562):

- ``Simulator``, ``Commands``, ``State``: :mod:`twing_sim.sim.simulator`
- ``load_vehicle``: :mod:`twing_sim.vehicle.model`
- ``AeroTables``: :mod:`twing_sim.database.lookup`
- ``run_scenario``: :mod:`scenarios.runner`

The Gymnasium envs register when :mod:`twing_sim.envs` is imported; in a fresh interpreter
``gymnasium.make("twing_sim.envs:twing_sim/Hover-v0")`` does that import itself.
"""

from typing import Any

__version__ = "0.1.0"

_LAZY = {"Simulator": "twing_sim.sim.simulator", "Commands": "twing_sim.sim.simulator",
         "State": "twing_sim.sim.simulator", "load_vehicle": "twing_sim.vehicle.model",
         "AeroTables": "twing_sim.database.lookup", "run_scenario": "scenarios.runner"}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:  # PEP 562 lazy exports
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later accesses skip __getattr__
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
