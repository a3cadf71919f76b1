"""``twing_sim/Hover-v0``: hold a hover point in random crosswind and turbulence from a random
initial offset (:class:`HoverEnv`), and the base class of the single envs (:class:`TwingEnv`)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from twing_sim.envs.core import EnvCore, Limits, Randomisation, Task

SPACES_DOC = """
    **Observation** (float32, ``21 + n_prop + n_surf`` = 27 for ``twing``; every entry
    clipped to its bound):

    ======== ====================================================== ======= ==============
    index    quantity                                               unit    bound
    ======== ====================================================== ======= ==============
    0-2      position error p - p_ref, NED                          m       ±40
    3-5      velocity error v - v_ref, NED                          m/s     ±30
    6-14     rotation matrix body→NED, row-major (R[0,0], R[0,1]..) 1       ±1
    15-17    body rates p, q, r (FRD)                               rad/s   ±30
    18-19    effective (lagged) throttle, port, starboard           1       0 .. 1
    20-23    surface deflections / their limit, vehicle-file order  1       ±1
    24-26    reference velocity v_ref, NED                          m/s     ±v_max
    ======== ====================================================== ======= ==============

    **Action** (float32 in [-1, 1], clipped), by ``action_mode``:

    * ``"rates"`` (default), 4 values: demanded body rates p, q, r = ``rate_max_radps`` a
      (default 2 rad/s) and collective throttle (a + 1) / 2. The inner rate loop (run at the
      env step rate) asks the moment M = J k (ω_demand - ω), k = ``rate_gain_per_s``
      (default 8 1/s), and allocates it over the throttles and surfaces by least squares
      (pseudo-inverse of the control-effectiveness matrix dM/du from the aero database at
      the hover trim); actuators saturate at their limits.
    * ``"actuators"``, n_prop + n_surf values: throttle (a + 1) / 2 per propeller, then each
      surface mid + half-range a (vehicle-file order and limits).

    **Reward** per step, in [0, 1]: 1 - 0.6 min(|e_p| / 5 m, 1) - 0.2 min(|e_v| / 5 m/s, 1)
    - 0.2 min(|ω| / π rad/s, 1); 0 on the terminating step.

    **Termination**: CG below 1 m above the ground (crash), |e_p| > 20 m or |e_v| > 30 m/s
    (out of bounds) or |ω| > 15 rad/s (tumbling). **Truncation**: ``episode_length_s``.
    **info**: ``position_error_m``, ``velocity_error_mps``, ``height_m``, ``rate_radps``,
    ``t_s`` (episode time), and at reset the draws ``wind_ned_mps``, ``w20_mps``.

    **Keyword arguments**: ``database`` (aero database path; default the cached medium
    database), ``action_mode``, ``frame_skip`` (physics steps of 4 ms per env step,
    default 1), ``episode_length_s``, ``wind_speed_mps`` (low, high) steady wind from a
    random direction, ``turbulence_w20_mps`` (low, high) Dryden W20, ``mass_scale``,
    ``aero_scale`` (low, high), ``cg_offset_m`` (±, each body axis), ``position_offset_m``,
    ``velocity_offset_mps``, ``tilt_deg``, ``rate_offset_radps`` (initial offsets, ±),
    ``render_mode`` (None or ``"rgb_array"``), ``record_path`` (a ``.parquet`` flight log of
    the last episode, written when it ends and at ``close()``; an ``.rrd`` beside it when
    :mod:`twing_sim.replay.recording` is available).
    """

_RAND_KEYS = ("wind_speed_mps", "turbulence_w20_mps", "mass_scale", "aero_scale",
              "cg_offset_m", "position_offset_m", "velocity_offset_mps", "tilt_deg",
              "rate_offset_radps")


def split_options(kwargs: dict) -> tuple[Randomisation, dict]:
    """(Randomisation from the keys it knows, the remaining keyword arguments)."""
    rand = {k: kwargs.pop(k) for k in _RAND_KEYS if k in kwargs}
    return Randomisation(**rand), kwargs


def spaces(core: EnvCore) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(observation, action) spaces of one sub-env (see ``SPACES_DOC``)."""
    lim, sim = core.limits, core.sim
    v_max = max(core.task.cruise_speed_mps, 1.0)
    hi = np.concatenate([np.full(3, 2 * lim.max_position_error_m),
                         np.full(3, lim.max_speed_error_mps), np.ones(9),
                         np.full(3, 2 * lim.max_rate_radps), np.ones(sim.n_prop),
                         np.ones(sim.n_surf), np.full(3, v_max)]).astype(np.float32)
    lo = -hi
    lo[18:18 + sim.n_prop] = 0.0
    obs = gym.spaces.Box(lo, hi, dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, (core.n_action,), dtype=np.float32)
    return obs, act


