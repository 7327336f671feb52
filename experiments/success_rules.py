"""Success rates of reference policies under the three success rules, per game.

    python experiments/success_rules.py [--episodes 200] [--action-noise 0 0.5 1.0 2.0]

Counts one verdict per game episode (the first agent of each copy carries the copy's verdict).
"""

from __future__ import annotations

import argparse

import numpy as np

import sb3_robust_cl
from sb3_robust_cl.envs.games.scripted import (
    random_actions,
    spread_assignment_actions,
    still_actions,
)

RULES = ("any", "held", "final")


def success_rates(game: str, policy, episodes: int, action_noise: float, seed: int = 0) -> dict:
    n_copies = 20
    venv = sb3_robust_cl.make_vec_env(game, n_copies, seed=seed, noise={"action": action_noise})
    venv.reset()
    rng = np.random.default_rng(seed)
    verdicts = {rule: [] for rule in RULES}
    while len(verdicts["any"]) < episodes:
        _, _, dones, infos = venv.step(policy(venv, rng))
        if dones.all():
            for i in range(0, venv.num_envs, venv.n_agents):
                for rule in RULES:
                    verdicts[rule].append(infos[i][f"success_{rule}"])
    return {rule: float(np.mean(v[:episodes])) for rule, v in verdicts.items()}


POLICIES = {
    "still": lambda venv, rng: still_actions(venv),
    "random": random_actions,
    "scripted": lambda venv, rng: spread_assignment_actions(venv),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--action-noise", type=float, nargs="*", default=[0.0])
    args = parser.parse_args()
    print("| game | policy | action noise | any | held (10 steps) | final |")
    print("|---|---|---|---|---|---|")
    for game in sb3_robust_cl.GAMES:
        for name, policy in POLICIES.items():
            if name == "scripted" and game != "simple_spread_v3":
                continue
            for level in args.action_noise:
                rates = success_rates(game, policy, args.episodes, level)
                print(
                    f"| {game} | {name} | {level} | "
                    + " | ".join(f"{rates[r]:.3f}" for r in RULES)
                    + " |"
                )


if __name__ == "__main__":
    main()
