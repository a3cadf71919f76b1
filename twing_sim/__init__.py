"""twing-sim: plant model of a twin-engine tail-sitter UAV.

Kept light: importing ``twing_sim`` loads nothing heavy; ``twing_sim.vehicle`` reads vehicle files.
``Simulator``, ``Commands`` and ``State`` (:mod:`twing_sim.sim.simulator`) load on first access.
With gymnasium installed, importing ``twing_sim`` registers the envs' ids (``twing_sim.envs``:
string entry points; only gymnasium itself is imported).
"""

from typing import Any

__version__ = "0.1.0"

_LAZY = {"Simulator": "twing_sim.sim.simulator", "Commands": "twing_sim.sim.simulator",
         "State": "twing_sim.sim.simulator"}


def __getattr__(name: str) -> Any:  # PEP 562 lazy exports
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _register_gymnasium_envs() -> None:
    import importlib.util

    if importlib.util.find_spec("gymnasium") is not None:
        from twing_sim.envs import register_envs

        register_envs()


_register_gymnasium_envs()
