"""Engines: throttle lag and shaft power available, one engine per propeller, batched.

Each propeller is driven by the engine its vehicle file names (``propeller.engine``, the same
``aero.geometry.EngineCurve`` objects the solver's power matching uses). The plant's engine
state is the *effective throttle* u_e (N, n_prop) in 0..1 (0 = idle): the commanded throttle
through a first-order lag of time constant T (carburettor and induction response). rpm is not
a state here: the aero database, which has a throttle axis, gives the power-matched rpm
quasi-steadily from (flight condition, u_e); this module's power kernel gives the shaft power
available at (rpm, u_e) for logging and checks.

Lag, exact for a command held constant over the step (zero-order hold)::

    u_e(t + dt) = c + (u_e(t) - c) exp(-dt / T),     c = clip(command, 0, 1)

so the response does not depend on how a time span is cut into steps, and reaches
1 - 1/e = 63.2 % of a step at t = T. T = 0 means no lag.

Default time constant: ``DEFAULT_THROTTLE_TIME_CONSTANT_S`` = 0.15 s, the middle of the
0.1-0.2 s usually quoted for the throttle-to-torque response of small carburetted two-strokes
(ESTIMATE; the paper gives none). Note that with quasi-steady rpm the propeller's own spin-up
(rotor inertia against the torque slope, ~0.35 s at the demonstrator's hover point with the
rotor inertia of ``estimate_rotor_inertia_kgm2``) is not modelled
separately: pass a larger ``time_constant_s`` to lump it in.

Power available, as ``EngineCurve.power_available_W``: P = P_idle(rpm) + u_e (P_full(rpm) -
P_idle(rpm)), linear in rpm between the tabulated points, held beyond them, u_e clipped 0..1.

Rotating inertia: each power unit (propeller + engine rotating parts) has the inertia I_p
about its shaft (``estimate_rotor_inertia_kgm2`` unless given) and turns with Ω_p = 2π rpm/60
about its thrust axis a_p in the sense s_p (``Rotation.sign``): angular momentum in body axes
h = Σ I_p Ω_p s_p a_p (``rotor_momentum_body``, the gyroscopic input of
``twing_sim.plant.rigid_body``) and spin-up reaction -dh/dt (``rotor_spinup_moment_body``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT, JIT_INNER
from twing_sim.database.borrow import INNER

__all__ = [
    "DEFAULT_THROTTLE_TIME_CONSTANT_S", "ENGINE_ROTATING_INERTIA_KGM2", "EngineKernel",
    "EngineParams",
    "PROP_MASS_PER_D3_KGPM3", "estimate_rotor_inertia_kgm2", "power_available",
    "rotor_momentum", "rotor_momentum_body", "rotor_spinup_moment", "rotor_spinup_moment_body",
    "shaft_power_W", "throttle_lag", "throttle_lag_into", "throttle_lag_step",
]

DEFAULT_THROTTLE_TIME_CONSTANT_S = 0.15
RPM_TO_RADPS = 2.0 * math.pi / 60.0

#: Propeller mass per cubed diameter, kg/m^3: wooden/composite two-blade model-aircraft
#: propellers of 22-28 in weigh about 0.12-0.22 kg (e.g. 26x10 beech or carbon ~0.17-0.19 kg);
#: 0.66 D^3 gives 0.169 kg at 25 in. ESTIMATE (the paper gives no propeller mass).
PROP_MASS_PER_D3_KGPM3 = 0.66
#: Rotating parts of a ~100 cc single-cylinder two-stroke (7.6 hp) beside the propeller:
#: crankshaft and webs ~0.4 kg at a 25 mm radius of gyration (2.5e-4), magneto/ignition
#: rotor ~0.15 kg at a 28 mm radius of gyration (1.2e-4), prop hub, backplate and 95 mm
#: spinner ~0.1 kg as a disc of radius 48 mm (1.2e-4): ~5e-4 kg m^2. ESTIMATE.
ENGINE_ROTATING_INERTIA_KGM2 = 5.0e-4


def estimate_rotor_inertia_kgm2(propeller, engine_rotating_inertia_kgm2: float =
                                ENGINE_ROTATING_INERTIA_KGM2) -> float:
    """Rotating inertia of propeller + engine about the shaft, kg m^2 (documented ESTIMATE).

    Each blade is a uniform slender rod of mass m_b = PROP_MASS_PER_D3_KGPM3 * D^3 / 2 (half
    of a two-blade propeller) from the hub radius r_h to the tip R, about the shaft:
    I_blade = m_b (R^2 + R r_h + r_h^2) / 3; I = B I_blade + ``engine_rotating_inertia_kgm2``.
    A real blade tapers (less mass outboard) but is thick at the root; the rod is the usual
    first estimate. Demonstrator (D = 0.635 m, B = 2, r_h = 0.0476 m): m_b = 0.0845 kg,
    I_blade = 3.33e-3, I = 7.16e-3 kg m^2, so h = I Ω = 3.99 N m s at 5325 rpm per rotor.
    """
    radius = 0.5 * propeller.diameter_m
    hub = propeller.hub_radius_m
    blade_mass = PROP_MASS_PER_D3_KGPM3 * propeller.diameter_m ** 3 / 2.0
    blade = blade_mass * (radius * radius + radius * hub + hub * hub) / 3.0
    return float(propeller.blades * blade + engine_rotating_inertia_kgm2)


class EngineKernel(NamedTuple):
    """``EngineParams`` as the compiled kernels take it (``EngineParams.kernel_args``); rows
    per propeller, fields as in ``EngineParams``."""

    time_constant_s: np.ndarray
    rpm_table: np.ndarray
    power_full_W: np.ndarray
    power_idle_W: np.ndarray
    n_points: np.ndarray
    rotor_momentum_per_radps: np.ndarray


def _frozen(a, dtype=np.float64) -> np.ndarray:
    a = np.array(a, dtype=dtype, copy=True, order="C")
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class EngineParams:
    """Per-propeller power-unit data (rows in vehicle-file propeller order, SI).

    ``rpm_table``, ``power_full_W``, ``power_idle_W``: (n_prop, n_max) curve tables, row p
    valid in its first ``n_points[p]`` columns (engines may tabulate different rpm counts;
    the rest repeat the last point). ``engine_index[p]`` is the row of ``vehicle.engines``
    driving propeller p, ``engine_names[p]`` its name. ``rotor_momentum_per_radps`` (n_prop, 3)
    = I_p s_p a_p, so h = Σ Ω_p row_p.
    """

    time_constant_s: np.ndarray
    rpm_table: np.ndarray
    power_full_W: np.ndarray
    power_idle_W: np.ndarray
    n_points: np.ndarray
    max_power_W: np.ndarray
    engine_index: np.ndarray
    engine_names: tuple[str, ...]
    propeller_names: tuple[str, ...]
    rotor_inertia_kgm2: np.ndarray
    rotor_momentum_per_radps: np.ndarray

    @classmethod
    def from_curves(cls, curves, time_constant_s=DEFAULT_THROTTLE_TIME_CONSTANT_S, *,
                    engine_index=None, propeller_names=None, rotor_inertia_kgm2=0.0,
                    rotor_axis_body=(1.0, 0.0, 0.0), rotor_sign=1.0) -> EngineParams:
        """From one ``EngineCurve`` per propeller. ``time_constant_s`` (>= 0 s; 0: no lag),
        ``rotor_inertia_kgm2`` (>= 0), ``rotor_sign`` (+-1): scalars or one per propeller;
        ``rotor_axis_body``: a unit vector or one per propeller."""
        curves = tuple(curves)
        n = len(curves)

        def per_prop(value, shape, what):
            a = np.broadcast_to(np.asarray(value, dtype=np.float64), (n, *shape))
            if not np.all(np.isfinite(a)):
                raise ValueError(f"EngineParams.{what}: expected finite values, got "
                                 f"{np.asarray(value).tolist()!r}")
            return a

        tau = per_prop(time_constant_s, (), "time_constant_s")
        i_p = per_prop(rotor_inertia_kgm2, (), "rotor_inertia_kgm2")
        axis = per_prop(rotor_axis_body, (3,), "rotor_axis_body")
        sign = per_prop(rotor_sign, (), "rotor_sign")
        if np.any(tau < 0.0):
            raise ValueError(f"EngineParams.time_constant_s: expected values >= 0 s, got "
                             f"{tau.tolist()!r}")
        if np.any(i_p < 0.0) or np.any(np.abs(sign) != 1.0) \
                or np.any(np.abs(np.linalg.norm(axis, axis=1) - 1.0) > 1e-9):
            raise ValueError("EngineParams: rotor_inertia_kgm2 must be >= 0, rotor_sign +-1, "
                             "rotor_axis_body unit vectors")
        width = max((len(c.rpm) for c in curves), default=1)
        tables = np.zeros((3, n, width))
        for p, c in enumerate(curves):
            for t, col in enumerate((c.rpm, c.power_full_W, c.power_idle_W)):
                tables[t, p, :len(col)] = col
                tables[t, p, len(col):] = col[-1]
        return cls(time_constant_s=_frozen(tau), rpm_table=_frozen(tables[0]),
                   power_full_W=_frozen(tables[1]), power_idle_W=_frozen(tables[2]),
                   n_points=_frozen([len(c.rpm) for c in curves], np.int64),
                   max_power_W=_frozen([c.max_power_W for c in curves]),
                   engine_index=_frozen(np.arange(n) if engine_index is None else engine_index,
                                        np.int64),
                   engine_names=tuple(c.name for c in curves),
                   propeller_names=tuple(propeller_names or (f"propeller{p}" for p in range(n))),
                   rotor_inertia_kgm2=_frozen(i_p),
                   rotor_momentum_per_radps=_frozen(i_p[:, None] * sign[:, None] * axis + 0.0))

    @classmethod
    def from_vehicle(cls, vehicle, time_constant_s=DEFAULT_THROTTLE_TIME_CONSTANT_S, *,
                     rotor_inertia_kgm2=None) -> EngineParams:
        """Each propeller of ``vehicle`` mapped to its engine (``propeller.engine``), with its
        axis, rotation sense and rotating inertia (``estimate_rotor_inertia_kgm2`` unless
        ``rotor_inertia_kgm2`` is given: a scalar or one per propeller)."""
        props = vehicle.aero.propellers
        names = [e.name for e in vehicle.engines]
        if any(p.engine is None or p.engine.name not in names for p in props):
            raise ValueError(f"vehicle {vehicle.name!r}: every propeller needs an engine of "
                             f"its [[engine]] list ({', '.join(names)})")
        if rotor_inertia_kgm2 is None:
            rotor_inertia_kgm2 = [estimate_rotor_inertia_kgm2(p) for p in props]
        return cls.from_curves([p.engine for p in props], time_constant_s,
                               engine_index=[names.index(p.engine.name) for p in props],
                               propeller_names=[p.name for p in props],
                               rotor_inertia_kgm2=rotor_inertia_kgm2,
                               rotor_axis_body=np.array([p.axis for p in props]).reshape(-1, 3),
                               rotor_sign=[p.rotation.sign for p in props])

    def kernel_args(self) -> EngineKernel:
        """The ``params`` record of ``throttle_lag_step`` and ``shaft_power_W``."""
        return EngineKernel(self.time_constant_s, self.rpm_table, self.power_full_W,
                            self.power_idle_W, self.n_points, self.rotor_momentum_per_radps)

    @property
    def n_engines(self) -> int:
        return len(self.time_constant_s)


# --------------------------------------------------------------------------- kernels
@nb.njit(**INNER)
def _clip01(x):
    return min(max(x, 0.0), 1.0)


@nb.njit(**JIT)
def throttle_lag_step(throttle, command, dt, params, out):
    """Effective throttle (N, n_prop) after ``dt`` s toward ``command`` (N, n_prop, clipped
    0..1), exact first-order discretisation; ``out`` may be ``throttle``. Returns ``out``."""
    throttle_lag_into(throttle, command, dt, params, out)
    return out


@nb.njit(**INNER)
def throttle_lag_into(throttle, command, dt, params, out):
    """``throttle_lag_step`` into ``out``, returning nothing and allocating nothing (callable
    from the simulator's step, compiled without reference counting)."""
    tau = params.time_constant_s
    for p in range(throttle.shape[1]):
        decay = math.exp(-dt / tau[p]) if tau[p] > 0.0 else 0.0
        for i in range(throttle.shape[0]):
            c = _clip01(command[i, p])
            out[i, p] = _clip01(c + (throttle[i, p] - c) * decay)


@nb.njit(**JIT_INNER)
def _interp_held(x, xp, fp, n):
    """np.interp(x, xp[:n], fp[:n]) (held beyond the ends)."""
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    slope = (fp[hi] - fp[lo]) / (xp[hi] - xp[lo])
    return slope * (x - xp[lo]) + fp[lo]


@nb.njit(**JIT)
def shaft_power_W(rpm, throttle, params, out):
    """Shaft power available (N, n_prop) W at rpm (N, n_prop) and effective throttle."""
    rpm_t, full_t, idle_t, n_pts = params.rpm_table, params.power_full_W, \
        params.power_idle_W, params.n_points
    for i in range(rpm.shape[0]):
        for p in range(rpm.shape[1]):
            r = rpm[i, p]
            k = n_pts[p]
            full = _interp_held(r, rpm_t[p], full_t[p], k)
            idle = _interp_held(r, rpm_t[p], idle_t[p], k)
            out[i, p] = idle + _clip01(throttle[i, p]) * (full - idle)
    return out


@nb.njit(**JIT)
def rotor_momentum_body(rpm, momentum_per_radps, out):
    """h (N, 3) body N m s from rpm (N, n_prop) and ``rotor_momentum_per_radps``."""
    for i in range(rpm.shape[0]):
        rotor_momentum_row(rpm, i, momentum_per_radps, out)
    return out


@nb.njit(**INNER)
def rotor_momentum_row(rpm, i, momentum_per_radps, out):
    """Row i of ``rotor_momentum_body``."""
    hx = hy = hz = 0.0
    for k in range(rpm.shape[1]):
        w = rpm[i, k] * RPM_TO_RADPS
        hx += w * momentum_per_radps[k, 0]
        hy += w * momentum_per_radps[k, 1]
        hz += w * momentum_per_radps[k, 2]
    out[i, 0], out[i, 1], out[i, 2] = hx, hy, hz


@nb.njit(**JIT)
def rotor_spinup_moment_body(rpm_rate_per_s, momentum_per_radps, out):
    """Spin-up reaction -dh/dt (N, 3) body N m from d(rpm)/dt (N, n_prop), rpm/s."""
    rotor_momentum_body(rpm_rate_per_s, momentum_per_radps, out)
    for i in range(out.shape[0]):
        for j in range(3):
            out[i, j] = -out[i, j]
    return out


# --------------------------------------------------------------------------- Python wrappers
def _rows(a, n_prop: int, name: str) -> tuple[np.ndarray, bool]:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim > 2 or a.shape[-1:] != (n_prop,):
        raise ValueError(f"{name}: expected shape ({n_prop},) or (N, {n_prop}), got {a.shape}")
    return np.array(a.reshape(-1, n_prop)), a.ndim == 1


def throttle_lag(throttle, command, dt: float, params: EngineParams) -> np.ndarray:
    """``throttle_lag_step`` on (n_prop,) or (N, n_prop) arrays (command broadcasts)."""
    x, single = _rows(throttle, params.n_engines, "throttle")
    c, _ = _rows(command, params.n_engines, "command")
    c = np.array(np.broadcast_to(c, x.shape))
    out = throttle_lag_step(x, c, float(dt), params.kernel_args(), np.empty_like(x))
    return out[0] if single else out


def power_available(rpm, throttle, params: EngineParams) -> np.ndarray:
    """``shaft_power_W`` on (n_prop,) or (N, n_prop) arrays (broadcast together), W."""
    r, t = np.broadcast_arrays(np.asarray(rpm, dtype=np.float64),
                               np.asarray(throttle, dtype=np.float64))
    r2, single = _rows(r, params.n_engines, "rpm")
    t2, _ = _rows(t, params.n_engines, "throttle")
    out = shaft_power_W(r2, t2, params.kernel_args(), np.empty_like(r2))
    return out[0] if single else out


def _per_rotor(kernel, values, params: EngineParams) -> np.ndarray:
    r = np.asarray(values, dtype=np.float64)
    r2 = np.array(r.reshape(-1, params.n_engines))
    out = kernel(r2, params.rotor_momentum_per_radps, np.empty((len(r2), 3)))
    return out[0] if r.ndim == 1 else out


def rotor_momentum(rpm, params: EngineParams) -> np.ndarray:
    """h in body axes, N m s, from rpm (n_prop,) or (N, n_prop)."""
    return _per_rotor(rotor_momentum_body, rpm, params)


def rotor_spinup_moment(rpm_rate_per_s, params: EngineParams) -> np.ndarray:
    """Spin-up reaction moment -dh/dt in body axes, N m, from d(rpm)/dt in rpm/s."""
    return _per_rotor(rotor_spinup_moment_body, rpm_rate_per_s, params)
