"""Trim and linearisation of the plant (python-control style: a pure f(x, u), then trim, then
linearise, then design).

The plant model here is the Simulator's own: ``PlantModel.derivative(x, u, wind)`` is one
stage evaluation of its compiled step (:func:`twing_sim.sim.kernel.stage_derivative`: air
data, ISA density, the aero database lookup, ground contact, the rotors' gyroscopic term, the
variation and CG offset, the rigid body), with the servos and the throttle lag at rest
(effective throttle = command clipped to 0..1, deflection = command) and the wind held. Trim
points are airborne (10 m up by default), where the ground does not act.

Inputs ``u`` (n_prop + n_surf): the throttles in the vehicle file's propeller order, then the
surface deflections (rad) in its surface order. Trim solves six equations (the three NED
accelerations and the three angular accelerations = 0) in six unknowns:

* the attitude as two rotations of a reference attitude ``q_ref`` (heading ``psi`` fixed):
  about body Y (``tilt_y``) and then body Z (``tilt_z``);
* the mean throttle ``tm``;
* three surface combinations: symmetric elevon ``es`` (pitch, about body Y), differential
  elevon ``ed`` (starboard - port: moment about body X, the thrust axis) and symmetric rudder
  ``rs`` (moment about body Z). Differential throttle and differential rudder stay 0.

``q_ref`` is "standing on the tail, belly toward ``psi``" for hover (body X up, body Z
horizontal along the heading) and "wings level, nose toward ``psi``" for level flight. A
crosswind hover has the wind normal to the wing (along body Z): the vehicle tilts into it by
``tilt_y``.

Linearisation uses a 12-element error state (no redundant quaternion component):
``[n, e, d, vn, ve, vd, phi_x, phi_y, phi_z, p, q, r]`` with ``phi`` the small body-axis
rotation from the trim attitude, q = q_trim (x) [1, phi/2]; central differences of
``derivative``; the result is a ``control.StateSpace`` with state and input labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from twing_sim.database.lookup import AeroTables
from twing_sim.plant.arrays import kernel_array
from twing_sim.plant.engine import EngineParams
from twing_sim.plant.quaternion import quat_from_axis_angle, quat_multiply, quat_to_matrix
from twing_sim.plant.rigid_body import STATE_SIZE, RigidBodyParams
from twing_sim.sim.kernel import PlantParams, stage_derivative
from twing_sim.sim.simulator import Simulator

__all__ = ["ERROR_STATE_LABELS", "NOMINAL_VARIATION", "PlantModel", "TrimPoint",
           "compose_state", "error_state", "hover_reference_quat", "jacobians",
           "level_reference_quat", "linearize", "trim_hover", "trim_level"]

ERROR_STATE_LABELS = ("n_m", "e_m", "d_m", "vn_mps", "ve_mps", "vd_mps", "phi_x_rad",
                      "phi_y_rad", "phi_z_rad", "p_radps", "q_radps", "r_radps")
_UNKNOWNS = ("tilt_y_rad", "tilt_z_rad", "throttle_mean", "elevon_sym_rad",
             "elevon_diff_rad", "rudder_sym_rad")


def hover_reference_quat(psi_rad: float = 0.0) -> np.ndarray:
    """Standing on the tail (body X up), belly (body Z) toward heading ``psi`` (rad from north):
    a yaw ``psi`` about NED down, then 90 deg about body Y."""
    yaw = quat_from_axis_angle([0.0, 0.0, 1.0], psi_rad)
    return quat_multiply(yaw, quat_from_axis_angle([0.0, 1.0, 0.0], math.pi / 2.0))


def level_reference_quat(psi_rad: float = 0.0) -> np.ndarray:
    """Wings level, nose (body X) horizontal toward heading ``psi``."""
    return quat_from_axis_angle([0.0, 0.0, 1.0], psi_rad)


def _small_rotation(phi: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) of rotation vector(s) ``phi`` (..., 3)."""
    phi = np.asarray(phi, dtype=float)
    angle = np.linalg.norm(phi, axis=-1, keepdims=True)
    half = 0.5 * angle
    s = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), s * phi], axis=-1)


