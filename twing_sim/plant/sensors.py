"""Sensors: accelerometer, gyro, magnetometer, barometer, pitot airspeed and GPS.

Truth models (body FRD, earth NED, SI; R rotates body vectors into NED):

* accelerometer: specific force f = R^T (a - g) + alpha x l + omega x (omega x l), g = (0, 0,
  9.80665) NED, a the CG's inertial acceleration, l the IMU's lever arm from the CG (default 0:
  IMU at the CG). At rest on the tail (body X up) it reads (+9.81, 0, 0) m/s^2;
* gyro: omega (body, rad/s); IMU axes are the body axes;
* magnetometer: R^T B_ned in tesla (the bridge converts: 1 gauss = 1e-4 T). B_ned is a constant
  field: by default F = 48 uT, inclination 63.5 deg (down), declination 3.0 deg (east),
  approximately the WMM field at the default home (PX4 SITL's, 47.397742 N 8.545594 E, 488 m);
  pass the WMM value for another home (``magnetic_field_ned_T``);
* barometer: ISA 1976 static pressure (Pa) at the geometric altitude home_alt - z_ned, and the
  ISA temperature (K, noise-free); no static-port position error or prop-wash;
* airspeed: differential pressure 0.5 rho u |u| (Pa, signed: negative for reverse flow), u the
  body-X component of the relative air velocity R^T (v - wind) at the CG, rho ISA. The pitot
  lies along body X, so a tail-sitter's reads the *axial* component: in hover the climb or
  descent speed, not the crosswind;
* GPS: NED position and velocity of the CG plus errors: position a stationary first-order
  Gauss-Markov error (horizontal_std_m on N, E, vertical_std_m on D, correlation time
  position_correlation_time_s) plus position_white_std_m white noise; velocity white noise
  velocity_std_mps. A receiver's error wanders slowly: white metre-level noise per fix would
  read as metres-per-second jumps to an EKF (PX4 then reports "GPS Horizontal Pos Drift too
  high"). Position to latitude, longitude (rad) and altitude
  AMSL (m) about the home point, WGS-84 local tangent (flat earth, good to a few km): lat =
  lat0 + n / (R_N + h0), lon = lon0 + e / ((R_E + h0) cos lat0), alt = h0 - d, with R_N, R_E
  the meridian and prime-vertical radii at lat0.

Errors per sensor component: y = truth + b_c + b_gm + sigma_w n, each update.

* white noise sigma_w: noise density x sqrt(update rate: rate_hz, or 1/dt if that is lower)
  (IMU, magnetometer), or the configured standard deviation (barometer, airspeed, GPS);
* b_c: turn-on bias, constant per run, N(0, bias_sigma^2) drawn at reset (IMU, magnetometer,
  airspeed);
* b_gm: first-order Gauss-Markov, exact at the update interval dt_u: b' = phi b + q n,
  phi = exp(-dt_u / tau), q = s sqrt(1 - phi^2) (variance s^2, autocorrelation
  exp(-|t| / tau)). IMU and magnetometer: the bias instability driven by the random-walk
  density w, s = w sqrt(tau / 2) (a random walk for t << tau), from 0 at reset. Barometer:
  s = bias_sigma; GPS position: s = horizontal / vertical std; both drawn from the stationary
  distribution at reset.

Timing: a sensor updates at step k (k = 0 at reset) when floor(k rate dt) increases (every
step if rate >= 1/dt: a rate that does not divide the step rate is kept on average), held in
between. Latency: round(latency_s / dt) whole steps through a ring buffer of pending samples;
an update becomes the output that many steps later, ``fresh`` set in that step. Until its first
update arrives a sensor holds the noise-free, biased reading of the state at reset.

Random numbers: per vehicle one child stream per sensor, named ``"sensors.<name>"``
(:mod:`twing_sim.plant.random_streams`); a reset reads one row of normals per sensor (turn-on bias,
initial Gauss-Markov bias), an update one row (white noise, bias drive), so a batch equals
single runs bit for bit and changing one sensor never changes another's noise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.plant.atmosphere import G0_MPS2, geopotential_altitude_point, isa_point
from twing_sim.plant.ground import rotation_body_to_ned
from twing_sim.plant.random_streams import (
    NormalBlocks,
    SeedLike,
    stream_generator,
    vehicle_seed_sequences,
)
from twing_sim.vehicle.sensor_spec import SensorConfig

__all__ = ["DEFAULT_HOME", "DEFAULT_MAGNETIC_FIELD_NED_T", "SENSOR_NAMES", "SensorParams",
           "SensorReadings", "SensorState", "SensorTruth", "Sensors",
           "magnetic_field_ned", "sensors_reset_kernel", "sensors_step_kernel"]

SENSOR_NAMES = ("accelerometer", "gyro", "magnetometer", "barometer", "airspeed", "gps")
_DIM = np.array([3, 3, 3, 1, 1, 6], dtype=np.int64)  # error-space components
_HAS_GM = np.array([True, True, True, True, False, True])
_OUT = np.array([0, 3, 6, 9, 11, 12, 18], dtype=np.int64)  # reading layout (offsets)
DEFAULT_HOME = (47.397742, 8.545594, 488.0)  # lat deg, lon deg, alt m (PX4 SITL default)
WGS84_A_M, WGS84_E2 = 6378137.0, 6.69437999014e-3


def magnetic_field_ned(intensity_T: float, inclination_deg: float,
                       declination_deg: float) -> tuple[float, float, float]:
    """Earth field (T, NED) from total intensity, inclination (+ down) and declination (+ east)."""
    inc, dec = math.radians(inclination_deg), math.radians(declination_deg)
    h = intensity_T * math.cos(inc)
    return h * math.cos(dec), h * math.sin(dec), intensity_T * math.sin(inc)


DEFAULT_MAGNETIC_FIELD_NED_T = magnetic_field_ned(48.0e-6, 63.5, 3.0)


class SensorTruth(NamedTuple):
    """Kernel record: the truth of N vehicles, C-contiguous float arrays (N, 3) (quaternion
    (N, 4))."""

    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    accel_ned_mps2: np.ndarray
    quat_body_to_ned_wxyz: np.ndarray
    omega_body_radps: np.ndarray
    angular_accel_body_radps2: np.ndarray
    wind_ned_mps: np.ndarray


class SensorState(NamedTuple):
    """Kernel record: the mutable state of N vehicles' sensors (see :class:`Sensors`)."""

    step: np.ndarray
    b_const: np.ndarray
    b_gm: np.ndarray
    q_val: np.ndarray
    q_arrival: np.ndarray
    q_head: np.ndarray
    q_count: np.ndarray
    held: np.ndarray
    fresh: np.ndarray


