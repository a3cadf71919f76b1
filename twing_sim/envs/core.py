"""The batched core shared by the single and the vector envs: one ``Simulator`` of N vehicles,
the task (a reference trajectory), the action mapping, observation, reward and termination,
all on (N, ...) arrays; the per-step work is two small compiled kernels around
``Simulator.step_arrays``. The single env is this core with N = 1, so a vector sub-env and a
single env reset with the same seed are the same arithmetic (bit for bit).

Random draws at a sub-env's reset, in this order, from that sub-env's own Generator: initial
offset (position 3, velocity 3, tilt axis 3, tilt angle 1, body rates 3), wind (speed,
direction, turbulence W20), variation (mass scale, aero scale, CG offset 3), and the
turbulence seed (one int): see :meth:`EnvCore.reset_envs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.plant.wind import W20_MPS, WindParams
from twing_sim.sim.simulator import compiled_entry

GRAVITY_MPS2 = 9.80665
ACTION_MODES = ("actuators", "rates")
METRICS = ("position_error_m", "velocity_error_mps", "height_m", "rate_radps")


# --------------------------------------------------------------------------- kernel records
class TaskArgs(NamedTuple):
    """``Task`` for the kernels (s, s, s, s, m/s)."""

    hover_s: float
    accel_s: float
    cruise_s: float
    decel_s: float
    cruise_speed_mps: float


class LimitArgs(NamedTuple):
    """``Limits`` for the kernels (m, m, rad/s, m/s)."""

    min_height_m: float
    max_position_error_m: float
    max_rate_radps: float
    max_speed_error_mps: float


class CommandParams(NamedTuple):
    """What maps actions to commands: ``mode`` (index in ``ACTION_MODES``), surface range
    mid and half width (n_surf,) rad, rate demand ``rate_max`` rad/s per unit action, rate
    loop gain ``k_rate`` 1/s, ``inertia`` (3, 3) kg m^2, ``alloc`` (n_prop + n_surf, 3)."""

    mode: int
    surf_mid: np.ndarray
    surf_half: np.ndarray
    rate_max: float
    k_rate: float
    inertia: np.ndarray
    alloc: np.ndarray


class CommandOut(NamedTuple):
    """The commands written: throttle (N, n_prop), surfaces (N, n_surf) rad."""

    throttle: np.ndarray
    surfaces: np.ndarray


class ObserveParams(NamedTuple):
    """The task, the limits, the ground (NED z, m) and the surfaces' half range (rad)."""

    task: TaskArgs
    limits: LimitArgs
    ground_z: float
    surf_half: np.ndarray


class PlantView(NamedTuple):
    """The sub-envs' live arrays: state x (N, 13), effective throttle (N, n_prop), surface
    deflection (N, n_surf) rad, episode time t_s (N,) and reference origin (N, 3) NED m."""

    x: np.ndarray
    thr: np.ndarray
    defl: np.ndarray
    t_s: np.ndarray
    origin: np.ndarray


