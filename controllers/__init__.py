"""Closed-loop hover, transition and cruise controllers, designed from the plant's trim +
linearisation (LQR, ``controllers.design``), with a saturation-aware mixer.

Each controller has ``reset()`` and ``update(t, estimate, reference) -> Commands``:
``HoverController`` (``HoverReference``), ``CruiseController`` and ``TransitionController``
(``FlightReference``); build one with ``.design(PlantModel, vehicle, dt_s)``. Names are
exported lazily (importing this package does not import numba or the plant).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "HoverController": "controllers.hover", "HoverReference": "controllers.hover",
    "CruiseController": "controllers.flight", "TransitionController": "controllers.flight",
    "FlightReference": "controllers.flight", "Mixer": "controllers.mixer",
    "VIRTUAL_INPUTS": "controllers.mixer",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'controllers' has no attribute {name!r}")
