"""The batched engine against the pettingzoo backend (mpe2 + SuperSuit), alternating in one
process, printed as ratios (agent-steps/s; one torch thread).

    python benchmarks/backend_speed.py env        # (a) env only, per game
    python benchmarks/backend_speed.py ppo        # (b) PPO learn, shipped navigation entry
    python benchmarks/backend_speed.py eval       # (c) a 1000-episode navigation evaluation
    python benchmarks/backend_speed.py all

(a) steps random discrete actions: batched at 8, 64 and 256 copies against pettingzoo at 8
(target >= 30x at 64 copies on navigation). (b) trains the shipped ``ppo.yml`` navigation
entry on each backend, and the entry as it was before the engine (8 copies, small updates) on
pettingzoo, and splits the time into the game (VecEnv steps), the policy's rollout work and
PPO's update (target >= 6x, shipped batched against the previous pettingzoo default). (c) evaluates an untrained policy
of the entry's size over 1000 episodes with ``evaluate_games`` (target >= 20x).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnvWrapper

import sb3_robust_cl
from sb3_robust_cl.config.zoo import load_config
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.episodes import evaluate_games
from sb3_robust_cl.run.models import build_model

GAMES = ("simple_spread_v3", "simple_push_v3", "simple_adversary_v3")


def env_speed(game: str, backend: str, copies: int, steps: int) -> float:
    venv = sb3_robust_cl.make_vec_env(game, copies, seed=0, backend=backend)
    actions = np.random.default_rng(0).integers(0, 5, (steps, venv.num_envs))
    venv.reset()
    start = time.perf_counter()
    for row in actions:
        venv.step(row)
    return actions.size / (time.perf_counter() - start)


def bench_env(rounds: int, steps: int) -> None:
    setups = [("pettingzoo", 8), ("batched", 8), ("batched", 64), ("batched", 256)]
    for game in GAMES:
        speeds: dict[tuple[str, int], list[float]] = {s: [] for s in setups}
        for r in range(rounds):
            for setup in setups[:: 1 if r % 2 == 0 else -1]:
                # the same number of game copy-steps per measurement, at least `steps` steps
                n = max(steps, steps * 64 // setup[1]) if setup[0] == "batched" else steps
                speeds[setup].append(env_speed(game, *setup, n))
        base = np.median(speeds[("pettingzoo", 8)])
        print(f"(a) {game}: pettingzoo x8 {base:,.0f} agent-steps/s")
        for setup in setups[1:]:
            median = np.median(speeds[setup])
            print(
                f"    batched x{setup[1]:<4d} {median:>11,.0f} agent-steps/s  {median / base:6.1f}x"
            )


class _TimedSteps(VecEnvWrapper):
    """Adds up the wall time spent inside the game's ``step``/``reset``."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self) -> Any:
        start = time.perf_counter()
        obs = self.venv.reset()
        self.seconds += time.perf_counter() - start
        return obs

    def step_wait(self) -> Any:
        start = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - start
        return out

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)


#: the navigation entry of ppo.yml before the batched engine (8 copies, small updates)
PREVIOUS_ENTRY = {
    "n_envs": 8,
    "n_steps": 128,
    "batch_size": 768,
    "learning_rate": 7e-4,
    "ent_coef": 0.0,
    "normalize": False,
}


def ppo_speed(backend: str, steps: int, hyperparams: dict | None = None) -> dict[str, float]:
    """One PPO run of the navigation entry: agent-steps/s and the time split."""
    config = load_config(
        "ppo", "simple_spread_v3", hyperparams=hyperparams, env_kwargs={"backend": backend}
    )
    env = build_env(config, seed=0)
    if config.normalize:
        timed = _TimedSteps(env.venv)  # the game and its noise wrappers, under VecNormalize
        env.venv = timed
    else:
        env = timed = _TimedSteps(env)
    model = build_model(config, env, seed=0)  # as `train` builds it (the faster update on)
    update = [0.0]
    train = model.train

    def timed_train() -> None:
        start = time.perf_counter()
        train()
        update[0] += time.perf_counter() - start

    model.train = timed_train  # type: ignore[method-assign]
    start = time.perf_counter()
    model.learn(steps)
    total = time.perf_counter() - start
    game = timed.seconds
    return {
        "speed": model.num_timesteps / total,
        "game": game / total,
        "update": update[0] / total,
        "policy": (total - game - update[0]) / total,
    }


def bench_ppo(rounds: int, steps: int) -> None:
    setups = {
        "pettingzoo, shipped entry": ("pettingzoo", None),
        "batched, shipped entry": ("batched", None),
        "pettingzoo, previous entry": ("pettingzoo", PREVIOUS_ENTRY),
    }
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in setups}
    for r in range(rounds):
        for name in list(setups)[:: 1 if r % 2 == 0 else -1]:
            backend, hyperparams = setups[name]
            runs[name].append(ppo_speed(backend, steps, hyperparams))
    medians = {b: {k: float(np.median([x[k] for x in v])) for k in v[0]} for b, v in runs.items()}
    print(f"(b) PPO learn on simple_spread_v3, {steps:,} agent-steps per run, {rounds} runs each")
    for name, m in medians.items():
        print(
            f"    {name:27s} {m['speed']:>7,.0f} agent-steps/s   game {m['game']:5.1%}  "
            f"rollout/policy {m['policy']:5.1%}  update {m['update']:5.1%}"
        )
    batched = medians["batched, shipped entry"]["speed"]
    same = batched / medians["pettingzoo, shipped entry"]["speed"]
    before = batched / medians["pettingzoo, previous entry"]["speed"]
    print(f"    ratio batched/pettingzoo, same entry: {same:.1f}x")
    print(f"    ratio shipped batched / previous pettingzoo default: {before:.1f}x (target >= 6x)")


def eval_seconds(backend: str, episodes: int, copies: int) -> float:
    from stable_baselines3 import PPO

    venv = sb3_robust_cl.make_vec_env(
        "simple_spread_v3", copies, seed=0, agent_ids=True, backend=backend
    )
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [128, 128]}, device="cpu", seed=0)
    start = time.perf_counter()
    stats = evaluate_games(model, venv, episodes)
    assert stats.n_episodes == episodes
    return time.perf_counter() - start


def bench_eval(rounds: int, episodes: int) -> None:
    setups = {"pettingzoo": 50, "batched": 200}
    times: dict[str, list[float]] = {b: [] for b in setups}
    for r in range(rounds):
        for backend in list(setups)[:: 1 if r % 2 == 0 else -1]:
            times[backend].append(eval_seconds(backend, episodes, setups[backend]))
    pz, batched = np.median(times["pettingzoo"]), np.median(times["batched"])
    print(f"(c) {episodes}-episode navigation evaluation (100-step episodes)")
    print(f"    pettingzoo x50 copies {pz:7.2f} s")
    print(f"    batched   x200 copies {batched:7.2f} s   ratio {pz / batched:.1f}x (target >= 20x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=["env", "ppo", "eval", "all"])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=200, help="(a) steps per measurement")
    parser.add_argument("--ppo-steps", type=int, default=36_864, help="(b) agent-steps per run")
    parser.add_argument("--episodes", type=int, default=1000, help="(c)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.part in ("env", "all"):
        bench_env(args.rounds, args.steps)
    if args.part in ("ppo", "all"):
        bench_ppo(max(2, args.rounds // 2), args.ppo_steps)
    if args.part in ("eval", "all"):
        bench_eval(max(2, args.rounds // 2), args.episodes)


if __name__ == "__main__":
    main()
