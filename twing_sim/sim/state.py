"""The Simulator's value types: ``Commands`` in, ``State`` out, ``SimulationDiverged``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Commands", "SimulationDiverged", "State"]


def _all_finite(a: np.ndarray) -> bool:
    """Whether every value of ``a`` is finite; a few values (one vehicle's commands, made at
    every controller update) through Python's floats, ~5x faster than numpy's reduction."""
    if a.size <= 32:
        return all(map(math.isfinite, a.ravel().tolist()))
    return bool(np.isfinite(a).all())


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Commands:
    """Commands held over a step: ``throttle`` (n_prop,) in 0..1 (0 = idle) and
    ``surfaces_rad`` (n_surf,) in the vehicle file's order, or with a leading batch axis; a
    scalar broadcasts (the defaults: engines idle, surfaces neutral). The arrays are
    read-only copies: a ``Simulator`` converts a ``Commands`` once and reuses it while the
    same object comes back."""

    throttle: np.ndarray = field(default_factory=lambda: _frozen(0.0))
    surfaces_rad: np.ndarray = field(default_factory=lambda: _frozen(0.0))

    def __post_init__(self) -> None:
        for name in ("throttle", "surfaces_rad"):
            a = _frozen(getattr(self, name))
            if not _all_finite(a):
                raise ValueError(f"Commands.{name}: expected finite values, got {a.tolist()!r}")
            object.__setattr__(self, name, a)


@dataclass(frozen=True)
class State:
    """Plant state (docs/conventions.md); with a batch every field gains a leading
    axis N (``t_s`` then is (N,)). A snapshot: its arrays are the caller's own."""

    t_s: float | np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    quat_body_to_ned_wxyz: np.ndarray
    omega_body_radps: np.ndarray
    rpm: np.ndarray
    surface_deflection_rad: np.ndarray


class SimulationDiverged(FloatingPointError):
    """A non-finite state: ``step`` (1-based since the reset), ``vehicle``, ``quantity``."""

    def __init__(self, step: int, vehicle: int, quantity: str, t_s: float) -> None:
        self.step, self.vehicle, self.quantity, self.t_s = step, vehicle, quantity, t_s
        super().__init__(f"simulation diverged at step {step} (t = {t_s:.6g} s): "
                         f"{quantity} of vehicle {vehicle} is not finite")