class SensorReadings(NamedTuple):
    """Held sensor outputs of N vehicles; ``fresh`` (N, 6) in ``SENSOR_NAMES`` order."""

    accel_body_mps2: np.ndarray
    gyro_body_radps: np.ndarray
    mag_body_T: np.ndarray
    pressure_Pa: np.ndarray
    temperature_K: np.ndarray
    diff_pressure_Pa: np.ndarray
    gps_lat_rad: np.ndarray
    gps_lon_rad: np.ndarray
    gps_alt_m: np.ndarray
    gps_velocity_ned_mps: np.ndarray
    fresh: np.ndarray

    @classmethod
    def from_held(cls, held: np.ndarray, fresh: np.ndarray) -> SensorReadings:
        h = held.copy()  # columns: _OUT offsets (accel, gyro, mag, p + T, dp, GPS lla + vel)
        return cls(h[:, 0:3], h[:, 3:6], h[:, 6:9], h[:, 9], h[:, 10], h[:, 11], h[:, 12],
                   h[:, 13], h[:, 14], h[:, 15:18], fresh.copy())


class SensorParams(NamedTuple):
    """Sensor models for a fixed step ``dt_s``; per-sensor arrays in ``SENSOR_NAMES`` order:
    ``ratio`` (6,) = rate x dt (capped at 1), ``latency_steps`` (6,) int64, ``white_std``,
    Gauss-Markov ``gm_phi``, ``gm_drive_std``, ``gm_init_std`` (6, 6) per component and
    turn-on ``const_std`` (6,); IMU lever arm from the CG (3,) m body; earth field (3,) T
    NED; home (lat rad, lon rad, alt m AMSL) and ``gps_scale`` (1 / (R_N + h0),
    1 / ((R_E + h0) cos lat0)) rad/m. Immutable; a NamedTuple so that the compiled kernels
    take it as their model record."""

    dt_s: float
    ratio: np.ndarray
    latency_steps: np.ndarray
    white_std: np.ndarray
    gm_phi: np.ndarray
    gm_drive_std: np.ndarray
    gm_init_std: np.ndarray
    const_std: np.ndarray
    imu_lever_m: np.ndarray
    magnetic_field_ned_T: np.ndarray
    home: np.ndarray
    gps_scale: np.ndarray

    @classmethod
    def from_config(cls, config: SensorConfig, dt_s: float, *,
                    imu_lever_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                    magnetic_field_ned_T: tuple[float, float, float] = (
                        DEFAULT_MAGNETIC_FIELD_NED_T),
                    home_lat_deg: float = DEFAULT_HOME[0], home_lon_deg: float = DEFAULT_HOME[1],
                    home_alt_m: float = DEFAULT_HOME[2]) -> SensorParams:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"sensors: dt_s = {dt_s!r} must be > 0")
        if not (abs(home_lat_deg) <= 89.0 and abs(home_lon_deg) <= 180.0
                and -5000.0 <= home_alt_m <= 20000.0):
            raise ValueError(f"sensors: home ({home_lat_deg!r}, {home_lon_deg!r}, {home_alt_m!r})"
                             " outside |lat| <= 89, |lon| <= 180 deg, -5 .. 20 km")
        c, cfgs = config, [getattr(config, name) for name in SENSOR_NAMES]
        rate = np.array([x.rate_hz for x in cfgs], dtype=float)
        ratio = np.minimum(rate * dt_s, 1.0)
        dt_u = dt_s / ratio
        white = np.zeros((6, 6))
        acc, gyr, mag, gps = c.accelerometer, c.gyro, c.magnetometer, c.gps
        density = [acc.noise_density_mps2_per_rtHz, gyr.noise_density_radps_per_rtHz,
                   mag.noise_density_T_per_rtHz]
        white[:3, :3] = np.array(density)[:, None] / np.sqrt(dt_u[:3, None])
        white[3:5, 0] = c.barometer.noise_std_Pa, c.airspeed.noise_std_Pa
        white[5] = [gps.position_white_std_m] * 3 + [gps.velocity_std_mps] * 3
        tau = np.array([acc.bias_correlation_time_s, gyr.bias_correlation_time_s,
                        mag.bias_correlation_time_s, c.barometer.bias_correlation_time_s,
                        1.0, gps.position_correlation_time_s])
        walk = [acc.bias_random_walk_mps3_per_rtHz, gyr.bias_random_walk_radps2_per_rtHz,
                mag.bias_random_walk_T_per_rts]
        gps_pos = [gps.horizontal_std_m] * 2 + [gps.vertical_std_m] + [0.0] * 3
        stationary = np.zeros((6, 6))
        stationary[:3, :3] = np.array([w * math.sqrt(t / 2.0)
                                       for w, t in zip(walk, tau, strict=False)])[:, None]
        stationary[3, 0], stationary[5] = c.barometer.bias_sigma_Pa, gps_pos
        if np.any(rate <= 0) or np.any(tau <= 0) or any(x.latency_s < 0 for x in cfgs):
            raise ValueError(f"sensors: rates {rate.tolist()} Hz and correlation times "
                             f"{tau.tolist()} s must be > 0, latencies >= 0")
        phi = np.repeat(np.exp(-dt_u / tau)[:, None], 6, axis=1)
        drive = stationary * np.sqrt(-np.expm1(-2.0 * dt_u / tau))[:, None]
        init = np.zeros((6, 6))  # IMU, magnetometer from 0; barometer, GPS stationary
        init[3], init[5] = stationary[3], stationary[5]
        const = np.array([acc.bias_sigma_mps2, gyr.bias_sigma_radps, mag.bias_sigma_T, 0.0,
                          c.airspeed.bias_sigma_Pa, 0.0])
        latency = np.rint(np.array([x.latency_s for x in cfgs]) / dt_s).astype(np.int64)
        lat0 = math.radians(home_lat_deg)
        den = 1.0 - WGS84_E2 * math.sin(lat0) ** 2
        r_n = WGS84_A_M * (1.0 - WGS84_E2) / den ** 1.5 + home_alt_m
        r_e = WGS84_A_M / math.sqrt(den) + home_alt_m
        home = np.array([lat0, math.radians(home_lon_deg), home_alt_m])
        return cls(float(dt_s), ratio, latency, white, phi, drive, init, const,
                   np.asarray(imu_lever_m, dtype=float),
                   np.asarray(magnetic_field_ned_T, dtype=float), home,
                   np.array([1.0 / r_n, 1.0 / (r_e * math.cos(lat0))]))

    @classmethod
    def from_vehicle(cls, vehicle, dt_s: float, *,
                     imu_position_m: tuple[float, float, float] | None = None,
                     **kwargs) -> SensorParams:
        """The vehicle's sensors; IMU at ``imu_position_m`` (as the file's positions; CG)."""
        cg = np.asarray(vehicle.mass.cg_m, dtype=float)
        pos = cg if imu_position_m is None else np.asarray(imu_position_m, dtype=float)
        return cls.from_config(vehicle.sensors, dt_s, imu_lever_m=tuple(pos - cg), **kwargs)


