"""The plant simulator: vehicle(s) stepped at a fixed dt by one compiled kernel, batched.

``Simulator.from_vehicle("twing", batch=None, dt=0.004, seed=None, database=None)`` builds
the plant of one vehicle (``batch=None``: arrays without a batch axis) or of ``batch``
vehicles (every array gains a leading axis N); ``reset()`` puts them standing on their tails
at rest, ``step(commands)`` / ``run(n, commands)`` advance them and return the ``State``.

Per step of ``dt`` s, with the commands held constant (zero-order hold), for every vehicle:

1. wind (steady + 1 - cos gusts + Dryden turbulence, :mod:`twing_sim.wind`) evaluated at the
   step's start (t, position, velocity) and held over the step; the turbulence advances one
   row of its pre-drawn normals (stream ``"wind.turbulence"``, one per vehicle);
2. servos (``actuators.actuator_step``) and engine throttle lag (``engine.throttle_lag_step``)
   advance to the end of the step; their new values are held over the step;
3. RK4 (``rigid_body``), four stage evaluations each of: aero loads from the database lookup
   at the stage's air-relative velocity R^T (v_ned - wind) in body axes, the stage's body rates,
   the mean and differential (starboard - port) effective throttle, the deflections and the
   ISA density ratio at the stage's altitude; ground contact of the feet; rotor angular
   momentum (gyroscopic term) from the looked-up rpm; gravity (in the rigid-body derivative).
   The quaternion is renormalised after the step.

All of it, for all vehicles and many steps, is one ``numba.njit`` function (``_run_kernel``)
that loops over the vehicles inside; N = 1 takes the same path, so a batch seeded
[s0 .. sN-1] equals N single runs seeded s0 .. sN-1 bit for bit. ``State.rpm`` is the rpm of
the last stage lookup (end of the step); the rotor spin-up reaction moment is not applied yet.

Ground contact and step size: the regularised-friction ground model is stable with RK4 up to
dt ~ 1.3 ms at its default slip speed (``twing_sim.ground``); at the default dt = 4 ms feet in
contact chatter (bounded). Pass ``dt=0.001`` for ground work or ``ground_slip_speed_mps`` >=
15 dt m/s.

Failure: a non-finite state stops ``step``/``run`` with :class:`SimulationDiverged`, naming
the step (counted from the last reset, 1 = the first), the vehicle and the quantity; the state
stays at the last finite step.

Sensors (``sensors=True`` or a ``SensorParams``): after every step the vehicle's sensors
(:mod:`twing_sim.sensors`; streams ``"sensors.<name>"`` of each vehicle's seed, so a batch
equals single runs bit for bit) sample the state at the step's end; ``sensors()`` returns the
held readings. The accelerometer's CG acceleration is the step's mean, (v_end - v_start) / dt:
exactly the RK4-weighted average of (aero + ground + gravity) / m over the step (what a
delta-velocity IMU integrates), so at rest it reads R^T (0 - g) = (+9.81, 0, 0) body on the tail;
the angular acceleration is (omega_end - omega_start) / dt likewise. The reset reading takes the
initial state as unaccelerated. Baro and GPS altitude use ``origin_altitude_m`` as the home
altitude (the plant's ISA density does too), GPS latitude/longitude the sensors' default home.

Log: an in-memory flight log (``record=True``, the default): ``log()`` returns a dict of
numpy arrays, one row per step (leading axes (steps, N), or (steps,) without a batch).
Saving to Parquet is not implemented yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np

from twing_sim.actuators import ActuatorParams, actuator_step
from twing_sim.aero_tables import (
    PARALLEL_MIN_BATCH,
    AeroTables,
    _flight_condition_one,
    lookup_kernel_into,
)
from twing_sim.atmosphere import geopotential_altitude_point, isa_point
from twing_sim.engine import EngineParams, rotor_momentum_body, throttle_lag_step
from twing_sim.environment import vehicle_seed_sequences
from twing_sim.ground import GroundParams, ground_contact_kernel
from twing_sim.rigid_body import (
    I_QUAT,
    STATE_SIZE,
    RigidBodyParams,
    derivatives,
    normalize_quaternions,
    rk4_combine,
    rk4_stage,
)
from twing_sim.sensors import SensorParams, SensorReadings, Sensors
from twing_sim.wind import Wind, WindParams, wind_kernel

__all__ = ["Commands", "SimulationDiverged", "Simulator", "State"]

QUANTITIES = tuple([f"position_ned_m[{k}]" for k in range(3)]
                   + [f"velocity_ned_mps[{k}]" for k in range(3)]
                   + [f"quat_body_to_ned_wxyz[{k}]" for k in range(4)]
                   + [f"omega_body_radps[{k}]" for k in range(3)])
UPRIGHT_QUAT = np.array([math.cos(math.pi / 4.0), 0.0, math.sin(math.pi / 4.0), 0.0])


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Commands:
    """Commands held over a step: ``throttle`` (n_prop,) in 0..1 (0 = idle) and
    ``surfaces_rad`` (n_surf,) in the vehicle file's order, or with a leading batch axis; a
    scalar broadcasts (the defaults: engines idle, surfaces neutral)."""

    throttle: np.ndarray = field(default_factory=lambda: _frozen(0.0))
    surfaces_rad: np.ndarray = field(default_factory=lambda: _frozen(0.0))

    def __post_init__(self) -> None:
        for name in ("throttle", "surfaces_rad"):
            a = _frozen(getattr(self, name))
            if not np.all(np.isfinite(a)):
                raise ValueError(f"Commands.{name}: expected finite values, got {a.tolist()!r}")
            object.__setattr__(self, name, a)


@dataclass(frozen=True)
class State:
    """Plant state (DESIGN.md "State and commands"); with a batch every field gains a leading
    axis N (``t_s`` then is (N,))."""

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


# --------------------------------------------------------------------------- kernel
@nb.njit(cache=True)
def _stage_loads(xs, wind, th, td, defl, origin_alt, rho0_inv, tables, ground, mom_per, var,
                 rb, scr, oot, k):
    """Loads at the stage state ``xs`` and its derivative into ``k`` (all vehicles).
    ``var`` (N, 5): per vehicle (aero scale, 1 / mass scale, CG offset body x, y, z m), see
    ``Simulator.set_variation``."""
    (V, al, be, p, q, r, ratio, pos, vel, quat, om, fa, ma, fg, mg, feet_f, ft, mt, h, rpm_s,
     pow_s) = scr
    feet, gk, gc, gmu, gz, vslip = ground
    for i in range(xs.shape[0]):
        qw, qx, qy, qz = xs[i, 6], xs[i, 7], xs[i, 8], xs[i, 9]
        ax, ay, az = xs[i, 3] - wind[i, 0], xs[i, 4] - wind[i, 1], xs[i, 5] - wind[i, 2]
        # body = R^T (v - wind)
        u = (1.0 - 2.0 * (qy * qy + qz * qz)) * ax + 2.0 * (qx * qy + qw * qz) * ay \
            + 2.0 * (qx * qz - qw * qy) * az
        v = 2.0 * (qx * qy - qw * qz) * ax + (1.0 - 2.0 * (qx * qx + qz * qz)) * ay \
            + 2.0 * (qy * qz + qw * qx) * az
        w = 2.0 * (qx * qz + qw * qy) * ax + 2.0 * (qy * qz - qw * qx) * ay \
            + (1.0 - 2.0 * (qx * qx + qy * qy)) * az
        V[i], al[i], be[i] = _flight_condition_one(u, v, w)
        p[i], q[i], r[i] = xs[i, 10], xs[i, 11], xs[i, 12]
        ratio[i] = isa_point(geopotential_altitude_point(origin_alt - xs[i, 2]))[2] * rho0_inv
        for j in range(3):
            pos[i, j] = xs[i, j]
            vel[i, j] = xs[i, 3 + j]
            om[i, j] = xs[i, 10 + j]
        for j in range(4):
            quat[i, j] = xs[i, 6 + j]
    lookup_kernel_into(tables, V, al, be, th, p, q, r, defl, td, ratio, oot, fa, ma, rpm_s,
                       pow_s)
    ground_contact_kernel(pos, vel, quat, om, feet, gk, gc, gmu, gz, vslip, fg, mg, feet_f)
    rotor_momentum_body(rpm_s, mom_per, h)
    for i in range(xs.shape[0]):
        a, s_inv, dx, dy, dz = var[i, 0], var[i, 1], var[i, 2], var[i, 3], var[i, 4]
        fx, fy, fz = a * fa[i, 0], a * fa[i, 1], a * fa[i, 2]
        # about the shifted CG: M - d x F; mass scale s: external loads and h over s
        ft[i, 0] = (fx + fg[i, 0]) * s_inv
        ft[i, 1] = (fy + fg[i, 1]) * s_inv
        ft[i, 2] = (fz + fg[i, 2]) * s_inv
        mt[i, 0] = (a * ma[i, 0] - (dy * fz - dz * fy) + mg[i, 0]) * s_inv
        mt[i, 1] = (a * ma[i, 1] - (dz * fx - dx * fz) + mg[i, 1]) * s_inv
        mt[i, 2] = (a * ma[i, 2] - (dx * fy - dy * fx) + mg[i, 2]) * s_inv
        for j in range(3):
            h[i, j] *= s_inv
    derivatives(xs, ft, mt, h, rb, k)


@nb.njit(cache=True)
def _run_kernel(n_steps, step0, t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault, rb, eng,
                mom_per, var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground, wind_p,
                wind_s, logs):
    """Advance all vehicles ``n_steps`` steps (see the module docstring). Returns
    (steps done, bad vehicle, bad state column); (n_steps, -1, -1) when all stayed finite."""
    n, n_prop = x.shape[0], thr.shape[1]
    n_feet = ground[0].shape[0]
    steady, g_start, g_dur, g_hold, g_peak, w20, v_floor, h_floor, gz_wind = wind_p
    wz, noise, cursor, turb = wind_s
    log_t, log_x, log_rpm, log_defl, log_thr, log_ct, log_cs, log_f, log_m, log_w, log_oot = logs
    recording = log_t.shape[0] > 0
    k1, k2, k3, k4 = (np.empty((n, STATE_SIZE)), np.empty((n, STATE_SIZE)),
                      np.empty((n, STATE_SIZE)), np.empty((n, STATE_SIZE)))
    xs, xn = np.empty((n, STATE_SIZE)), np.empty((n, STATE_SIZE))
    scr = (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
           np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)),
           np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
           np.empty((n, n_feet, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
           rpm, np.empty((n, n_prop)))
    fa, ma = scr[11], scr[12]
    th, td = np.empty(n), np.empty(n)
    tv, pos0, vel0 = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    wind = np.empty((n, 3))
    oot_before = np.empty(n, np.int64)
    half = 0.5 * dt
    for s in range(n_steps):
        t_start = t0 + (step0 + s) * dt
        for i in range(n):
            tv[i] = t_start
            oot_before[i] = oot[i]
            for j in range(3):
                pos0[i, j] = x[i, j]
                vel0[i, j] = x[i, 3 + j]
        wind_kernel(tv, pos0, vel0, dt, gz_wind, steady, g_start, g_dur, g_hold, g_peak, w20,
                    v_floor, h_floor, wz, noise, cursor, wind, turb)
        actuator_step(defl, cmd_s, dt, fault, act, defl)
        throttle_lag_step(thr, cmd_t, dt, eng, thr)
        for i in range(n):
            a = b = 0.0
            for j in range(n_prop):
                a += w_mean[j] * thr[i, j]
                b += w_diff[j] * thr[i, j]
            th[i], td[i] = a, b
        _stage_loads(x, wind, th, td, defl, origin_alt, rho0_inv, tables, ground, mom_per, var,
                     rb, scr, oot, k1)
        if recording:
            for i in range(n):
                for j in range(3):
                    log_f[s, i, j] = fa[i, j]
                    log_m[s, i, j] = ma[i, j]
        rk4_stage(x, k1, half, xs)
        _stage_loads(xs, wind, th, td, defl, origin_alt, rho0_inv, tables, ground, mom_per,
                     var, rb, scr, oot, k2)
        rk4_stage(x, k2, half, xs)
        _stage_loads(xs, wind, th, td, defl, origin_alt, rho0_inv, tables, ground, mom_per,
                     var, rb, scr, oot, k3)
        rk4_stage(x, k3, dt, xs)
        _stage_loads(xs, wind, th, td, defl, origin_alt, rho0_inv, tables, ground, mom_per,
                     var, rb, scr, oot, k4)
        rk4_combine(x, k1, k2, k3, k4, dt, xn)
        normalize_quaternions(xn, I_QUAT)
        for i in range(n):
            for j in range(STATE_SIZE):
                if not math.isfinite(xn[i, j]):
                    return s, i, j
        x[:, :] = xn
        if recording:
            for i in range(n):
                log_t[s, i] = t_start + dt
                log_oot[s, i] = oot[i] - oot_before[i]
                for j in range(STATE_SIZE):
                    log_x[s, i, j] = x[i, j]
                for j in range(n_prop):
                    log_rpm[s, i, j] = rpm[i, j]
                    log_thr[s, i, j] = thr[i, j]
                    log_ct[s, i, j] = cmd_t[i, j]
                for j in range(defl.shape[1]):
                    log_defl[s, i, j] = defl[i, j]
                    log_cs[s, i, j] = cmd_s[i, j]
                for j in range(3):
                    log_w[s, i, j] = wind[i, j]
    return n_steps, -1, -1


@nb.njit(cache=True, parallel=True)
def _run_parallel(n_chunks, n_steps, step0, t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault,
                  rb, eng, mom_per, var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground,
                  wind_p, wind_s, logs, result):
    """``_run_kernel`` on ``n_chunks`` contiguous groups of vehicles in parallel (the same
    per-vehicle arithmetic, so the same results bit for bit); ``result`` (n_chunks, 3) gets
    each group's (steps done, bad vehicle, bad column)."""
    n = x.shape[0]
    steady, g_start, g_dur, g_hold, g_peak, w20, v_floor, h_floor, gz_wind = wind_p
    wz, noise, cursor, turb = wind_s
    l0, l1, l2, l3, l4, l5, l6, l7, l8, l9, l10 = logs
    for c in nb.prange(n_chunks):
        a, b = c * n // n_chunks, (c + 1) * n // n_chunks
        wp = (steady[a:b], g_start[a:b], g_dur[a:b], g_hold[a:b], g_peak[a:b], w20[a:b],
              v_floor, h_floor, gz_wind)
        ws = (wz[a:b], noise[a:b], cursor[a:b], turb[a:b])
        lg = (l0[:, a:b], l1[:, a:b], l2[:, a:b], l3[:, a:b], l4[:, a:b], l5[:, a:b],
              l6[:, a:b], l7[:, a:b], l8[:, a:b], l9[:, a:b], l10[:, a:b])
        steps, i, j = _run_kernel(n_steps, step0, t0, dt, x[a:b], thr[a:b], defl[a:b],
                                  rpm[a:b], oot[a:b], cmd_t[a:b], cmd_s[a:b], fault[a:b], rb,
                                  eng, mom_per, var[a:b], act, tables, w_mean, w_diff, rho0_inv,
                                  origin_alt, ground, wp, ws, lg)
        result[c, 0] = steps
        result[c, 1] = i + a if i >= 0 else -1
        result[c, 2] = j


