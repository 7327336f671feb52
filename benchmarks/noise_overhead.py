"""Agent-steps per second of make_vec_env("simple_spread_v3", 8) with all three kinds of noise
on, against the same without noise, alternating in one run; prints the ratio.

    python benchmarks/noise_overhead.py [--rounds 10] [--steps 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import sb3_robust_cl

NOISE = {"obs": 0.5, "action": 0.5, "reward": 5.0}


def agent_steps_per_second(venv, actions: np.ndarray, steps: int) -> float:
    venv.reset()
    start = time.perf_counter()
    for t in range(steps):
        venv.step(actions[t])
    return steps * venv.num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    clean = sb3_robust_cl.make_vec_env("simple_spread_v3", 8, seed=0)
    noisy = sb3_robust_cl.make_vec_env("simple_spread_v3", 8, seed=0, noise=NOISE)
    actions = np.random.default_rng(0).integers(0, 5, (args.steps, clean.num_envs))
    speeds: dict[str, list[float]] = {"clean": [], "noisy": []}
    for r in range(args.rounds):
        order = (
            (("clean", clean), ("noisy", noisy))
            if r % 2 == 0
            else (("noisy", noisy), ("clean", clean))
        )
        for name, venv in order:
            speeds[name].append(agent_steps_per_second(venv, actions, args.steps))
    clean_speed, noisy_speed = np.median(speeds["clean"]), np.median(speeds["noisy"])
    print(f"no noise:        {clean_speed:9.0f} agent-steps/s (median of {args.rounds})")
    print(f"all three noise: {noisy_speed:9.0f} agent-steps/s  {NOISE}")
    print(f"ratio noisy/clean: {noisy_speed / clean_speed:.3f} (target >= 0.97)")


if __name__ == "__main__":
    main()