@numba.njit(**JIT)
def _truth(s: int, i: int, truth: SensorTruth, model: SensorParams, r: np.ndarray,
           e: np.ndarray) -> float:
    """Error-space truth of sensor ``s`` for vehicle ``i`` (``r``: its body-to-NED rotation)
    into e; returns the temperature."""
    pos, vel, acc = truth.position_ned_m, truth.velocity_ned_mps, truth.accel_ned_mps2
    omega, alpha = truth.omega_body_radps, truth.angular_accel_body_radps2
    wind = truth.wind_ned_mps
    lever, mag, alt0 = model.imu_lever_m, model.magnetic_field_ned_T, model.home[2]
    if s == 0 or s == 2:
        if s == 0:
            v0, v1, v2 = acc[i, 0], acc[i, 1], acc[i, 2] - G0_MPS2
        else:
            v0, v1, v2 = mag[0], mag[1], mag[2]
        for c in range(3):
            e[c] = r[0, c] * v0 + r[1, c] * v1 + r[2, c] * v2
        if s == 0:
            w, a, lv = omega[i], alpha[i], lever
            cx = w[1] * lv[2] - w[2] * lv[1]  # omega x l, then alpha x l + omega x (omega x l)
            cy = w[2] * lv[0] - w[0] * lv[2]
            cz = w[0] * lv[1] - w[1] * lv[0]
            e[0] += a[1] * lv[2] - a[2] * lv[1] + w[1] * cz - w[2] * cy
            e[1] += a[2] * lv[0] - a[0] * lv[2] + w[2] * cx - w[0] * cz
            e[2] += a[0] * lv[1] - a[1] * lv[0] + w[0] * cy - w[1] * cx
        return 0.0
    if s == 1 or s == 5:  # gyro: omega; GPS: position, velocity
        for c in range(3):
            e[c] = omega[i, c] if s == 1 else pos[i, c]
            e[3 + c] = vel[i, c]
        return 0.0
    t, p, rho, _ = isa_point(geopotential_altitude_point(alt0 - pos[i, 2]))
    if s == 3:
        e[0] = p
    else:
        u = (r[0, 0] * (vel[i, 0] - wind[i, 0]) + r[1, 0] * (vel[i, 1] - wind[i, 1])
             + r[2, 0] * (vel[i, 2] - wind[i, 2]))
        e[0] = 0.5 * rho * u * abs(u)
    return t