class TwingEnv(gym.Env):
    """A single env over :class:`twing_sim.envs.core.EnvCore` with one vehicle; subclasses
    set ``TASK`` and ``EPISODE_LENGTH_S``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    TASK = Task("hover")
    EPISODE_LENGTH_S = 10.0

    def __init__(self, *, render_mode: str | None = None, record_path: str | Path | None = None,
                 episode_length_s: float | None = None, database=None,
                 limits: Limits | None = None, **kwargs) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: None or 'rgb_array'")
        rand, rest = split_options(dict(kwargs))
        self.render_mode = render_mode
        self.record_path = None if record_path is None else Path(record_path)
        self.core = EnvCore(self.TASK, 1, database=database, randomisation=rand,
                            limits=limits or Limits(), record=self.record_path is not None,
                            episode_length_s=episode_length_s or self.EPISODE_LENGTH_S,
                            parallel=False, **rest)
        self.observation_space, self.action_space = spaces(self.core)
        self._unsaved = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        core = self.core
        if self.record_path is not None:
            self._save_recording()
            core.sim.reset()
        core.reset_envs(np.array([0]), [self.np_random])
        core.observe()
        info = core.info(0)
        info["wind_ned_mps"] = core.sim.wind.params.steady_ned_mps[0].copy()
        info["w20_mps"] = float(core.sim.wind.params.w20_mps[0])
        return core.obs[0].astype(np.float32), info

    def step(self, action):
        core = self.core
        truncated = bool(core.step(np.reshape(action, (1, -1)))[0])
        terminated = bool(core.terminated[0])
        self._unsaved = True
        if (terminated or truncated) and self.record_path is not None:
            self._save_recording()
        return (core.obs[0].astype(np.float32), float(core.reward[0]), terminated, truncated,
                core.info(0))

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from twing_sim.envs.render import render_rgb

        core = self.core
        ref = core.sim.state_array[0, 0:3] - core.obs[0, 0:3]
        return render_rgb(core.sim.vehicle, core.sim.state_array[0], ref)

    def close(self) -> None:
        if self.record_path is not None:
            self._save_recording()
        super().close()

    def _save_recording(self) -> None:
        """The flight log of the episode so far to ``record_path`` (+ ``.rrd`` via replay)."""
        if not self._unsaved:
            return
        self._unsaved = False
        path = self.core.sim.save_log(self.record_path)
        from twing_sim.replay.recording import log_to_rrd

        sim = self.core.sim
        log_to_rrd(sim.log(), sim.vehicle, Path(path).with_suffix(".rrd"))


class HoverEnv(TwingEnv):
    """Hold a hover point 20 m above the start in random crosswind and turbulence, starting
    from a random offset (position ±2 m, velocity ±0.5 m/s, tilt up to 5°, rates ±0.2
    rad/s), engines at the hover trim throttle. p_ref is fixed, v_ref = 0. Episodes last
    10 s (2500 steps of 4 ms at ``frame_skip`` 1).
    """

    TASK = Task("hover", altitude_m=20.0)
    EPISODE_LENGTH_S = 10.0


HoverEnv.__doc__ += SPACES_DOC  # pyright: ignore[reportOperatorIssue] (it has one)
