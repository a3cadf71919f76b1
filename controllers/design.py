"""Gain design from the plant's trim + linearisation (python-control LQR), scheduled.

Design model at one trim point (``twing_sim.sim.trim``): the 12-state error dynamics
(x_e = [n, e, d, vn, ve, vd, phi(3), p, q, r], NED errors in the *path frame*, i.e. rotated by
the reference heading, so one design serves every heading), written in the mixer's six
virtual inputs v = [throttle_mean, throttle_diff, elevon_sym, elevon_diff, rudder_sym,
rudder_diff] (``controllers.mixer``), augmented with

* first-order actuator lags a' = (v_cmd - a) / tau (the throttle lag of the engine model and
  the servos' bandwidth, tau = 1 / (2 pi f_bw)): the controller keeps an internal model of
  them, so the design knows the 0.15 s engine lag;
* integrators of the position errors that the mode holds (all three in hover; altitude and
  cross-track in wing-borne flight, where the along-track position is not held and is dropped
  from the model).

LQR weights by Bryson's rule (1 / max acceptable value^2, the maxima in ``HoverWeights`` /
``FlightWeights``); ``lqr_gain`` (python-control's ``lqr``, computed without importing it)
gives K with v_cmd = v_trim - K z. The closed-loop poles
and, per virtual input, the loop-at-the-input gain and phase margins (that loop broken, the
others closed; computed when first read) are kept with each design for the docs
(``tools/design_controllers.py``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from controllers.mixer import VIRTUAL_INPUTS, Mixer
from twing_sim.sim.trim import PlantModel, TrimPoint, jacobians, trim_hover, trim_level

__all__ = ["Blend", "FlightWeights", "GainPoint", "HoverWeights", "Schedule",
           "design_flight_schedule", "design_hover_schedule", "design_point", "loop_margins",
           "lqr_gain"]


@dataclass(frozen=True)
class HoverWeights:
    """Bryson maxima for hover (SI)."""

    position_m: float = 0.4
    altitude_m: float = 0.2
    velocity_mps: float = 0.8
    vertical_velocity_mps: float = 0.4
    attitude_rad: float = 0.12
    rate_radps: float = 0.8
    integral_m_s: float = 0.8
    actuator_state: float = 1.0
    throttle: float = 0.15
    throttle_diff: float = 0.1
    surface_rad: float = 0.25


@dataclass(frozen=True)
class FlightWeights:
    """Bryson maxima for transition and wing-borne flight (SI)."""

    cross_track_m: float = 2.0
    altitude_m: float = 0.5
    velocity_mps: float = 1.0
    vertical_velocity_mps: float = 0.5
    attitude_rad: float = 0.15
    rate_radps: float = 0.8
    integral_m_s: float = 2.0
    actuator_state: float = 1.0
    throttle: float = 0.2
    throttle_diff: float = 0.1
    surface_rad: float = 0.25


@dataclass(frozen=True, eq=False)
class GainPoint:
    """One design: its trim, the gain K (6 x n_z), the model and what it reaches.

    ``z = [x_e (kept states), integrals, a - a_trim (6 actuator lag states)]``. ``margins``
    (``loop_margins``) is computed on first use: the docs and tests read it, flying does not
    (six frequency-response margin searches per point, ~20 % of a schedule's design time).
    """

    trim: TrimPoint
    schedule_value: float
    kept_states: tuple[int, ...]
    integrated_states: tuple[int, ...]
    v_trim: np.ndarray  # (6,)
    gain: np.ndarray  # (6, n_z)
    a: np.ndarray
    b: np.ndarray
    poles: np.ndarray

    @functools.cached_property
    def margins(self) -> dict:
        """Per virtual input: gain margin (dB) and phase margin (deg), ``loop_margins``."""
        return loop_margins(self)


class Blend(NamedTuple):
    """A place on a schedule: value = (1 - weight) point[lower] + weight point[upper]."""

    lower: int
    upper: int
    weight: float


@dataclass(frozen=True, eq=False)
class Schedule:
    """Gain points sorted by ``schedule_value`` (wind speed for hover, airspeed in flight);
    ``at(s)`` interpolates K, v_trim and the trim attitude linearly (clamped at the ends)."""

    mode: str  # "hover" or "flight"
    points: tuple[GainPoint, ...]
    tau_s: np.ndarray  # (6,) actuator lag time constants of the virtual inputs

    @functools.cached_property
    def values(self) -> np.ndarray:
        """The points' schedule values (made once: ``weights`` reads them at every update)."""
        values = np.array([p.schedule_value for p in self.points])
        values.flags.writeable = False
        return values

    def weights(self, s: float) -> Blend:
        """The two points around ``s`` and the weight of the upper one (clamped ends)."""
        vals = self.values
        if len(vals) == 1 or s <= vals[0]:
            return Blend(0, 0, 0.0)
        if s >= vals[-1]:
            return Blend(len(vals) - 1, len(vals) - 1, 0.0)
        j = int(np.searchsorted(vals, s)) - 1
        return Blend(j, j + 1, float((s - vals[j]) / (vals[j + 1] - vals[j])))


def _lag_time_constants(model: PlantModel, vehicle) -> np.ndarray:
    tau_t = float(np.mean(model.engines.time_constant_s))
    bw = np.array([a.bandwidth_hz for a in vehicle.actuators])
    tau_s = float(1.0 / (2.0 * math.pi * np.mean(bw)))
    return np.array([tau_t, tau_t, tau_s, tau_s, tau_s, tau_s])


def _path_rotation(psi: float) -> np.ndarray:
    """12x12: NED position/velocity errors -> path frame (along, cross, down) for heading psi."""
    c, s = math.cos(psi), math.sin(psi)
    r = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    t = np.eye(12)
    t[0:3, 0:3] = r
    t[3:6, 3:6] = r
    return t


def design_point(model: PlantModel, mixer: Mixer, trim: TrimPoint, tau_s: np.ndarray, *,
                 psi_rad: float, kept: tuple[int, ...], integrated: tuple[int, ...],
                 q_diag: np.ndarray, r_diag: np.ndarray, schedule_value: float) -> GainPoint:
    """LQR at one trim point (see the module docstring)."""
    a_lin, b_lin = jacobians(model, trim)
    t = _path_rotation(psi_rad)
    a12 = t @ a_lin @ t.T
    b12 = t @ b_lin @ mixer.matrix  # per-actuator inputs -> virtual inputs
    keep = list(kept)
    nk, ni, na = len(keep), len(integrated), 6
    a = np.zeros((nk + ni + na, nk + ni + na))
    a[:nk, :nk] = a12[np.ix_(keep, keep)]
    a[:nk, nk + ni:] = b12[keep]
    for k, state in enumerate(integrated):
        a[nk + k, keep.index(state)] = 1.0
    a[nk + ni:, nk + ni:] = -np.diag(1.0 / tau_s)
    b = np.zeros((nk + ni + na, na))
    b[nk + ni:, :] = np.diag(1.0 / tau_s)
    gain, poles = lqr_gain(a, b, np.diag(q_diag), np.diag(r_diag))
    v_trim = mixer.to_virtual(trim.inputs)
    return GainPoint(trim, float(schedule_value), tuple(kept), tuple(integrated), v_trim,
                     np.asarray(gain), a, b, np.asarray(poles))


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray,
             r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, closed-loop poles) of the continuous LQR: K = R^-1 B^T X with X the stabilising
    solution of A^T X + X A - X B R^-1 B^T X + Q = 0, poles = eig(A - B K).

    Computed as python-control's ``lqr(..., method="scipy")`` computes it (its method without
    slycot: scipy's ``solve_continuous_are``, then the same solve and eigenvalues; the same
    numbers bit for bit, ``tests/controllers/test_controllers.py``), without importing
    python-control (~1 s of every scenario start: it imports matplotlib and scipy.signal).
    """
    from scipy.linalg import solve_continuous_are

    x = solve_continuous_are(a, b, q, r)
    k = np.linalg.solve(r, b.T @ x)
    poles, _ = np.linalg.eig(a - b @ k)
    return k, poles


def loop_margins(point: GainPoint) -> dict:
    """Per virtual input: gain margin (dB, None = infinite) and phase margin (deg) of the
    loop broken at that input with the other loops closed."""
    import control

    out = {}
    a, b, k = point.a, point.b, point.gain
    for i, name in enumerate(VIRTUAL_INPUTS):
        others = [j for j in range(b.shape[1]) if j != i]
        a_i = a - b[:, others] @ k[others]
        loop = control.ss(a_i, b[:, [i]], k[[i]], np.zeros((1, 1)))
        gm, pm, _, _ = control.margin(loop)
        gm_db = None if not np.isfinite(gm) else float(20.0 * np.log10(gm))
        out[name] = {"gain_margin_dB": gm_db,
                     "phase_margin_deg": None if not np.isfinite(pm) else float(pm)}
    return out


def _bryson(maxima) -> np.ndarray:
    return 1.0 / np.square(np.asarray(maxima, dtype=float))


def design_hover_schedule(model: PlantModel, vehicle, winds_mps=(0.0, 2.0, 4.0, 6.096, 8.0),
                          weights: HoverWeights = HoverWeights(),
                          altitude_m: float = 10.0) -> Schedule:
    """Hover designs at crosswinds (onto the belly, heading 0) of ``winds_mps``; the schedule
    variable is the crosswind speed (the controller estimates it from its tilt)."""
    mixer, tau = Mixer.from_model(model), _lag_time_constants(model, vehicle)
    w = weights
    q = _bryson([w.position_m] * 2 + [w.altitude_m] + [w.velocity_mps] * 2
                + [w.vertical_velocity_mps] + [w.attitude_rad] * 3 + [w.rate_radps] * 3
                + [w.integral_m_s] * 3 + [w.actuator_state] * 6)
    r = _bryson([w.throttle, w.throttle_diff] + [w.surface_rad] * 4)
    points = []
    for speed in winds_mps:
        trim = trim_hover(model, (-speed, 0.0, 0.0), psi_rad=0.0, altitude_m=altitude_m)
        points.append(design_point(model, mixer, trim, tau, psi_rad=0.0,
                                   kept=tuple(range(12)), integrated=(0, 1, 2), q_diag=q,
                                   r_diag=r, schedule_value=speed))
    return Schedule("hover", tuple(points), tau)


def design_flight_schedule(model: PlantModel, vehicle,
                           airspeeds_mps=(0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.5, 15.0, 17.5,
                                          20.0, 22.5, 25.0, 27.5, 30.0),
                           weights: FlightWeights = FlightWeights(),
                           altitude_m: float = 30.0) -> Schedule:
    """Level-flight designs (heading 0) along the airspeeds, hover (V = 0) included: the
    transition corridor. The along-track position is dropped; altitude and cross-track are
    integrated."""
    mixer, tau = Mixer.from_model(model), _lag_time_constants(model, vehicle)
    w = weights
    kept = tuple(range(1, 12))  # drop the along-track position
    q = _bryson([w.cross_track_m, w.altitude_m] + [w.velocity_mps] * 2
                + [w.vertical_velocity_mps] + [w.attitude_rad] * 3 + [w.rate_radps] * 3
                + [w.integral_m_s] * 2 + [w.actuator_state] * 6)
    r = _bryson([w.throttle, w.throttle_diff] + [w.surface_rad] * 4)
    points, guess = [], None
    for speed in airspeeds_mps:
        if speed <= 0.0:
            trim = trim_hover(model, psi_rad=0.0, altitude_m=altitude_m)
            trim = _as_level(trim)
        else:
            trim = trim_level(model, speed, altitude_m=altitude_m, guess=guess)
        if not trim.converged or trim.saturated:
            raise ValueError(f"flight schedule: no clean level trim at {speed:g} m/s (residual "
                             f"{trim.residual:.3g}, saturated {trim.saturated})")
        # the next guess in level-flight coordinates: tilt_y = pitch above the horizon
        guess = [trim.pitch_from_horizontal_rad, 0.0, float(np.mean(trim.inputs[:model.n_prop])),
                 *mixer.to_virtual(trim.inputs)[[2, 3, 4]]]
        points.append(design_point(model, mixer, trim, tau, psi_rad=0.0, kept=kept,
                                   integrated=(2, 1), q_diag=q, r_diag=r, schedule_value=speed))
    return Schedule("flight", tuple(points), tau)


def _as_level(trim: TrimPoint) -> TrimPoint:
    """A still-air hover trim expressed as the V = 0 end of the level-flight corridor (the
    hover reference attitude is the level one pitched up 90 deg: the same quaternion)."""
    from dataclasses import replace

    return replace(trim, kind="level")