@numba.njit(**JIT)
def _emit(s: int, e: np.ndarray, temp: float, home: np.ndarray, scale: np.ndarray,
          out: np.ndarray) -> None:
    """Convert the measured error-space values e of sensor s into its reading fields (out[0:])."""
    o = 0
    if s == 5:
        out[o] = home[0] + e[0] * scale[0]
        out[o + 1] = home[1] + e[1] * scale[1]
        out[o + 2] = home[2] - e[2]
        for c in range(3, 6):
            out[o + c] = e[c]
        return
    for c in range(_DIM[s]):
        out[o + c] = e[c]
    if s == 3:
        out[o + 1] = temp


@numba.njit(**JIT)
def sensors_reset_kernel(mask, truth: SensorTruth, model: SensorParams, state: SensorState,
                         noise, cursor) -> int:
    """Reset the vehicles in ``mask``: step counter 0, turn-on and initial Gauss-Markov biases
    (one row of ``noise`` per sensor), no pending (delayed) samples, the held reading set to
    the noise-free biased reading of the given state; returns the largest cursor."""
    pos, quat = truth.position_ned_m, truth.quat_body_to_ned_wxyz
    const_std, gm_init_std = model.const_std, model.gm_init_std
    home, scale = model.home, model.gps_scale
    step, b_const, b_gm, q_count = state.step, state.b_const, state.b_gm, state.q_count
    held, fresh = state.held, state.fresh
    r = np.empty((3, 3))
    e = np.empty(6)
    worst = 0
    for i in range(pos.shape[0]):
        if mask[i]:
            step[i] = 0
            rotation_body_to_ned(quat[i], r)
            for s in range(6):
                row = noise[i, s, cursor[i, s]]
                cursor[i, s] += 1
                d = _DIM[s]
                temp = _truth(s, i, truth, model, r, e)
                for c in range(d):
                    b_const[i, s, c] = const_std[s] * row[c]
                    b_gm[i, s, c] = gm_init_std[s, c] * row[d + c] if _HAS_GM[s] else 0.0
                    e[c] += b_const[i, s, c] + b_gm[i, s, c]
                _emit(s, e, temp, home, scale, held[i, _OUT[s]:])
                fresh[i, s] = False
                q_count[i, s] = 0
        for s in range(6):
            worst = max(worst, cursor[i, s])
    return worst


