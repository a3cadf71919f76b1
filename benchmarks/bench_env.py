"""Gymnasium env speed at the defaults (frame_skip 1: one 4 ms physics step per env step):
the single ``twing_sim/Hover-v0`` as ``gymnasium.make`` returns it (with its wrappers), the
vector env of 256 sub-envs over one batched Simulator (``gymnasium.make_vec``), and
Gymnasium's ``Pendulum-v1`` measured in the same run as the peer. Actions: the hover trim
collective with zero rate demands (episodes run to their 10 s limit and reset inside the
timing). The database is ``--db FILE``, else the cached medium database when it is there,
else the test database (the lookup cost hardly depends on the grid size; which one was used
is printed). Prints a table, then one JSON line.

    python benchmarks/bench_env.py [--db FILE] [--seconds S] [--num-envs N]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numba as nb
import numpy as np
from _timing import seconds_per_call

import twing_sim.envs  # noqa: F401  (registers the ids: gymnasium 1.x loads no plugins)
from twing_sim.database import cache as aero_cache


def _database(path: Path | None) -> tuple[Path, str]:
    if path is not None:
        return path, str(path)
    medium = aero_cache.database_path("twing", "medium")
    if medium.exists():
        return medium, f"cached medium ({medium.name})"
    return aero_cache.test_database(), "test (coarse; the medium one is not cached)"


def _single_steps(env, action):
    env.reset(seed=0)

    def run(k):
        for _ in range(k):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="aero database file")
    ap.add_argument("--seconds", type=float, default=2.0, help="timing budget per figure")
    ap.add_argument("--num-envs", type=int, default=256, help="sub-envs of the vector env")
    args = ap.parse_args()
    db, db_name = _database(args.db)

    env = gym.make("twing_sim/Hover-v0", database=db)
    trim = env.unwrapped.core.trim_throttle
    hover = np.array([0.0, 0.0, 0.0, 2.0 * trim - 1.0], np.float32)
    single = _single_steps(env, hover)
    single(10)
    t_single = seconds_per_call(single, args.seconds)

    venv = gym.make_vec("twing_sim/Hover-v0", num_envs=args.num_envs, database=db)
    venv.reset(seed=0)
    actions = np.tile(hover, (args.num_envs, 1))

    def vector(k):
        for _ in range(k):
            venv.step(actions)
    vector(2)
    t_vector = seconds_per_call(vector, args.seconds)

    pendulum = gym.make("Pendulum-v1")
    peer = _single_steps(pendulum, np.zeros(1, np.float32))
    peer(10)
    t_peer = seconds_per_call(peer, args.seconds)

    figures = {"single_steps_per_s": round(1.0 / t_single),
               "single_step_us": round(t_single * 1e6, 2),
               f"vector{args.num_envs}_env_steps_per_s": round(args.num_envs / t_vector),
               f"vector{args.num_envs}_step_ms": round(t_vector * 1e3, 3),
               "threads": nb.get_num_threads()}
    print(f"Gymnasium env speed (database: {db_name}; {nb.get_num_threads()} numba threads)")
    print(f"  {'env':<34} {'per step':>12} {'env-steps/s':>12}")
    print(f"  {'twing_sim/Hover-v0 (make)':<34} {t_single * 1e6:>9.2f} us "
          f"{1.0 / t_single:>12,.0f}")
    print(f"  {f'vector env, {args.num_envs} sub-envs':<34} {t_vector * 1e3:>9.3f} ms "
          f"{args.num_envs / t_vector:>12,.0f}")
    print(f"  {'Pendulum-v1 (peer, make)':<34} {t_peer * 1e6:>9.2f} us {1.0 / t_peer:>12,.0f}")
    print("  targets: single >= 20,000 steps/s; vector (256) >= 400,000 env-steps/s "
          "(issue 17; was 250,000)")
    print(json.dumps({"benchmark": "env", "figures": figures,
                      "peer": {"name": "Pendulum-v1", "steps_per_s": round(1.0 / t_peer)}}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
