"""Train a hover policy on ``twing_sim/Hover-v0`` with stable-baselines3 PPO (the optional
``train`` extra: ``pip install torch==2.13.0`` first, then ``pip install -e '.[train]'``) and
compare it with the reference hover controller on the same seeds.

The reference is the designed hover controller (``controllers.HoverController``, LQR from the
plant's trim + linearisation) through the env's "actuators" action mode
(``twing_sim.envs.reference.DesignedHoverPolicy``), on the same seeds.
Prints the learning curve (mean evaluation return per round) and the comparison as a table,
then one JSON line.

    python examples/train_hover.py [--timesteps N] [--envs N] [--db FILE] [--rounds N]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import twing_sim.envs  # noqa: F401  (registers the ids: gymnasium 1.x loads no plugins)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


#: Physics steps per env step: the policies act at 50 Hz (the plant steps at 250 Hz), which
#: shortens the credit-assignment horizon to 500 decisions per 10 s episode.
FRAME_SKIP = 5
MAX_RETURN = 500  # one reward <= 1 per env step


def _plot(res, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, ret = zip(*res.curve, strict=True)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(steps, ret, "o-", label="PPO (deterministic evaluation, 5 seeds)")
    ax.axhline(res.reference_return, color="k", ls="--",
               label="designed LQR hover controller (same seeds)")
    ax.axhline(MAX_RETURN, color="gray", lw=0.8, label="maximum")
    ax.set_xlabel("training env steps")
    ax.set_ylabel("mean episode return")
    ax.set_title("twing_sim/Hover-v0: PPO learning curve")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


@dataclass(frozen=True)
class TrainResult:
    curve: tuple[tuple[int, float], ...]  # (timesteps, mean evaluation return)
    initial_return: float
    final_return: float
    reference_return: float


def sb3_vec_env(vector_env, seed: int):
    """stable-baselines3's VecEnv over a Gymnasium vector env with ``reset_mask`` support:
    SB3 resets a finished sub-env within the same step (its last observation goes to
    ``info["terminal_observation"]``), so the adapter resets exactly those through the mask
    (which also clears the vector env's own next-step autoreset)."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class Adapter(VecEnv):
        def __init__(self):
            super().__init__(vector_env.num_envs, vector_env.single_observation_space,
                             vector_env.single_action_space)
            self._seed, self._actions = seed, None

        def reset(self):
            obs, _ = vector_env.reset(seed=self._seed)
            self._seed = None
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, rew, term, trunc, _ = vector_env.step(self._actions)
            done = term | trunc
            infos = [{} for _ in range(self.num_envs)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i] = {"terminal_observation": obs[i].copy(),
                                "TimeLimit.truncated": bool(trunc[i] and not term[i])}
                new, _ = vector_env.reset(options={"reset_mask": done})
                obs = np.where(done[:, None], new, obs)
            return obs, rew.astype(np.float32), done, infos

        def close(self):
            vector_env.close()

        def get_attr(self, name, indices=None):
            return [getattr(vector_env, name)] * self.num_envs

        def set_attr(self, name, value, indices=None):
            setattr(vector_env, name, value)

        def env_method(self, name, *args, indices=None, **kwargs):
            return [getattr(vector_env, name)(*args, **kwargs)]

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

    return Adapter()


def evaluate(policy, seeds, database, **env_options) -> float:
    """Mean return of ``policy(obs) -> action`` over one episode per seed (``policy.reset()``
    after each env reset when it has one)."""
    env = gym.make("twing_sim/Hover-v0", database=database, frame_skip=FRAME_SKIP,
                   **env_options)
    if callable(policy) and hasattr(policy, "bind"):
        policy = policy.bind(env)
    total = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        if hasattr(policy, "reset"):
            policy.reset()
        ret, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy(obs))
            ret += r
            done = terminated or truncated
        total.append(ret)
    return float(np.mean(total))


class _Designed:
    """Binds a ``DesignedHoverPolicy`` to the evaluation env."""

    def bind(self, env):
        from twing_sim.envs.reference import DesignedHoverPolicy

        return DesignedHoverPolicy(env)

    def __call__(self, obs):  # pragma: no cover (bound first)
        raise RuntimeError("bind() first")


def train_and_evaluate(total_timesteps: int = 500_000, n_envs: int = 16, database=None,
                       eval_seeds=range(5), rounds: int = 5, seed: int = 0) -> TrainResult:
    """PPO on the vector env (``n_envs`` sub-envs over one batched Simulator), evaluated
    deterministically on ``eval_seeds`` before training and after each of ``rounds``."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor


    venv = VecMonitor(sb3_vec_env(gym.make_vec("twing_sim/Hover-v0", num_envs=n_envs,
                                               frame_skip=FRAME_SKIP,
                                               database=database), seed))
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=1024, learning_rate=3e-4,
                gamma=0.995, seed=seed, verbose=0, device="cpu")

    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    curve = [(0, evaluate(policy, eval_seeds, database))]
    for k in range(rounds):
        model.learn(total_timesteps // rounds, reset_num_timesteps=False)
        curve.append(((k + 1) * (total_timesteps // rounds), evaluate(policy, eval_seeds,
                                                                      database)))
        print(f"  {curve[-1][0]:>9,} steps: mean return {curve[-1][1]:8.1f}", file=sys.stderr)
    ref = evaluate(_Designed(), eval_seeds, database, action_mode="actuators")
    return TrainResult(tuple(curve), curve[0][1], curve[-1][1], ref)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=500_000)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--db", type=Path, help="aero database (default: the cached medium one)")
    ap.add_argument("--plot", type=Path, help="write the learning curve (PNG) here")
    args = ap.parse_args()
    res = train_and_evaluate(args.timesteps, args.envs, args.db, rounds=args.rounds)
    print(f"  {'timesteps':>10} {'mean return':>12}")
    for steps, ret in res.curve:
        print(f"  {steps:>10,} {ret:>12.1f}")
    print(f"  reference hover controller: {res.reference_return:.1f} (max {MAX_RETURN})")
    if args.plot:
        _plot(res, args.plot)
    print(json.dumps({"curve": [list(c) for c in res.curve],
                      "reference_return": res.reference_return}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