@numba.njit(**JIT)
def sensors_step_kernel(truth: SensorTruth, model: SensorParams, state: SensorState, noise,
                        cursor) -> int:
    """Sample the sensors of N vehicles at their current state (truth arrays (N, 3), quat
    (N, 4)), update the held readings (N, 18) and ``fresh`` (N, 6), advance ``step`` (N,).
    A sample waits ``latency_steps`` in a per-sensor ring of pending samples (``q_val``
    (N, 6, C, 6), ``q_arrival`` (N, 6, C), ``q_head``, ``q_count`` (N, 6); C bounds the
    samples in flight). Reads at most one row of ``noise`` per sensor and vehicle; returns the
    largest cursor."""
    pos, quat = truth.position_ned_m, truth.quat_body_to_ned_wxyz
    ratio, latency_steps, white_std = model.ratio, model.latency_steps, model.white_std
    gm_phi, gm_drive_std = model.gm_phi, model.gm_drive_std
    home, scale = model.home, model.gps_scale
    step, b_const, b_gm, q_val = state.step, state.b_const, state.b_gm, state.q_val
    q_arrival, q_head, q_count = state.q_arrival, state.q_head, state.q_count
    held, fresh = state.held, state.fresh
    r = np.empty((3, 3))
    e = np.empty(6)
    cap = q_arrival.shape[2]
    worst = 0
    for i in range(pos.shape[0]):
        k = step[i]
        rotated = False
        for s in range(6):
            fresh[i, s] = False
            if k == 0 or math.floor(k * ratio[s] + 1e-9) > math.floor((k - 1) * ratio[s] + 1e-9):
                if not rotated:
                    rotation_body_to_ned(quat[i], r)
                    rotated = True
                row = noise[i, s, cursor[i, s]]
                cursor[i, s] += 1
                d = _DIM[s]
                temp = _truth(s, i, truth, model, r, e)
                for c in range(d):
                    e[c] += b_const[i, s, c] + b_gm[i, s, c] + white_std[s, c] * row[c]
                    if _HAS_GM[s]:
                        b_gm[i, s, c] = (gm_phi[s, c] * b_gm[i, s, c]
                                         + gm_drive_std[s, c] * row[d + c])
                slot = (q_head[i, s] + q_count[i, s]) % cap
                _emit(s, e, temp, home, scale, q_val[i, s, slot])
                q_arrival[i, s, slot] = k + latency_steps[s]
                q_count[i, s] += 1
            if q_count[i, s] > 0 and q_arrival[i, s, q_head[i, s]] <= k:
                src = q_val[i, s, q_head[i, s]]
                for c in range(_OUT[s + 1] - _OUT[s]):
                    held[i, _OUT[s] + c] = src[c]
                fresh[i, s] = True
                q_head[i, s] = (q_head[i, s] + 1) % cap
                q_count[i, s] -= 1
            worst = max(worst, cursor[i, s])
        step[i] = k + 1
    return worst