def _rotation_vector(q: np.ndarray) -> np.ndarray:
    """Rotation vector(s) of unit quaternion(s) (w >= 0 hemisphere)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    return np.where(s > 1e-12, v * angle / np.where(s > 1e-12, s, 1.0), 2.0 * v)


NOMINAL_VARIATION = (1.0, 1.0, 0.0, 0.0, 0.0)  # a row of Simulator.variation: none


@dataclass(frozen=True, eq=False)
class PlantModel:
    """The Simulator's dynamics with servos and engines in equilibrium.

    ``derivative(x, u, wind_ned_mps)``: x (N, 13) or (13,) state, u (N, n_u) or (n_u,)
    inputs (throttles 0..1, then deflections rad), wind (3,) or (N, 3) NED m/s; returns
    d(state)/dt shaped like x. ``variation`` (5,): a row of ``Simulator.variation`` (aero
    scale, 1 / mass scale, CG offset body x, y, z m), ``NOMINAL_VARIATION`` for none.
    Build with ``from_simulator`` or ``from_parts``.
    """

    plant: PlantParams  # the Simulator's compiled parameters (``Simulator.kernel_plant``)
    tables: AeroTables
    rigid_body: RigidBodyParams
    engines: EngineParams
    propeller_names: tuple[str, ...]
    surface_names: tuple[str, ...]
    surface_limits_rad: np.ndarray  # (n_surf, 2)
    origin_altitude_m: float = 0.0
    variation: np.ndarray = field(default_factory=lambda: np.array(NOMINAL_VARIATION))
    input_labels: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        labels = tuple(f"throttle_{p.removesuffix('_propeller')}" for p in self.propeller_names) \
            + tuple(f"{s}_rad" for s in self.surface_names)
        object.__setattr__(self, "input_labels", labels)
        var = np.array(self.variation, dtype=np.float64).reshape(5)
        var.flags.writeable = False
        object.__setattr__(self, "variation", var)

    @classmethod
    def from_simulator(cls, sim, *, nominal: bool = True) -> PlantModel:
        """The simulator's model; ``nominal=False`` keeps its vehicle 0's variation (mass and
        aero scales, CG offset: the truth a robustness run flies, rather than what a
        controller assumes)."""
        limits = np.array([[a.min_rad, a.max_rad] for a in sim.vehicle.actuators])
        var = NOMINAL_VARIATION if nominal else sim.variation[0]
        return cls(sim.kernel_plant(), sim.tables, sim.rigid_body, sim.engines,
                   tuple(sim.vehicle.propeller_names), tuple(sim.vehicle.surface_names), limits,
                   sim.origin_altitude_m, var)

    @classmethod
    def from_parts(cls, vehicle, tables: AeroTables,
                   origin_altitude_m: float = 0.0) -> PlantModel:
        """The nominal model of ``vehicle`` on ``tables`` (a Simulator's, built for it)."""
        return cls.from_simulator(Simulator(vehicle, tables, record=False,
                                            origin_altitude_m=origin_altitude_m,
                                            compile_helper=False))

    @property
    def n_prop(self) -> int:
        return len(self.propeller_names)

    @property
    def n_surf(self) -> int:
        return len(self.surface_names)

    def surface_index(self, name: str) -> int:
        return self.surface_names.index(name)

    def derivative(self, x, u, wind_ned_mps=(0.0, 0.0, 0.0)) -> np.ndarray:
        """f(x, u): the Simulator's stage derivative (class docstring for the shapes)."""
        xs = np.asarray(x, dtype=np.float64)
        single = xs.ndim == 1
        x2 = kernel_array(xs.reshape(-1, STATE_SIZE))
        n, n_prop = len(x2), self.n_prop
        u2 = np.broadcast_to(np.asarray(u, dtype=np.float64), (n, n_prop + self.n_surf))
        thr = kernel_array(np.clip(u2[:, :n_prop], 0.0, 1.0))
        defl = kernel_array(u2[:, n_prop:])
        wind = kernel_array(wind_ned_mps, (n, 3))
        var = kernel_array(self.variation, (n, 5))
        out = stage_derivative(self.plant, x2, wind, thr, defl, var)[0]
        return out[0] if single else out


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition (SI). ``state`` (13,) and ``inputs`` (n_u,) are the plant's;
    ``residual`` the largest remaining acceleration (m/s^2 or rad/s^2 after scaling)."""

    kind: str  # "hover" or "level"
    airspeed_mps: float
    wind_ned_mps: np.ndarray
    state: np.ndarray
    inputs: np.ndarray
    input_labels: tuple[str, ...]
    tilt_y_rad: float
    tilt_z_rad: float
    pitch_from_horizontal_rad: float
    tilt_into_wind_rad: float  # body X from vertical, toward the wind's source (+)
    residual: float
    converged: bool
    saturated: tuple[str, ...]

    @property
    def quat_body_to_ned_wxyz(self) -> np.ndarray:
        return self.state[6:10]

    def to_json(self) -> dict:
        return {"kind": self.kind, "airspeed_mps": self.airspeed_mps,
                "wind_ned_mps": [float(v) for v in self.wind_ned_mps],
                "controls": {k: float(v) for k, v in zip(self.input_labels, self.inputs,
                                                          strict=True)},
                "quat_body_to_ned_wxyz": [float(v) for v in self.state[6:10]],
                "velocity_ned_mps": [float(v) for v in self.state[3:6]],
                "tilt_y_deg": math.degrees(self.tilt_y_rad),
                "tilt_z_deg": math.degrees(self.tilt_z_rad),
                "pitch_from_horizontal_deg": math.degrees(self.pitch_from_horizontal_rad),
                "tilt_into_wind_deg": math.degrees(self.tilt_into_wind_rad),
                "residual": self.residual, "converged": self.converged,
                "saturated": list(self.saturated)}


def _surface_pairs(model: PlantModel) -> tuple[tuple[int, int], tuple[int, int]]:
    names = model.surface_names
    ep, es = names.index("elevon_port"), names.index("elevon_starboard")
    rp, rs = names.index("rudder_port"), names.index("rudder_starboard")
    return (ep, es), (rp, rs)


def inputs_from_combinations(model: PlantModel, throttle_mean, throttle_diff, elevon_sym,
                             elevon_diff, rudder_sym, rudder_diff) -> np.ndarray:
    """Per-actuator inputs (..., n_u) from the symmetric / differential combinations
    (differential = starboard - port; each side gets +- half of it)."""
    (ep, es), (rp, rs) = _surface_pairs(model)
    tm = np.asarray(throttle_mean, dtype=float)
    shape = np.broadcast_shapes(*(np.shape(a) for a in (throttle_mean, throttle_diff, elevon_sym,
                                                        elevon_diff, rudder_sym, rudder_diff)))
    u = np.zeros(shape + (model.n_prop + model.n_surf,))
    port = np.array(["port" in p for p in model.propeller_names])
    u[..., :model.n_prop] = tm[..., None] + np.where(port, -0.5, 0.5) * np.asarray(
        throttle_diff, dtype=float)[..., None]
    o = model.n_prop
    for (ip, isb), sym, diff in (((ep, es), elevon_sym, elevon_diff),
                                 ((rp, rs), rudder_sym, rudder_diff)):
        u[..., o + ip] = np.asarray(sym) - 0.5 * np.asarray(diff)
        u[..., o + isb] = np.asarray(sym) + 0.5 * np.asarray(diff)
    return u


def _attitude(q_ref: np.ndarray, tilt_y, tilt_z) -> np.ndarray:
    qy = quat_from_axis_angle([0.0, 1.0, 0.0], tilt_y)
    qz = quat_from_axis_angle([0.0, 0.0, 1.0], tilt_z)
    return quat_multiply(quat_multiply(q_ref, qy), qz)


def _one_call(rows):
    """A map-like ``workers`` for ``least_squares``: ``workers(fun, points)`` returns what
    ``map(fun, points)`` would, from one ``rows`` call on all the points stacked (``rows``
    maps (m, n) unknowns to (m, k) residuals as ``fun`` maps (n,) to (k,)). scipy evaluates
    a finite-difference Jacobian's n points through it: one batched plant evaluation where
    there were n (the same per-row arithmetic, so the same numbers bit for bit)."""
    def workers(fun, points):
        return list(rows(np.array(list(points), dtype=np.float64)))
    return workers


def _solve(model: PlantModel, kind: str, q_ref, velocity_ned, wind_ned, altitude_m, guess,
           airspeed) -> TrimPoint:
    velocity_ned = np.asarray(velocity_ned, dtype=float)
    wind_ned = np.asarray(wind_ned, dtype=float)
    lim = model.surface_limits_rad
    (ep, es), (rp, rs) = _surface_pairs(model)
    e_lim = float(min(lim[ep, 1], lim[es, 1], -lim[ep, 0], -lim[es, 0]))
    r_lim = float(min(lim[rp, 1], lim[rs, 1], -lim[rp, 0], -lim[rs, 0]))
    lower = np.array([-1.5, -1.0, 0.0, -e_lim, -e_lim, -r_lim])
    upper = np.array([1.5, 1.0, 1.0, e_lim, e_lim, r_lim])
    g = float(model.rigid_body.gravity_ned_mps2[2])
    # angular accelerations weighted to m/s^2 by a 0.5 m arm so both kinds count alike
    weights = np.array([1.0, 1.0, 1.0, 0.5, 0.5, 0.5]) / g

    def build(zs):
        """States (m, 13) and inputs (m, n_u) of the unknowns' rows ``zs`` (m, 6)."""
        x = np.zeros((len(zs), STATE_SIZE))
        x[:, 2] = -altitude_m
        x[:, 3:6] = velocity_ned
        x[:, 6:10] = _attitude(q_ref, zs[:, 0], zs[:, 1])
        u = inputs_from_combinations(model, zs[:, 2], 0.0, zs[:, 3], zs[:, 4], zs[:, 5], 0.0)
        return x, u

    def residuals(zs):
        """The weighted residual rows (m, 6) of the unknowns' rows ``zs`` (m, 6): one
        ``derivative`` call for all of them."""
        x, u = build(zs)
        d = model.derivative(x, u, wind_ned)
        return np.concatenate([d[:, 3:6], d[:, 10:13]], axis=1) * weights

    z0 = np.clip(np.asarray(guess, dtype=float), lower + 1e-9, upper - 1e-9)
    sol = least_squares(lambda z: residuals(z[None])[0], z0, bounds=(lower, upper),
                        x_scale=[0.1, 0.1, 0.1, 0.05, 0.05, 0.05], xtol=1e-12, ftol=1e-12,
                        gtol=1e-12, diff_step=1e-6, workers=_one_call(residuals))
    x, u = (a[0] for a in build(sol.x[None]))
    res = float(np.max(np.abs(sol.fun)) * g)
    sat = tuple(_UNKNOWNS[k] for k in range(2, 6)
                if min(sol.x[k] - lower[k], upper[k] - sol.x[k]) < 1e-6)
    body_x_ned = quat_to_matrix(x[6:10])[:, 0]
    pitch = math.asin(float(np.clip(-body_x_ned[2], -1.0, 1.0)))
    w_h = float(np.hypot(wind_ned[0], wind_ned[1]))
    lean = 0.0 if w_h < 1e-9 else float(-body_x_ned[:2] @ wind_ned[:2]) / w_h
    tilt = math.atan2(lean, float(-body_x_ned[2]))
    return TrimPoint(kind, float(airspeed), wind_ned.copy(), x, u, model.input_labels,
                     float(sol.x[0]), float(sol.x[1]), pitch, tilt, res, res < 1e-3, sat)


def trim_hover(model: PlantModel, wind_ned_mps=(0.0, 0.0, 0.0), *, psi_rad: float | None = None,
               altitude_m: float = 10.0, guess=None) -> TrimPoint:
    """Hover at rest over the ground in a steady wind. The belly faces ``psi`` (default: into
    the wind, so a crosswind is normal to the wing; north in still air); the vehicle tilts into
    the wind: ``tilt_into_wind_rad`` of the trim point (``tilt_y`` < 0 leans body X toward the
    source of a wind on the belly)."""
    wind = np.asarray(wind_ned_mps, dtype=float)
    if psi_rad is None:
        psi_rad = math.atan2(-wind[1], -wind[0]) if np.hypot(wind[0], wind[1]) > 1e-9 else 0.0
    q_ref, speed = hover_reference_quat(psi_rad), float(np.linalg.norm(wind))
    if guess is not None:
        return _solve(model, "hover", q_ref, np.zeros(3), wind, altitude_m, guess, speed)
    # continuation in the wind speed (<= 1.5 m/s a step) from still air: the solution path
    # stays on the into-the-wind side of alpha = 90 deg, where the table is continuous
    z = np.array([0.0, 0.0, 0.55, 0.0, 0.0, 0.0])
    steps = max(1, math.ceil(speed / 1.5))
    for k in range(1, steps + 1):
        point = _solve(model, "hover", q_ref, np.zeros(3), wind * k / steps, altitude_m, z,
                       speed * k / steps)
        z = np.array([point.tilt_y_rad, point.tilt_z_rad, _mean_throttle(model, point.inputs),
                      *_surface_combinations(model, point.inputs)])
        if k < steps:  # lean a little further into the next wind step
            z[0] -= 0.02
    return point


def _mean_throttle(model: PlantModel, u: np.ndarray) -> float:
    return float(np.mean(u[:model.n_prop]))


def _surface_combinations(model: PlantModel, u: np.ndarray) -> tuple[float, float, float]:
    """(elevon_sym, elevon_diff, rudder_sym) of per-actuator inputs u."""
    (ep, es), (rp, rs) = _surface_pairs(model)
    d = u[model.n_prop:]
    return 0.5 * (d[ep] + d[es]), d[es] - d[ep], 0.5 * (d[rp] + d[rs])


def trim_level(model: PlantModel, airspeed_mps: float, *, psi_rad: float = 0.0,
               wind_ned_mps=(0.0, 0.0, 0.0), altitude_m: float = 10.0, guess=None) -> TrimPoint:
    """Level flight at ``airspeed_mps`` toward ``psi`` (zero flight-path angle, wings level):
    solved for the pitch (``tilt_y``, from horizontal), throttle and elevons."""
    wind = np.asarray(wind_ned_mps, dtype=float)
    v = np.array([math.cos(psi_rad), math.sin(psi_rad), 0.0]) * airspeed_mps + wind
    if guess is None:
        guess = [0.1, 0.0, 0.4, 0.0, 0.0, 0.0]
    return _solve(model, "level", level_reference_quat(psi_rad), v, wind, altitude_m, guess,
                  airspeed_mps)


def error_state(x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """12-element error of state(s) x (..., 13) from x_ref (13,) or (..., 13)."""
    x = np.asarray(x, dtype=float)
    xr = np.broadcast_to(np.asarray(x_ref, dtype=float), x.shape)
    q_err = quat_multiply(_conj(xr[..., 6:10]), x[..., 6:10])
    return np.concatenate([x[..., 0:6] - xr[..., 0:6], _rotation_vector(q_err),
                           x[..., 10:13] - xr[..., 10:13]], axis=-1)


def compose_state(x_ref: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Inverse of ``error_state``: the 13-element state(s) at error ``dx`` (..., 12)."""
    dx = np.asarray(dx, dtype=float)
    xr = np.broadcast_to(np.asarray(x_ref, dtype=float), dx.shape[:-1] + (13,))
    q = quat_multiply(xr[..., 6:10], _small_rotation(dx[..., 6:9]))
    return np.concatenate([xr[..., 0:6] + dx[..., 0:6], q, xr[..., 10:13] + dx[..., 9:12]],
                          axis=-1)


def _conj(q):
    return np.asarray(q) * np.array([1.0, -1.0, -1.0, -1.0])


def _error_derivative(x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """d(error state)/dt at x from d(state)/dt: the rotation vector rate is the body rate
    (to first order about the reference), the rest maps directly."""
    return np.concatenate([xdot[..., 0:6], x[..., 10:13], xdot[..., 10:13]], axis=-1)


def linearize(model: PlantModel, trim: TrimPoint, *, step_x: float = 1e-4,
              step_u: float = 1e-4):
    """Jacobians of the error-state dynamics at ``trim`` by central differences
    (``jacobians``); returns a ``control.StateSpace`` (A 12x12, B 12 x n_u, C = I, D = 0) with
    labelled states and inputs."""
    import control

    a, b = jacobians(model, trim, step_x=step_x, step_u=step_u)
    nx, nu = a.shape[0], b.shape[1]
    return control.ss(a, b, np.eye(nx), np.zeros((nx, nu)), states=list(ERROR_STATE_LABELS),
                      inputs=list(model.input_labels), outputs=list(ERROR_STATE_LABELS))


def jacobians(model: PlantModel, trim: TrimPoint, *, step_x: float = 1e-4,
              step_u: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """(A (12, 12), B (12, n_u)): the error-state dynamics' Jacobians at ``trim`` by central
    differences of ``derivative`` (steps ``step_x`` in the error state, ``step_u`` in the
    inputs), as ``linearize`` returns them without building a ``control.StateSpace``
    (python-control's import is ~1 s)."""
    nx, nu = 12, model.n_prop + model.n_surf
    x0, u0 = trim.state, trim.inputs
    dxs = np.concatenate([np.eye(nx) * step_x, -np.eye(nx) * step_x])
    xs = compose_state(x0, dxs)
    f_x = _error_derivative(xs, model.derivative(xs, u0, trim.wind_ned_mps))
    a = (f_x[:nx] - f_x[nx:]).T / (2.0 * step_x)
    dus = np.concatenate([np.eye(nu) * step_u, -np.eye(nu) * step_u])
    us = u0 + dus
    xrep = np.broadcast_to(x0, (2 * nu, 13))
    f_u = _error_derivative(xrep, model.derivative(xrep, us, trim.wind_ned_mps))
    b = (f_u[:nu] - f_u[nu:]).T / (2.0 * step_u)
    # the attitude-error kinematics: d(phi)/dt = omega - omega_ref - omega_ref x phi; with
    # omega_ref = 0 in trim it is exactly the rate error (rows 6..8 = identity on p, q, r)
    return a, b
