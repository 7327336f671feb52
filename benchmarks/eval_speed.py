"""Time of a 1000-episode evaluation of cooperative navigation against stepping the same
episodes with random actions (target: ratio <= 1.25).

    python benchmarks/eval_speed.py [--episodes 1000] [--n-envs 50] [--model RUN_OR_ZIP]

Without --model it uses an untrained PPO policy of the zoo entry's size (128x128): evaluation
speed does not depend on what the weights are.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO

import sb3_robust_cl
from sb3_robust_cl.run.episodes import evaluate_games


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--n-envs", type=int, default=50)
    parser.add_argument("--model", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    venv = sb3_robust_cl.make_vec_env(
        "simple_spread_v3", args.n_envs, seed=0, agent_ids=True, noise_kinds=("action", "obs")
    )
    if args.model:
        from sb3_robust_cl.run.layout import find_run

        model = PPO.load(find_run(args.model)[0], device="cpu")
    else:
        model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [128, 128]}, device="cpu", seed=0)
    steps = args.episodes * 100 // args.n_envs
    rng = np.random.default_rng(0)
    venv.reset()
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.integers(0, 5, venv.num_envs))
    random_seconds = time.perf_counter() - start
    start = time.perf_counter()
    stats = evaluate_games(model, venv, args.episodes)
    eval_seconds = time.perf_counter() - start
    print(f"random actions: {args.episodes} episodes in {random_seconds:.2f} s")
    print(
        f"evaluate_games: {stats.n_episodes} episodes in {eval_seconds:.2f} s "
        f"(success {stats.success_rate:.3f})"
    )
    print(f"ratio evaluate/random: {eval_seconds / random_seconds:.3f} (target <= 1.25)")


if __name__ == "__main__":
    main()
