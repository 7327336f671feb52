"""Learning curve of shared-policy PPO on an MPE game: success by all three rules over time.

    python experiments/learning_curve.py --game simple_spread_v3 --total 3000000 --every 250000
    python experiments/learning_curve.py --agents 2 --max-cycles 50 --total 1500000 --every 100000

Hyperparameters are those of ``zoo_configs/ppo.yml`` unless overridden; each evaluation runs
100 game episodes (deterministic policy, separate seed) and prints agent-steps, wall seconds and
the success rate under the ``any``, ``held`` and ``final`` rules.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

import sb3_robust_cl

RULES = ("any", "held", "final")


def success_by_rule(model, make_env, episodes: int = 100) -> dict[str, float]:
    venv = make_env(20, 123)
    obs = venv.reset()
    verdicts: dict[str, list[bool]] = {rule: [] for rule in RULES}
    while len(verdicts["any"]) < episodes:
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        if dones.all():
            for i in range(0, venv.num_envs, venv.n_agents):
                for rule in RULES:
                    verdicts[rule].append(infos[i][f"success_{rule}"])
    return {rule: round(float(np.mean(v)), 3) for rule, v in verdicts.items()}


class PrintCurve(BaseCallback):
    def __init__(self, make_env, every: int) -> None:
        super().__init__()
        self.make_env, self.every, self.next, self.start = make_env, every, every, time.time()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            print(
                self.num_timesteps,
                round(time.time() - self.start),
                success_by_rule(self.model, self.make_env),
                flush=True,
            )
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="simple_spread_v3")
    parser.add_argument("--agents", type=int, default=None, help="N of cooperative navigation")
    parser.add_argument("--max-cycles", type=int, default=100)
    parser.add_argument("--no-agent-ids", action="store_true")
    parser.add_argument("--copies", type=int, default=8)
    parser.add_argument("--n-steps", type=int, default=128)
    parser.add_argument("--batch-size", type=int, default=768)
    parser.add_argument("--lr", type=float, default=7e-4)
    parser.add_argument("--gamma", type=float, default=0.95)
    parser.add_argument("--total", type=int, default=3_000_000)
    parser.add_argument("--every", type=int, default=250_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    game_kwargs = {"N": args.agents} if args.agents else {}

    def make_env(n: int, seed: int):
        return sb3_robust_cl.make_vec_env(
            args.game,
            n,
            seed=seed,
            agent_ids=not args.no_agent_ids,
            max_cycles=args.max_cycles,
            **game_kwargs,
        )

    print(vars(args), flush=True)
    model = PPO(
        "MlpPolicy",
        make_env(args.copies, args.seed),
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        learning_rate=args.lr,
        gamma=args.gamma,
        n_epochs=10,
        ent_coef=0.0,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        device="cpu",
    )
    model.learn(args.total, callback=PrintCurve(make_env, args.every))


if __name__ == "__main__":
    main()