# --------------------------------------------------------------------------- Python class
_LOG_KEYS = ("t_s", "state", "rpm", "surface_deflection_rad", "throttle_effective",
             "cmd_throttle", "cmd_surfaces_rad", "aero_force_body_N", "aero_moment_body_Nm",
             "wind_ned_mps", "out_of_table")


class Simulator:
    """N vehicles (``batch``; None = one, without a batch axis) stepped at ``dt`` s.

    ``parallel`` (default: from ``PARALLEL_MIN_BATCH`` vehicles on) splits the batch over the
    numba threads (same results bit for bit). If a vehicle diverges in a parallel run, the
    other groups of vehicles may have gone further: the simulator must be reset.

    Variation (domain randomisation, per vehicle, :meth:`set_variation`): ``mass_scale``
    (mass and inertia together), ``aero_scale`` (the looked-up aero-propulsive loads),
    ``cg_offset_m`` (body FRD, m). The defaults leave the arithmetic bit for bit unchanged.
    Front ends that step every few microseconds use :meth:`step_arrays` / :attr:`state_array`.
    """

    def __init__(self, vehicle, tables: AeroTables, *, batch: int | None = None,
                 dt: float = 0.004, seed=None, wind: WindParams | None = None,
                 record: bool = True, origin_altitude_m: float = 0.0,
                 ground_slip_speed_mps: float = 0.02,
                 throttle_time_constant_s: float | None = None,
                 parallel: bool | None = None, mass_scale=1.0, aero_scale=1.0,
                 cg_offset_m=(0.0, 0.0, 0.0),
                 sensors: bool | SensorParams = False) -> None:
        if batch is not None and (isinstance(batch, bool) or int(batch) != batch or batch < 1):
            raise ValueError(f"batch = {batch!r}: must be None or an int >= 1")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt = {dt!r}: must be > 0 s")
        if tables.controls != vehicle.surface_names \
                or tables.propellers != vehicle.propeller_names:
            raise ValueError(f"aero database controls {tables.controls} / propellers "
                             f"{tables.propellers} do not match vehicle {vehicle.name!r} "
                             f"({vehicle.surface_names} / {vehicle.propeller_names})")
        self.vehicle, self.tables = vehicle, tables
        self.single = batch is None
        self.n = 1 if batch is None else int(batch)
        self.dt, self.record = float(dt), bool(record)
        self.origin_altitude_m = float(origin_altitude_m)
        self.rigid_body = RigidBodyParams.from_vehicle(vehicle)
        self.engines = (EngineParams.from_vehicle(vehicle) if throttle_time_constant_s is None
                        else EngineParams.from_vehicle(vehicle, throttle_time_constant_s))
        self.actuators = ActuatorParams.from_vehicle(vehicle)
        self.ground = GroundParams.from_vehicle(vehicle, slip_speed_mps=ground_slip_speed_mps)
        self.n_prop, self.n_surf = self.engines.n_engines, self.actuators.n_surfaces
        self.seeds = vehicle_seed_sequences(seed, self.n)
        wp = WindParams.from_config(batch=1) if wind is None else wind
        if wp.batch == 1 and self.n > 1:
            wp = WindParams.stack([wp] * self.n)
        if wp.batch != self.n:
            raise ValueError(f"wind: batch {wp.batch} for a simulator of {self.n} vehicles")
        rows = int(min(4096, max(256, 2 ** 18 // self.n)))
        self.wind = Wind(wp, self.dt, seed=self.seeds, ground_z_ned_m=self.ground.ground_z_ned_m,
                         rows=rows)
        self.parallel = self.n >= PARALLEL_MIN_BATCH if parallel is None else bool(parallel)
        self.actuator_fault = np.zeros((self.n, self.n_surf), dtype=np.int64)
        self.variation = np.zeros((self.n, 5))
        self.set_variation(mass_scale=mass_scale, aero_scale=aero_scale, cg_offset_m=cg_offset_m)
        self._fast: tuple | None = None
        self._sensors = self._make_sensors(sensors)
        self._first_reset = True
        self.reset()

    @classmethod
    def from_vehicle(cls, name_or_vehicle="twing", batch: int | None = None, dt: float = 0.004,
                     seed=None, database: str | Path | None = None, **options) -> Simulator:
        """From a vehicle name, path or ``Vehicle``; ``database``: an aero database path
        (default: the cached medium-grid database, built if missing). ``options``: see
        ``Simulator`` (wind, record, origin_altitude_m, ground_slip_speed_mps, ...)."""
        from twing_sim import aero_cache
        from twing_sim.vehicle import load_vehicle

        vehicle = name_or_vehicle if hasattr(name_or_vehicle, "contact_points") \
            else load_vehicle(name_or_vehicle)
        if database is None:
            database = aero_cache.load_or_build(vehicle, grid="medium")
        return cls(vehicle, AeroTables.load(database), batch=batch, dt=dt, seed=seed,
                   **options)

    # ----------------------------------------------------------------- state
    def standing_state(self) -> np.ndarray:
        """(13,) state standing on the tail at rest (body X up), feet at the static
        deflection m g / sum(k)."""
        g = self.ground
        feet_up = -g.foot_position_body_m[:, 0]  # upright: NED z of a foot = z_cg - x_body
        deflection = self.rigid_body.mass_kg * self.rigid_body.gravity_ned_mps2[2] \
            / float(np.sum(g.stiffness_Npm))
        x = np.zeros(STATE_SIZE)
        x[2] = g.ground_z_ned_m - float(np.max(feet_up)) + deflection
        x[I_QUAT:I_QUAT + 4] = UPRIGHT_QUAT
        return x

    def reset(self, initial_state: State | None = None, throttle=None) -> State:
        """Back to t = 0: ``initial_state`` (a State, broadcast over the batch) or standing on
        the tail at rest; the engines' effective throttle at ``throttle`` ((n_prop,) or
        (N, n_prop), default 0: idle; e.g. the trim throttle for a start in trimmed flight),
        the turbulence redrawn, logs cleared."""
        n = self.n
        self._x = np.empty((n, STATE_SIZE))
        self._defl = np.zeros((n, self.n_surf))
        self.t0 = 0.0
        if initial_state is None:
            self._x[:] = self.standing_state()
        else:
            s = initial_state
            self.t0 = float(np.ravel(s.t_s)[0])
            for sl, a, w in ((slice(0, 3), s.position_ned_m, 3), (slice(3, 6),
                             s.velocity_ned_mps, 3), (slice(6, 10), s.quat_body_to_ned_wxyz, 4),
                             (slice(10, 13), s.omega_body_radps, 3)):
                self._x[:, sl] = np.broadcast_to(np.asarray(a, dtype=float), (n, w))
            self._defl[:] = np.broadcast_to(np.asarray(s.surface_deflection_rad, dtype=float),
                                            (n, self.n_surf))
            if not np.all(np.isfinite(self._x)):
                raise ValueError("reset: initial_state must be finite")
            normalize_quaternions(self._x, I_QUAT)
        self._thr = np.zeros((n, self.n_prop))
        if throttle is not None:
            th = np.asarray(throttle, dtype=float)
            if not (np.all(np.isfinite(th)) and np.all((th >= 0.0) & (th <= 1.0))):
                raise ValueError(f"reset: throttle must lie in 0..1, got {th.tolist()!r}")
            self._thr[:] = np.broadcast_to(th, (n, self.n_prop))
        self._oot = np.zeros(n, dtype=np.int64)
        self.steps = 0
        self._broken = False
        if not self._first_reset:
            self.wind.reset()
        self._first_reset = False
        self._rpm = np.ascontiguousarray(self._initial_rpm())
        self._log: list[tuple] = []
        if self._sensors is not None:
            x = self._x
            self._readings = self._sensors.reset(x[:, 0:3], x[:, 3:6], 0.0, x[:, 6:10],
                                                 x[:, 10:13])
        return self.state()

    # ----------------------------------------------------------------- sensors
    def _make_sensors(self, sensors: bool | SensorParams) -> Sensors | None:
        self.sensor_params: SensorParams | None = None
        if sensors is False or sensors is None:
            return None
        if sensors is True:
            sensors = SensorParams.from_vehicle(self.vehicle, self.dt,
                                                home_alt_m=self.origin_altitude_m)
        if not isinstance(sensors, SensorParams) or sensors.dt_s != self.dt:
            raise ValueError(f"sensors = {sensors!r}: expected True, False or a SensorParams "
                             f"made for dt = {self.dt} s")
        self.sensor_params = sensors
        return Sensors(sensors, batch=self.n, seed=self.seeds)

    def _update_sensors(self, x_before: np.ndarray, logs: tuple, steps: int) -> None:
        """Step the sensors through ``steps`` rows of a kernel's ``logs`` (state after each
        step, wind held over it); ``x_before`` is the state before the first of them."""
        log_x, log_w = logs[1], logs[9]
        prev = x_before
        for s in range(steps):
            x = log_x[s]
            acc = (x[:, 3:6] - prev[:, 3:6]) / self.dt
            alpha = (x[:, 10:13] - prev[:, 10:13]) / self.dt
            self._readings = self._sensors.step(x[:, 0:3], x[:, 3:6], acc, x[:, 6:10],
                                                x[:, 10:13], alpha, log_w[s])
            prev = x

    def sensors(self) -> SensorReadings:
        """The held sensor readings after the last step (or the reset), ``fresh`` set for the
        sensors that updated in it; without a batch the fields lose their leading axis.
        Needs ``sensors=True``."""
        if self._sensors is None:
            raise RuntimeError("sensors(): build the Simulator with sensors=True")
        r = self._readings
        return SensorReadings(*(a[0] for a in r)) if self.single else r

    def _initial_rpm(self) -> np.ndarray:
        x = self._x
        from twing_sim.quaternion import quat_to_matrix

        vb = np.einsum("nji,nj->ni", quat_to_matrix(x[:, 6:10]), x[:, 3:6])
        return self.tables.forces(vb, x[:, 10:13], self._thr, self._defl).rpm

    def state(self) -> State:
        x = self._x.copy()
        t = self.t0 + self.steps * self.dt
        parts = (x[:, 0:3], x[:, 3:6], x[:, 6:10], x[:, 10:13], self._rpm.copy(),
                 self._defl.copy())
        if self.single:
            return State(t, *(p[0] for p in parts))
        return State(np.full(self.n, t), *parts)

    # ----------------------------------------------------------------- stepping
    def _commands(self, commands: Commands | None) -> tuple[np.ndarray, np.ndarray]:
        c = Commands() if commands is None else commands
        out = []
        for a, w, name in ((c.throttle, self.n_prop, "throttle"),
                           (c.surfaces_rad, self.n_surf, "surfaces_rad")):
            if a.ndim > 2 or (a.ndim >= 1 and a.shape[-1] not in (1, w)) \
                    or (a.ndim == 2 and a.shape[0] not in (1, self.n)):
                raise ValueError(f"Commands.{name}: shape {a.shape}, expected ({w},) or "
                                 f"({self.n}, {w})")
            rows = a.reshape((-1, a.shape[-1]) if a.ndim else (1, 1))
            out.append(np.array(np.broadcast_to(rows, (self.n, w)), order="C"))
        return out[0], out[1]

    def step(self, commands: Commands | None = None) -> State:
        """One step with ``commands`` (default: idle, neutral)."""
        return self.run(1, commands)

    def run(self, n: int, commands: Commands | None = None) -> State:
        """``n`` steps with the same ``commands``; returns the final state."""
        n = int(n)
        if self._broken:
            raise RuntimeError("a parallel run diverged: reset() the simulator first")
        if n < 0:
            raise ValueError(f"run: n = {n!r} must be >= 0")
        cmd_t, cmd_s = self._commands(commands)
        blocks = self.wind.blocks
        wp, gp = self.wind.params, self.ground
        ground = (gp.foot_position_body_m, gp.stiffness_Npm, gp.damping_Nspm,
                  gp.friction_coefficient, gp.ground_z_ned_m, gp.slip_speed_mps)
        wind_p = (wp.steady_ned_mps, wp.gust_start_s, wp.gust_duration_s, wp.gust_hold_s,
                  wp.gust_peak_ned_mps, wp.w20_mps, wp.airspeed_floor_mps, wp.altitude_floor_m,
                  self.wind.ground_z_ned_m)
        done = 0
        while done < n:
            k = min(n - done, blocks.rows - 1 - int(blocks.cursor.max()))
            logs = self._log_arrays(k if self.record or self._sensors is not None else 0)
            x_before = self._x.copy() if self._sensors is not None else None
            wind_s = (self.wind.state, blocks.buffer, blocks.cursor,
                      self.wind.turbulence_ned_mps)
            args = (k, self.steps, self.t0, self.dt, self._x, self._thr, self._defl,
                    self._rpm, self._oot, cmd_t, cmd_s, self.actuator_fault,
                    self.rigid_body.kernel_args(), self.engines.kernel_args(),
                    self.engines.rotor_momentum_per_radps, self.variation,
                    self.actuators.kernel_args(),
                    self.tables.kernel_tables, self.tables._w_mean, self.tables._w_diff,
                    1.0 / self.tables.density_kgpm3, self.origin_altitude_m, ground, wind_p,
                    wind_s, logs)
            if self.parallel:
                chunks = min(self.n, 4 * nb.get_num_threads())
                result = np.zeros((chunks, 3), dtype=np.int64)
                _run_parallel(chunks, *args, result)
                bad = np.flatnonzero(result[:, 1] >= 0)
                if len(bad):
                    self._broken = True
                    c = bad[np.argmin(result[bad, 0])]
                    steps, bad_i, bad_j = (int(v) for v in result[c])
                else:
                    steps, bad_i, bad_j = k, -1, -1
            else:
                steps, bad_i, bad_j = (int(v) for v in _run_kernel(*args))
            if self._sensors is not None:
                self._update_sensors(x_before, logs, steps)
            done += self._account(steps, bad_i, bad_j, logs)
            if int(blocks.cursor.max()) >= blocks.rows // 2:
                blocks.refill()
        return self.state()

    def _account(self, steps: int, bad_i: int, bad_j: int, logs: tuple) -> int:
        """After a kernel call: keep its log rows, count its steps, raise on divergence."""
        if self.record and steps:
            self._log.append(tuple(a[:steps] for a in logs))
        self.steps += steps
        if bad_i >= 0:
            raise SimulationDiverged(self.steps + 1, int(bad_i), QUANTITIES[bad_j],
                                     self.t0 + (self.steps + 1) * self.dt)
        return steps

    # ----------------------------------------------------------------- log
    def _log_arrays(self, k: int) -> tuple:
        n, p, s = self.n, self.n_prop, self.n_surf
        return (np.empty((k, n)), np.empty((k, n, STATE_SIZE)), np.empty((k, n, p)),
                np.empty((k, n, s)), np.empty((k, n, p)), np.empty((k, n, p)),
                np.empty((k, n, s)), np.empty((k, n, 3)), np.empty((k, n, 3)),
                np.empty((k, n, 3)), np.empty((k, n), dtype=np.int64))

    def log(self, start: int = 0) -> dict[str, np.ndarray]:
        """The flight log since the last reset: one row per step (t_s at the step's end,
        state after it, aero loads at its start, wind held over it, out-of-table lookups
        in it (0..4)). Leading axes (steps, N), or (steps,) without a batch. ``start``: only
        the rows from that one on (0-based), at a cost of the rows returned, not of the
        whole log (a live recorder polls the new rows)."""
        chunks, rows = [], self.steps if self.record else 0
        for chunk in reversed(self._log):
            if rows <= start:
                break
            rows -= len(chunk[0])
            chunks.append(chunk if rows >= start else tuple(a[start - rows:] for a in chunk))
        chunks = chunks[::-1] or [self._log_arrays(0)]
        out = {key: np.concatenate([c[j] for c in chunks]) for j, key in enumerate(_LOG_KEYS)}
        if self.single:
            out = {key: a[:, 0] for key, a in out.items()}
        return out

    def save_log(self, path):
        """Write the flight log to ``path`` as Parquet (columns in ``twing_sim.flight_log``)."""
        from twing_sim.flight_log import save_log  # noqa: PLC0415 (pyarrow only when saving)

        log = self.log()
        if self.single:
            log = {key: a[:, None] for key, a in log.items()}
        return save_log(log, path, {"vehicle": self.vehicle.name,
                                    "vehicle_hash": self.vehicle.hash, "dt_s": self.dt,
                                    "database": str(self.tables.attrs.get("vehicle_hash", ""))})

    # ----------------------------------------------------------------- fast path (front ends)
    def set_variation(self, *, mass_scale=None, aero_scale=None, cg_offset_m=None,
                      index=None) -> None:
        """Per-vehicle variation of the vehicles ``index`` (default all; scalars or one value
        per indexed vehicle; None keeps the current value). ``mass_scale`` s > 0 multiplies
        mass and inertia (uniform density): applied exactly, as the external loads and rotor
        momentum over s (J dω/dt = M - ω × (J ω + h) is homogeneous in J, M, h). ``aero_scale``
        > 0 multiplies the looked-up aero-propulsive force and moment. ``cg_offset_m`` (3,)
        body m moves the CG: the aero moment becomes M - d × F (the feet and the inertia stay
        as tabulated about the nominal CG)."""
        rows = slice(None) if index is None else np.asarray(index, dtype=np.int64)
        for name, value, col in (("mass_scale", mass_scale, 1), ("aero_scale", aero_scale, 0)):
            if value is None:
                continue
            v = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(v) & (v > 0.0)):
                raise ValueError(f"set_variation: {name} = {v.tolist()!r} must be finite > 0")
            self.variation[rows, col] = 1.0 / v if col == 1 else v
        if cg_offset_m is not None:
            d = np.asarray(cg_offset_m, dtype=float)
            if d.shape[-1:] != (3,) or not np.all(np.isfinite(d)):
                raise ValueError(f"set_variation: cg_offset_m = {d.tolist()!r} must be finite, "
                                 "(3,) or (k, 3) m")
            self.variation[rows, 2:5] = d

    def set_wind_params(self, params: WindParams) -> None:
        """Replace the wind parameters (same batch) from the next step on; the turbulence
        states and streams are kept (``reset_vehicles`` redraws them)."""
        if params.batch != self.n:
            raise ValueError(f"wind: batch {params.batch} for a simulator of {self.n} vehicles")
        self.wind.params = params

    def reset_vehicles(self, index, state_rows: np.ndarray, *, throttle=0.0,
                       deflection_rad=0.0, seed=None) -> None:
        """Restart only the vehicles ``index`` (k,) from ``state_rows`` (k, 13) (quaternion
        renormalised) with effective throttle ``throttle`` and deflections (broadcast to
        (k, n_prop) / (k, n_surf)); their turbulence is redrawn, from restarted streams
        when ``seed`` (k seeds) is given. The clock, the log and the other vehicles go on:
        this is what a vector env's per-episode reset needs."""
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
        rows = np.array(np.broadcast_to(state_rows, (len(idx), STATE_SIZE)), dtype=float)
        if not np.all(np.isfinite(rows)):
            raise ValueError("reset_vehicles: state_rows must be finite")
        normalize_quaternions(rows, I_QUAT)
        self._x[idx] = rows
        self._thr[idx] = np.broadcast_to(throttle, (len(idx), self.n_prop))
        self._defl[idx] = np.broadcast_to(deflection_rad, (len(idx), self.n_surf))
        self._oot[idx] = 0
        mask = np.zeros(self.n, dtype=bool)
        mask[idx] = True
        self.wind.reset(seed=seed, mask=mask)
        rpm = self._initial_rpm()
        self._rpm[idx] = rpm[idx]

    @property
    def state_array(self) -> np.ndarray:
        """(N, 13) read-only view of the live state (position, velocity NED, quaternion
        body→NED wxyz, body rates; ``rigid_body`` column order), updated in place by every
        step: copy it to keep a value."""
        return _read_only(self._x)

    @property
    def throttle_array(self) -> np.ndarray:
        """(N, n_prop) read-only view of the effective (lagged) throttle, live."""
        return _read_only(self._thr)

    @property
    def rpm_array(self) -> np.ndarray:
        """(N, n_prop) read-only view of the rpm of the last lookup, live."""
        return _read_only(self._rpm)

    @property
    def deflection_array(self) -> np.ndarray:
        """(N, n_surf) read-only view of the surface deflections (rad), live."""
        return _read_only(self._defl)

    def _fast_args(self) -> tuple:
        gp, wp = self.ground, self.wind.params
        ground = (gp.foot_position_body_m, gp.stiffness_Npm, gp.damping_Nspm,
                  gp.friction_coefficient, gp.ground_z_ned_m, gp.slip_speed_mps)
        wind_p = (wp.steady_ned_mps, wp.gust_start_s, wp.gust_duration_s, wp.gust_hold_s,
                  wp.gust_peak_ned_mps, wp.w20_mps, wp.airspeed_floor_mps, wp.altitude_floor_m,
                  self.wind.ground_z_ned_m)
        blocks = self.wind.blocks
        wind_s = (self.wind.state, blocks.buffer, blocks.cursor, self.wind.turbulence_ned_mps)
        cmd_t, cmd_s = np.zeros((self.n, self.n_prop)), np.zeros((self.n, self.n_surf))
        tail = (self.t0, self.dt, self._x, self._thr, self._defl, self._rpm, self._oot, cmd_t,
                cmd_s, self.actuator_fault, self.rigid_body.kernel_args(),
                self.engines.kernel_args(), self.engines.rotor_momentum_per_radps,
                self.variation, self.actuators.kernel_args(), self.tables.kernel_tables,
                self.tables._w_mean, self.tables._w_diff, 1.0 / self.tables.density_kgpm3,
                self.origin_altitude_m, ground, wind_p, wind_s)
        chunks = min(self.n, 4 * nb.get_num_threads())
        result, logs = np.zeros((chunks, 3), dtype=np.int64), self._log_arrays(0)
        head, end = ((chunks, 0, 0), (logs, result)) if self.parallel else ((0, 0), (logs,))
        kernel = compiled_entry(_run_parallel if self.parallel else _run_kernel,
                           head + tail + end)
        return self._x, wp, cmd_t, cmd_s, tail, result, logs, kernel

    def step_arrays(self, throttle, surfaces_rad, n_steps: int = 1) -> None:
        """``n_steps`` steps with commands ``throttle`` (N, n_prop) and ``surfaces_rad``
        (N, n_surf) (or anything that broadcasts to them), like ``run`` bit for bit but
        without ``Commands`` validation or a ``State``: read :attr:`state_array`. The kernel
        arguments are cached (rebuilt after ``reset`` or ``set_wind_params``)."""
        fast = self._fast
        if fast is None or fast[0] is not self._x or fast[1] is not self.wind.params:
            fast = self._fast = self._fast_args()
        _, _, cmd_t, cmd_s, tail, result, no_logs, kernel = fast
        if self._broken:
            raise RuntimeError("a parallel run diverged: reset() the simulator first")
        cmd_t[...] = throttle
        cmd_s[...] = surfaces_rad
        blocks = self.wind.blocks
        done = 0
        while done < n_steps:
            cursor = int(blocks.cursor.max())
            if cursor >= blocks.rows // 2:
                blocks.refill()
                cursor = int(blocks.cursor.max())
            k = min(n_steps - done, blocks.rows - 1 - cursor)
            sensing = self._sensors is not None
            logs = self._log_arrays(k) if self.record or sensing else no_logs
            x_before = self._x.copy() if sensing else None
            if self.parallel:
                kernel(len(result), k, self.steps, *tail, logs, result)
                bad = np.flatnonzero(result[:, 1] >= 0)
                if len(bad):
                    self._broken = True
                    steps, bad_i, bad_j = (int(v) for v in result[bad[np.argmin(
                        result[bad, 0])]])
                else:
                    steps, bad_i, bad_j = k, -1, -1
            else:
                steps, bad_i, bad_j = kernel(k, self.steps, *tail, logs)
            if sensing:
                self._update_sensors(x_before, logs, steps)
            done += self._account(steps, bad_i, bad_j, logs)


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry of ``dispatcher`` for the types of ``args`` (compiled first when
    new): calling it skips numba's per-call type dispatch (~8 us for the kernel's nested
    tuples); the caller must keep passing arguments of exactly these types. Falls back to
    the dispatcher itself where numba does not expose the entry."""
    sig = tuple(nb.typeof(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    entry = getattr(dispatcher.overloads.get(sig), "entry_point", None)
    return dispatcher if entry is None else entry


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view