class ObserveOut(NamedTuple):
    """Observation (N, 21 + n_prop + n_surf), reward (N,), terminated (N,), metrics (N, 4)."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    metrics: np.ndarray


@dataclass(frozen=True)
class Task:
    """A reference trajectory: hover at ``altitude_m`` above the start point, then (when
    ``cruise_speed_mps`` > 0) accelerate north at a constant rate over ``accel_s`` to the
    cruise speed, hold it for ``cruise_s``, decelerate over ``decel_s`` and hover again.
    ``hover_s`` is the first hover. Times in s from the episode start."""

    name: str
    altitude_m: float = 20.0
    hover_s: float = 0.0
    accel_s: float = 1.0
    cruise_s: float = 0.0
    decel_s: float = 1.0
    cruise_speed_mps: float = 0.0

    def kernel_args(self) -> TaskArgs:
        return TaskArgs(float(self.hover_s), float(self.accel_s), float(self.cruise_s),
                        float(self.decel_s), float(self.cruise_speed_mps))


@dataclass(frozen=True)
class Limits:
    """Termination and observation scales: an episode ends (terminated) when the CG is below
    ``min_height_m`` above the ground (crash), the position error exceeds
    ``max_position_error_m`` or a body rate exceeds ``max_rate_radps`` (tumbling)."""

    min_height_m: float = 1.0
    max_position_error_m: float = 20.0
    max_rate_radps: float = 15.0
    max_speed_error_mps: float = 30.0

    def kernel_args(self) -> LimitArgs:
        return LimitArgs(float(self.min_height_m), float(self.max_position_error_m),
                         float(self.max_rate_radps), float(self.max_speed_error_mps))


@dataclass(frozen=True)
class Randomisation:
    """Ranges drawn uniformly at each reset (low, high). Offsets are symmetric (±value)."""

    position_offset_m: float = 2.0
    velocity_offset_mps: float = 0.5
    tilt_deg: float = 5.0
    rate_offset_radps: float = 0.2
    wind_speed_mps: tuple[float, float] = (0.0, 5.0)
    turbulence_w20_mps: tuple[float, float] = (0.0, W20_MPS["light"])
    mass_scale: tuple[float, float] = (1.0, 1.0)
    aero_scale: tuple[float, float] = (1.0, 1.0)
    cg_offset_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("wind_speed_mps", "turbulence_w20_mps", "mass_scale", "aero_scale"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
                raise ValueError(f"{name} = {getattr(self, name)!r}: need 0 <= low <= high")
            if name in ("mass_scale", "aero_scale") and lo <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r}: low must be > 0")
            object.__setattr__(self, name, (lo, hi))
        for name in ("position_offset_m", "velocity_offset_mps", "tilt_deg",
                     "rate_offset_radps", "cg_offset_m"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} = {v!r}: must be >= 0")


# --------------------------------------------------------------------------- kernels
@nb.njit(**JIT)
def _reference(t, hover_s, accel_s, cruise_s, decel_s, v_c):
    """(north position m, north velocity m/s) of the trapezoidal profile at time t."""
    t1, t2 = hover_s, hover_s + accel_s
    t3, t4 = t2 + cruise_s, t2 + cruise_s + decel_s
    if v_c == 0.0 or t <= t1:
        return 0.0, 0.0
    if t < t2:
        a = v_c / accel_s
        return 0.5 * a * (t - t1) ** 2, a * (t - t1)
    d2 = 0.5 * v_c * accel_s
    if t < t3:
        return d2 + v_c * (t - t2), v_c
    d3 = d2 + v_c * cruise_s
    if t < t4:
        a = v_c / decel_s
        tau = t - t3
        return d3 + v_c * tau - 0.5 * a * tau * tau, v_c - a * tau
    return d3 + 0.5 * v_c * decel_s, 0.0


@nb.njit(**JIT)
def commands_kernel(params, action, x, out):
    """Actions (N, k) in [-1, 1] (clipped) to throttle (N, n_prop) and surfaces (N, n_surf).
    mode 0 (actuators): throttle (a + 1) / 2, surface mid + half a. mode 1 (rates): body rate
    demand rate_max a[0:3], collective (a[3] + 1) / 2; the rate loop asks the moment
    J k_rate (ω_demand - ω) and ``alloc`` (n_prop + n_surf, 3) maps it to actuator
    increments (least squares on the hover control effectiveness). ``params`` a
    ``CommandParams``, x the state (N, 13), ``out`` a ``CommandOut``."""
    mode, surf_mid, surf_half = params.mode, params.surf_mid, params.surf_half
    rate_max, k_rate, inertia, alloc = params.rate_max, params.k_rate, params.inertia, params.alloc
    throttle, surfaces = out.throttle, out.surfaces
    n_prop, n_surf = throttle.shape[1], surfaces.shape[1]
    for i in range(x.shape[0]):
        if mode == 0:
            for j in range(n_prop):
                throttle[i, j] = 0.5 * (min(max(action[i, j], -1.0), 1.0) + 1.0)
            for j in range(n_surf):
                a = min(max(action[i, n_prop + j], -1.0), 1.0)
                surfaces[i, j] = surf_mid[j] + surf_half[j] * a
            continue
        e0 = k_rate * (rate_max * min(max(action[i, 0], -1.0), 1.0) - x[i, 10])
        e1 = k_rate * (rate_max * min(max(action[i, 1], -1.0), 1.0) - x[i, 11])
        e2 = k_rate * (rate_max * min(max(action[i, 2], -1.0), 1.0) - x[i, 12])
        m0 = inertia[0, 0] * e0 + inertia[0, 1] * e1 + inertia[0, 2] * e2
        m1 = inertia[1, 0] * e0 + inertia[1, 1] * e1 + inertia[1, 2] * e2
        m2 = inertia[2, 0] * e0 + inertia[2, 1] * e1 + inertia[2, 2] * e2
        c = 0.5 * (min(max(action[i, 3], -1.0), 1.0) + 1.0)
        for j in range(n_prop + n_surf):
            u = alloc[j, 0] * m0 + alloc[j, 1] * m1 + alloc[j, 2] * m2
            if j < n_prop:
                throttle[i, j] = min(max(c + u, 0.0), 1.0)
            else:
                s = j - n_prop
                surfaces[i, s] = min(max(u, surf_mid[s] - surf_half[s]),
                                     surf_mid[s] + surf_half[s])


@nb.njit(**JIT)
def observe_kernel(plant, params, out):
    """Observation (N, 21 + n_prop + n_surf), reward (N,), terminated (N,) and metrics
    (N, 4): position error
    norm m, velocity error norm m/s, height above ground m, |ω| rad/s. See the env
    docstrings for the layout and the reward. ``plant`` a ``PlantView``, ``params`` an
    ``ObserveParams``, ``out`` an ``ObserveOut``."""
    x, thr, defl, t_s, origin = plant.x, plant.thr, plant.defl, plant.t_s, plant.origin
    obs, reward, terminated, metrics = out.obs, out.reward, out.terminated, out.metrics
    hover_s, accel_s, cruise_s, decel_s, v_c = params.task
    min_h, max_e, max_w, max_v = params.limits
    ground_z, surf_half = params.ground_z, params.surf_half
    n_prop, n_act = thr.shape[1], thr.shape[1] + defl.shape[1]
    for i in range(x.shape[0]):
        pn, vn = _reference(t_s[i], hover_s, accel_s, cruise_s, decel_s, v_c)
        ref_p = (origin[i, 0] + pn, origin[i, 1], origin[i, 2])
        ref_v = (vn, 0.0, 0.0)
        ep = 0.0
        ev = 0.0
        for j in range(3):
            e = x[i, j] - ref_p[j]
            obs[i, j] = min(max(e, -2.0 * max_e), 2.0 * max_e)
            ep += e * e
            d = x[i, 3 + j] - ref_v[j]
            obs[i, 3 + j] = min(max(d, -max_v), max_v)
            ev += d * d
            obs[i, 18 + n_act + j] = ref_v[j]
        qw, qx, qy, qz = x[i, 6], x[i, 7], x[i, 8], x[i, 9]
        obs[i, 6] = 1.0 - 2.0 * (qy * qy + qz * qz)
        obs[i, 7] = 2.0 * (qx * qy - qw * qz)
        obs[i, 8] = 2.0 * (qx * qz + qw * qy)
        obs[i, 9] = 2.0 * (qx * qy + qw * qz)
        obs[i, 10] = 1.0 - 2.0 * (qx * qx + qz * qz)
        obs[i, 11] = 2.0 * (qy * qz - qw * qx)
        obs[i, 12] = 2.0 * (qx * qz - qw * qy)
        obs[i, 13] = 2.0 * (qy * qz + qw * qx)
        obs[i, 14] = 1.0 - 2.0 * (qx * qx + qy * qy)
        for j in range(6, 15):
            obs[i, j] = min(max(obs[i, j], -1.0), 1.0)
        w = 0.0
        for j in range(3):
            obs[i, 15 + j] = min(max(x[i, 10 + j], -2.0 * max_w), 2.0 * max_w)
            w += x[i, 10 + j] ** 2
        for j in range(n_prop):
            obs[i, 18 + j] = thr[i, j]
        for j in range(n_act - n_prop):
            obs[i, 18 + n_prop + j] = min(max(defl[i, j] / surf_half[j], -1.0), 1.0)
        ep, ev, w = math.sqrt(ep), math.sqrt(ev), math.sqrt(w)
        height = ground_z - x[i, 2]
        metrics[i, 0], metrics[i, 1], metrics[i, 2], metrics[i, 3] = ep, ev, height, w
        terminated[i] = height < min_h or ep > max_e or w > max_w or ev > max_v
        reward[i] = 0.0 if terminated[i] else (
            1.0 - 0.6 * min(ep / 5.0, 1.0) - 0.2 * min(ev / 5.0, 1.0)
            - 0.2 * min(w / math.pi, 1.0))


# --------------------------------------------------------------------------- core
class EnvCore:
    """N sub-envs of one task over one batched ``Simulator`` (see the module docstring)."""

    def __init__(self, task: Task, n: int, *, database=None, randomisation: Randomisation,
                 limits: Limits, action_mode: str = "rates", frame_skip: int = 1,
                 episode_length_s: float = 10.0, rate_max_radps: float = 2.0,
                 rate_gain_per_s: float = 8.0, record: bool = False,
                 parallel: bool | None = None, vehicle: str = "twing") -> None:
        from twing_sim.sim.simulator import Simulator

        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode = {action_mode!r}: one of {ACTION_MODES}")
        if int(frame_skip) != frame_skip or frame_skip < 1:
            raise ValueError(f"frame_skip = {frame_skip!r}: an int >= 1")
        if not (episode_length_s > 0 and math.isfinite(episode_length_s)):
            raise ValueError(f"episode_length_s = {episode_length_s!r}: must be > 0 s")
        self.task, self.n, self.rand, self.limits = task, int(n), randomisation, limits
        self.mode, self.frame_skip = ACTION_MODES.index(action_mode), int(frame_skip)
        self.episode_length_s = float(episode_length_s)
        self._t_end = self.episode_length_s - 1e-9
        self.rate_max, self.k_rate = float(rate_max_radps), float(rate_gain_per_s)
        wind = WindParams.from_config(batch=self.n)
        self.sim = Simulator.from_vehicle(vehicle, batch=self.n, database=database,
                                          wind=wind, record=record, parallel=parallel)
        sim = self.sim
        self.dt_s = sim.dt * self.frame_skip
        acts = sim.vehicle.actuators
        lo, hi = np.array([a.min_rad for a in acts]), np.array([a.max_rad for a in acts])
        self.surf_mid, self.surf_half = 0.5 * (hi + lo), 0.5 * (hi - lo)
        self.n_action = sim.n_prop + sim.n_surf if self.mode == 0 else 4
        self.trim_throttle = self._hover_throttle()
        self.alloc = self._allocation()
        self.inertia = sim.rigid_body.inertia_kgm2
        self.ground_z = sim.ground.ground_z_ned_m
        self.origin = np.zeros((self.n, 3))
        self.origin[:, 2] = self.ground_z - task.altitude_m
        self.t_s = np.zeros(self.n)
        self.obs_size = 21 + sim.n_prop + sim.n_surf
        self.obs = np.zeros((self.n, self.obs_size))
        self.reward, self.terminated = np.zeros(self.n), np.zeros(self.n, dtype=bool)
        self.metrics = np.zeros((self.n, 4))
        self.throttle, self.surfaces = np.zeros((self.n, sim.n_prop)), np.zeros((self.n,
                                                                              sim.n_surf))
        self._cmd_params = CommandParams(self.mode, self.surf_mid, self.surf_half, self.rate_max,
                                         self.k_rate, self.inertia, self.alloc)
        self._obs_params = ObserveParams(task.kernel_args(), limits.kernel_args(),
                                         float(self.ground_z), self.surf_half)
        self._bound: tuple | None = None  # the simulator arrays the kernels are bound to

    # ----------------------------------------------------------------- set-up
    def _hover_loads(self, throttle, surfaces):
        n = len(throttle)
        return self.sim.tables.forces(np.zeros((n, 3)), np.zeros((n, 3)), throttle, surfaces)

    def _hover_throttle(self) -> float:
        """Collective throttle whose static thrust (body X force at V = 0) equals the weight."""
        grid = np.linspace(0.0, 1.0, 101)
        fx = self._hover_loads(np.repeat(grid[:, None], self.sim.n_prop, 1),
                               np.zeros((101, self.sim.n_surf))).force_body_N[:, 0]
        weight = self.sim.rigid_body.mass_kg * GRAVITY_MPS2
        if not fx[-1] > weight:
            raise ValueError(f"{self.sim.vehicle.name}: full static thrust {fx[-1]:.1f} N "
                             f"below the weight {weight:.1f} N")
        return float(np.interp(weight, fx, grid))

    def _allocation(self) -> np.ndarray:
        """Least-squares allocation (pseudo-inverse) of the control-effectiveness matrix
        d(moment)/d(actuator) at the hover trim, central differences (throttle ±0.05,
        surfaces ±0.05 rad), one column per propeller throttle then per surface."""
        sim, k = self.sim, self.sim.n_prop + self.sim.n_surf
        base_t = np.full((2 * k, sim.n_prop), self.trim_throttle)
        base_s = np.zeros((2 * k, sim.n_surf))
        step = np.array([0.05] * sim.n_prop + [0.05] * sim.n_surf)
        for j in range(k):
            target, col = (base_t, j) if j < sim.n_prop else (base_s, j - sim.n_prop)
            target[2 * j, col] += step[j]
            target[2 * j + 1, col] -= step[j]
        m = self._hover_loads(base_t, base_s).moment_body_Nm
        effect = ((m[0::2] - m[1::2]) / (2.0 * step[:, None])).T  # (3, k)
        return np.ascontiguousarray(np.linalg.pinv(effect))

    # ----------------------------------------------------------------- episodes
    def reset_envs(self, index: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Restart the sub-envs ``index``, drawing each one's initial state, wind and
        variation from its Generator (one per index, the order in the module docstring)."""
        r, sim = self.rand, self.sim
        k = len(index)
        x = np.zeros((k, 13))
        steady = sim.wind.params.steady_ned_mps.copy()
        w20 = sim.wind.params.w20_mps.copy()
        var = np.zeros((k, 5))
        seeds = []
        for row, (i, g) in enumerate(zip(index, rngs, strict=True)):
            u = g.uniform(-1.0, 1.0, 13)
            axis = u[6:9] / max(np.linalg.norm(u[6:9]), 1e-12)
            tilt = math.radians(r.tilt_deg) * 0.5 * (u[9] + 1.0)
            x[row, 0:3] = self.origin[i] + r.position_offset_m * u[0:3]
            x[row, 3:6] = r.velocity_offset_mps * u[3:6]
            x[row, 6:10] = _tilted_hover_quaternion(axis, tilt)
            x[row, 10:13] = r.rate_offset_radps * u[10:13]
            speed, direction = g.uniform(*r.wind_speed_mps), g.uniform(0.0, 2.0 * math.pi)
            steady[i] = (-speed * math.cos(direction), -speed * math.sin(direction), 0.0)
            w20[i] = g.uniform(*r.turbulence_w20_mps)
            var[row, 0], var[row, 1] = g.uniform(*r.mass_scale), g.uniform(*r.aero_scale)
            var[row, 2:5] = r.cg_offset_m * g.uniform(-1.0, 1.0, 3)
            seeds.append(int(g.integers(2 ** 63)))
        p = sim.wind.params
        sim.set_wind_params(WindParams(steady, p.gust_start_s, p.gust_duration_s,
                                       p.gust_hold_s, p.gust_peak_ned_mps, w20,
                                       p.airspeed_floor_mps, p.altitude_floor_m))
        sim.set_variation(mass_scale=var[:, 0], aero_scale=var[:, 1], cg_offset_m=var[:, 2:5],
                          index=index)
        sim.reset_vehicles(index, x, throttle=self.trim_throttle, seed=seeds)
        self.t_s[index] = 0.0
        self._bind()

    def _bind(self) -> None:
        """Cache the kernels' argument tuples and compiled entries, again only where the
        simulator's live arrays were replaced (``Simulator.reset``; ``reset_vehicles``, a
        vector env's per-episode reset, keeps them): a compiled entry costs numba's typing of
        every argument (~1 ms)."""
        sim = self.sim
        live = (sim.state_array, sim.throttle_array, sim.deflection_array)
        bases = tuple(a.base for a in live)  # the views' arrays: the simulator's own
        if self._bound is not None and all(a is b for a, b in zip(bases, self._bound,
                                                                   strict=True)):
            return
        self._bound = bases
        self._state = sim.state_array
        self._cmd_out = CommandOut(self.throttle, self.surfaces)
        self._cmd = compiled_entry(commands_kernel, (self._cmd_params, np.zeros(
            (self.n, self.n_action)), self._state, self._cmd_out))
        self._obs_args = (PlantView(sim.state_array, sim.throttle_array, sim.deflection_array,
                                    self.t_s, self.origin), self._obs_params,
                          ObserveOut(self.obs, self.reward, self.terminated, self.metrics))
        self._obs = compiled_entry(observe_kernel, self._obs_args)

    def observe(self) -> None:
        self._obs(*self._obs_args)

    def step(self, actions) -> np.ndarray:
        """Apply (N, n_action) actions for ``frame_skip`` physics steps, then observe.
        Returns the truncation flags (episode time reached)."""
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.n, self.n_action):
            raise ValueError(f"actions: shape {a.shape}, expected {(self.n, self.n_action)}")
        self._cmd(self._cmd_params, a, self._state, self._cmd_out)
        self.sim.step_arrays(self.throttle, self.surfaces, self.frame_skip)
        self.t_s += self.dt_s
        self._obs(*self._obs_args)
        return self.t_s >= self._t_end

    def info(self, i: int | None = None) -> dict:
        """Metrics of sub-env ``i`` (floats) or of all (arrays)."""
        if i is None:
            info: dict = {k: self.metrics[:, j].copy() for j, k in enumerate(METRICS)}
            info["t_s"] = self.t_s.copy()
        else:
            info = dict(zip(METRICS, self.metrics[i].tolist(), strict=True))
            info["t_s"] = float(self.t_s[i])
        return info


def _tilted_hover_quaternion(axis: np.ndarray, angle: float) -> np.ndarray:
    """The hover attitude (body X up) rotated by ``angle`` rad about the NED ``axis``."""
    from twing_sim.plant.quaternion import quat_from_axis_angle, quat_multiply
    from twing_sim.sim.simulator import UPRIGHT_QUAT

    return quat_multiply(quat_from_axis_angle(axis, angle), UPRIGHT_QUAT)
