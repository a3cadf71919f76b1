"""A true vector env: ``num_envs`` sub-envs over ONE batched ``Simulator`` (one compiled call
steps them all; no Python loop over sub-envs on the step path), Gymnasium's default
next-step autoreset. ``reset(seed=s)`` seeds sub-env i with s + i, so it equals single
envs reset with s + i bit for bit (docs/conventions.md, "Seeds").

Made by ``gymnasium.make_vec("twing_sim/Hover-v0", num_envs=N)`` (the ids'
``vector_entry_point``) or directly, ``TwingVectorEnv(N, task="hover")``; keyword arguments
as the single envs (``render_mode``, ``record_path`` excepted: render and record one env).
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from twing_sim.envs.core import EnvCore, Limits
from twing_sim.envs.hover import HoverEnv, spaces, split_options
from twing_sim.envs.transition import TransitionEnv

TASKS = {"hover": HoverEnv, "transition": TransitionEnv}
#: from this many sub-envs on, with at least PARALLEL_MIN_THREADS numba threads, the batch is
#: split over the threads: 256 sub-envs on the 2 threads of an otherwise idle 2-core machine
#: step at 283k env-steps/s, against 173k on one (on cores that other work keeps busy the
#: split can be slower than serial: pass ``parallel=False`` there)
PARALLEL_MIN_ENVS = 64
PARALLEL_MIN_THREADS = 2


def _parallel(num_envs: int) -> bool:
    import numba

    return num_envs >= PARALLEL_MIN_ENVS and numba.get_num_threads() >= PARALLEL_MIN_THREADS


class TwingVectorEnv(VectorEnv):
    """``num_envs`` sub-envs of ``task`` ("hover" or "transition"); see the module docstring.
    The spaces, reward and termination are the single env's (``HoverEnv`` docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": [],
                "render_fps": 50}

    def __init__(self, num_envs: int, task: str = "hover", *, database=None,
                 episode_length_s: float | None = None, limits: Limits | None = None,
                 parallel: bool | None = None, max_episode_steps: int | None = None,
                 **kwargs) -> None:
        if task not in TASKS:
            raise ValueError(f"task = {task!r}: one of {sorted(TASKS)}")
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: an int >= 1")
        if max_episode_steps is not None:
            raise ValueError("max_episode_steps: use episode_length_s (s)")
        single = TASKS[task]
        rand, rest = split_options(dict(kwargs))
        self.num_envs = int(num_envs)
        self.core = EnvCore(single.TASK, self.num_envs, database=database,
                            randomisation=rand, limits=limits or Limits(),
                            episode_length_s=episode_length_s or single.EPISODE_LENGTH_S,
                            parallel=_parallel(self.num_envs) if parallel is None
                            else parallel, **rest)
        self.single_observation_space, self.single_action_space = spaces(self.core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._all = np.arange(self.num_envs)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None):
        """All sub-envs (or those in ``options["reset_mask"]``); ``seed`` s seeds sub-env i
        with s + i, a list seeds each; unseeded sub-envs go on with their Generators."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset: {len(seeds)} seeds for {self.num_envs} sub-envs")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        if self._rngs is None:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:
            self._rngs = [r if s is None else seeding.np_random(s)[0]
                          for r, s in zip(self._rngs, seeds, strict=True)]
        mask = None if options is None else options.get("reset_mask")
        index = self._all if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        core = self.core
        core.reset_envs(index, [self._rngs[i] for i in index])
        self._autoreset[index] = False
        core.observe()
        return core.obs.astype(np.float32), core.info()

    def step(self, actions):
        """One step of every sub-env; a sub-env that ended on the previous step is reset
        instead (its action ignored): first observation, reward 0, not done."""
        if self._rngs is None:
            raise RuntimeError("TwingVectorEnv.step before reset()")
        core = self.core
        truncated = core.step(actions)
        reward, terminated = core.reward.copy(), core.terminated.copy()
        pending = self._autoreset
        if pending.any():
            index = np.flatnonzero(pending)
            core.reset_envs(index, [self._rngs[i] for i in index])
            core.observe()
            reward[index] = 0.0
            terminated[index] = False
            truncated[index] = False
        self._autoreset = terminated | truncated
        return (core.obs.astype(np.float32), reward, terminated, truncated, core.info())


def hover_vector(num_envs: int, **kwargs) -> TwingVectorEnv:
    """``vector_entry_point`` of ``twing_sim/Hover-v0``."""
    return TwingVectorEnv(num_envs, "hover", **kwargs)


def transition_vector(num_envs: int, **kwargs) -> TwingVectorEnv:
    """``vector_entry_point`` of ``twing_sim/Transition-v0``."""
    return TwingVectorEnv(num_envs, "transition", **kwargs)
