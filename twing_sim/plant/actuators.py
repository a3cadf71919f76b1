"""Control-surface servos: first-order bandwidth, rate limit, position limits, faults; batched.

One servo per control surface of ``vehicle.actuators``, in vehicle-file order (the order of
``Commands.surfaces_rad`` and ``State.surface_deflection_rad``). Per step of ``dt`` s with the
command held constant (zero-order hold), for each vehicle and surface:

1. the command is clipped to the travel [min_rad, max_rad] (the servo's set-point limits);
2. exact first-order discretisation, pole a = 2π ``bandwidth_hz`` (the -3 dB frequency):
   x_lin = c + (x - c) exp(-a dt) -- independent of how a time span is cut into steps;
3. rate clamp: |x_lin - x| <= ``rate_limit_radps`` dt;
4. position clamp to [min_rad, max_rad].

While not rate limited the response is exactly the continuous first-order lag sampled at the
step times (63.2 % of a step at t = 1/a).

Faults, one code per vehicle and surface (``fault`` (N, n_surf) int64): ``FAULT_NONE`` (0),
``FAULT_STUCK`` (1: the surface holds its present deflection), ``FAULT_FLOATING`` (2: the servo
has lost hinge stiffness; a floating surface trails to its zero-hinge-moment deflection, which
needs hinge-moment data the aero database does not have yet, so for now it is held at its
present deflection like a stuck one -- documented placeholder, same code path for scenarios).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.database.borrow import INNER

__all__ = [
    "FAULT_FLOATING", "FAULT_NONE", "FAULT_STUCK", "ActuatorKernel", "ActuatorParams",
    "actuator_into", "actuator_step",
    "servo_step",
]

FAULT_NONE = 0
FAULT_STUCK = 1
FAULT_FLOATING = 2


class ActuatorKernel(NamedTuple):
    """``ActuatorParams`` as ``actuator_step`` takes it (``ActuatorParams.kernel_args``), one
    entry per surface."""

    pole_radps: np.ndarray
    rate_limit_radps: np.ndarray
    min_rad: np.ndarray
    max_rad: np.ndarray


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True, order="C").reshape(-1)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class ActuatorParams:
    """Servo data, one entry per control surface in vehicle-file order (SI)."""

    names: tuple[str, ...]
    bandwidth_hz: np.ndarray
    rate_limit_radps: np.ndarray
    min_rad: np.ndarray
    max_rad: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for key in ("bandwidth_hz", "rate_limit_radps", "min_rad", "max_rad"):
            a = _frozen(getattr(self, key))
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"ActuatorParams.{key}: expected {n} finite values, got "
                                 f"{np.asarray(getattr(self, key)).tolist()!r}")
            object.__setattr__(self, key, a)
        if np.any(self.bandwidth_hz <= 0.0) or np.any(self.rate_limit_radps <= 0.0):
            raise ValueError("ActuatorParams: bandwidth_hz and rate_limit_radps must be > 0")
        if np.any(self.max_rad < self.min_rad):
            raise ValueError("ActuatorParams: max_rad must be >= min_rad")

    @classmethod
    def from_vehicle(cls, vehicle) -> ActuatorParams:
        """The vehicle's servos (``vehicle.actuators``, in ``vehicle.surface_names`` order)."""
        acts = vehicle.actuators
        return cls(names=tuple(a.name for a in acts),
                   bandwidth_hz=[a.bandwidth_hz for a in acts],
                   rate_limit_radps=[a.rate_limit_radps for a in acts],
                   min_rad=[a.min_rad for a in acts], max_rad=[a.max_rad for a in acts])

    @property
    def pole_radps(self) -> np.ndarray:
        """First-order pole a = 2π bandwidth_hz, rad/s."""
        return 2.0 * math.pi * self.bandwidth_hz

    @property
    def n_surfaces(self) -> int:
        return len(self.names)

    def kernel_args(self) -> ActuatorKernel:
        """The ``params`` record of ``actuator_step``."""
        pole = self.pole_radps
        pole.flags.writeable = False
        return ActuatorKernel(pole, self.rate_limit_radps, self.min_rad, self.max_rad)


@nb.njit(**JIT)
def actuator_step(deflection, command, dt, fault, params, out):
    """Deflections (N, n_surf) rad after ``dt`` s toward ``command`` (N, n_surf) rad, with
    per-vehicle, per-surface ``fault`` codes (N, n_surf) int; ``out`` may be ``deflection``.
    Returns ``out``."""
    actuator_into(deflection, command, dt, fault, params, out)
    return out


@nb.njit(**INNER)
def actuator_into(deflection, command, dt, fault, params, out):
    """``actuator_step`` into ``out``, returning nothing and allocating nothing (callable
    from the simulator's step, compiled without reference counting)."""
    pole, rate, lo, hi = params.pole_radps, params.rate_limit_radps, params.min_rad, \
        params.max_rad
    for s in range(deflection.shape[1]):
        decay = math.exp(-pole[s] * dt)
        for i in range(deflection.shape[0]):
            x = deflection[i, s]
            if fault[i, s] != FAULT_NONE:  # stuck or floating (held, see module docstring)
                out[i, s] = x
                continue
            c = min(max(command[i, s], lo[s]), hi[s])
            dx = c + (x - c) * decay - x
            dmax = rate[s] * dt
            dx = min(max(dx, -dmax), dmax)
            out[i, s] = min(max(x + dx, lo[s]), hi[s])


def servo_step(deflection, command, dt: float, params: ActuatorParams,
               fault=None) -> np.ndarray:
    """``actuator_step`` on (n_surf,) or (N, n_surf) arrays; ``command`` and ``fault``
    (default: no fault) broadcast against ``deflection``."""
    d = np.asarray(deflection, dtype=np.float64)
    n = params.n_surfaces
    if d.ndim > 2 or d.shape[-1:] != (n,):
        raise ValueError(f"deflection: expected shape ({n},) or (N, {n}), got {d.shape}")
    x = np.array(d.reshape(-1, n))
    c = np.array(np.broadcast_to(np.asarray(command, dtype=np.float64),
                                             d.shape).reshape(-1, n))
    f = np.zeros(x.shape, dtype=np.int64) if fault is None else np.array(
        np.broadcast_to(np.asarray(fault, dtype=np.int64), d.shape).reshape(-1, n))
    out = actuator_step(x, c, float(dt), f, params.kernel_args(), np.empty_like(x))
    return out[0] if d.ndim == 1 else out