class Sensors:
    """Stateful sensors of ``batch`` vehicles. Call :meth:`reset` with the initial state, then
    :meth:`step` once per simulation step with the current state (the reading of step k uses
    the state at step k). Inputs: ``position_ned_m``, ``velocity_ned_mps``, ``accel_ned_mps2``
    (CG inertial acceleration), ``quat_body_to_ned_wxyz``, ``omega_body_radps``, optionally
    ``angular_accel_body_radps2`` and ``wind_ned_mps`` (default 0), each (N, ...) or one
    vehicle's, broadcast. Returns :class:`SensorReadings` (leading axis N)."""

    def __init__(self, params: SensorParams, batch: int = 1, seed: SeedLike = None,
                 rows: int = 128) -> None:
        self.params, self.batch = params, int(batch)
        n = self.batch
        self.blocks = NormalBlocks(self._generators(seed, n), 2 * _DIM * _HAS_GM
                                   + _DIM * ~_HAS_GM, rows)
        self.step_index = np.zeros(n, dtype=np.int64)
        self.b_const = np.zeros((n, 6, 6))
        self.b_gm = np.zeros((n, 6, 6))
        cap = int(np.max(np.floor(params.latency_steps * params.ratio + 1e-9))) + 2
        self.q_val = np.zeros((n, 6, cap, 6))
        self.q_arrival = np.zeros((n, 6, cap), dtype=np.int64)
        self.q_head = np.zeros((n, 6), dtype=np.int64)
        self.q_count = np.zeros((n, 6), dtype=np.int64)
        self.held = np.zeros((n, 18))
        self.fresh = np.zeros((n, 6), dtype=np.bool_)
        self._state = SensorState(self.step_index, self.b_const, self.b_gm, self.q_val,
                                  self.q_arrival, self.q_head, self.q_count, self.held,
                                  self.fresh)

    @staticmethod
    def _generators(seed: SeedLike, n: int) -> list[list[np.random.Generator]]:
        return [[stream_generator(ss, "sensors." + name) for name in SENSOR_NAMES]
                for ss in vehicle_seed_sequences(seed, n)]

    def _truth(self, *truth) -> SensorTruth:
        n, out = self.batch, []
        for a, width in zip(truth, (3, 3, 3, 4, 3, 3, 3), strict=True):
            a = np.asarray(0.0 if a is None else a, dtype=float)
            if not (a.shape == (n, width) and a.flags.c_contiguous):
                a = a.reshape(1, width) if n == 1 and a.shape == (width,) else \
                    np.ascontiguousarray(np.broadcast_to(a, (n, width)))
            out.append(a)
        return SensorTruth(*out)

    def reset(self, position_ned_m, velocity_ned_mps, accel_ned_mps2, quat_body_to_ned_wxyz,
              omega_body_radps, angular_accel_body_radps2=None, wind_ned_mps=None, *,
              mask=None, seed: SeedLike = None) -> SensorReadings:
        """Reset all vehicles (or ``mask``); ``seed`` (one per reset vehicle) restarts their
        streams. Returns the held readings (fresh False)."""
        b = self.blocks
        mask = np.ones(self.batch, dtype=bool) if mask is None else np.asarray(mask, bool)
        if seed is not None:
            idx = np.flatnonzero(mask)
            for i, gens in zip(idx, self._generators(seed, len(idx)), strict=True):
                b.reseed(int(i), gens)
        worst = sensors_reset_kernel(
            mask, self._truth(position_ned_m, velocity_ned_mps, accel_ned_mps2,
                              quat_body_to_ned_wxyz, omega_body_radps,
                              angular_accel_body_radps2, wind_ned_mps),
            self.params, self._state, b.buffer, b.cursor)
        if worst >= b.rows - 2:
            b.refill()
        return SensorReadings.from_held(self.held, self.fresh)

    def step(self, position_ned_m, velocity_ned_mps, accel_ned_mps2, quat_body_to_ned_wxyz,
             omega_body_radps, angular_accel_body_radps2=None,
             wind_ned_mps=None) -> SensorReadings:
        b = self.blocks
        worst = sensors_step_kernel(
            self._truth(position_ned_m, velocity_ned_mps, accel_ned_mps2,
                        quat_body_to_ned_wxyz, omega_body_radps, angular_accel_body_radps2,
                        wind_ned_mps),
            self.params, self._state, b.buffer, b.cursor)
        if worst >= b.rows - 2:
            b.refill()
        return SensorReadings.from_held(self.held, self.fresh)
