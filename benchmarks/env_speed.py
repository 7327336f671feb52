"""Agent-steps per second of the game chain with DirectParallelMPE (what make_vec_env builds)
against the same chain over PettingZoo's aec_to_parallel, alternating in one run; then the
same for PPO training (rollouts and updates). Prints the ratios.

    python benchmarks/env_speed.py [--game simple_spread_v3] [--rounds 6] [--steps 300] [--ppo-steps 20000]
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager

import numpy as np
import torch
from pettingzoo.utils.conversions import aec_to_parallel
from pettingzoo.utils.wrappers import OrderEnforcingWrapper
from stable_baselines3 import PPO

import sb3_robust_cl
import sb3_robust_cl.envs.build as envs


@contextmanager
def aec_chain():
    """make_vec_env as it was: every step through aec_to_parallel(OrderEnforcingWrapper(raw))."""
    direct = envs.DirectParallelMPE
    envs.DirectParallelMPE = lambda raw: aec_to_parallel(OrderEnforcingWrapper(raw))
    try:
        yield
    finally:
        envs.DirectParallelMPE = direct


def agent_steps_per_second(venv, actions: np.ndarray) -> float:
    venv.reset()
    start = time.perf_counter()
    for row in actions:
        venv.step(row)
    return actions.size / (time.perf_counter() - start)


def ppo_steps_per_second(venv, steps: int) -> float:
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=512, seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="simple_spread_v3")
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--ppo-steps", type=int, default=20_000, help="0 skips the PPO part")
    args = parser.parse_args()
    torch.set_num_threads(1)
    direct = sb3_robust_cl.make_vec_env(args.game, 8, seed=0)
    with aec_chain():
        aec = sb3_robust_cl.make_vec_env(args.game, 8, seed=0)
    actions = np.random.default_rng(0).integers(0, 5, (args.steps, direct.num_envs))
    chains = {"direct": direct, "aec_to_parallel": aec}
    speeds: dict[str, list[float]] = {name: [] for name in chains}
    ppo: dict[str, list[float]] = {name: [] for name in chains}
    for r in range(args.rounds):
        for name in list(chains)[:: 1 if r % 2 == 0 else -1]:
            speeds[name].append(agent_steps_per_second(chains[name], actions))
            if args.ppo_steps and r < 2:
                ppo[name].append(ppo_steps_per_second(chains[name], args.ppo_steps))
    for name in chains:
        line = f"{name:16s} env {np.median(speeds[name]):8.0f} agent-steps/s"
        if ppo[name]:
            line += f"   PPO {np.median(ppo[name]):7.0f} agent-steps/s"
        print(line)
    print(
        f"ratio direct/aec_to_parallel: env {np.median(speeds['direct']) / np.median(speeds['aec_to_parallel']):.2f}"
        + (
            f", PPO {np.median(ppo['direct']) / np.median(ppo['aec_to_parallel']):.2f}"
            if ppo["direct"]
            else ""
        )
    )


if __name__ == "__main__":
    main()
