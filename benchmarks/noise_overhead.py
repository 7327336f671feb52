"""Agent-steps per second of make_vec_env("simple_spread_v3", N) with all three kinds of noise
on, against the same without noise, alternating in one run; prints the ratio.

    python benchmarks/noise_overhead.py [--rounds 10] [--steps 300] [--n-envs 64] [--backend batched]
    python benchmarks/noise_overhead.py --ppo [--rounds 4]   # PPO learn, shipped entry

On the batched engine the game is so fast that the noise is a large share of env-only
stepping: ~3,840 truncated-normal samples a step at 64 copies. The noisy env is timed with
both draws of ``noise.sampling`` (they give the same samples): the compiled one (numba) and
numpy's. Measured with ``--rounds 40 --steps 200`` beside a sweep on both cores: 0.868 with
the compiled draw (59 us of noise a step), 0.807 with numpy's (92 us); with idle cores
numpy's gave 0.82 (413 us a step without noise). The env-only target 0.95 is not met: the
compiled draw takes ~12 us of a step, the wrappers' own numpy calls (1-4 us each on this VM)
~45 us (``noise_layers.py`` splits a step by layer). Single runs of 10 rounds vary by +-0.07
here: use ``--rounds 40``, and ``--clock thread`` beside other runs. ``--ppo``
measures what it costs where it matters, in training with the shipped navigation entry.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import sb3_robust_cl

NOISE = {"obs": 0.5, "action": 0.5, "reward": 5.0}


CLOCKS = {"wall": time.perf_counter, "thread": time.thread_time}


def agent_steps_per_second(venv, actions: np.ndarray, steps: int, clock=time.perf_counter) -> float:
    venv.reset()
    start = clock()
    for t in range(steps):
        venv.step(actions[t])
    return steps * venv.num_envs / (clock() - start)


def ppo_speed(noise: dict, steps: int) -> float:
    import torch

    from sb3_robust_cl.config.zoo import load_config
    from sb3_robust_cl.run.envs import build_env

    torch.set_num_threads(1)
    config = load_config("ppo", "simple_spread_v3", hyperparams={"noise": noise})
    env = build_env(config, seed=0)
    model = config.algo_class(
        config.policy, env, seed=0, verbose=0, device="cpu", **config.algo_kwargs
    )
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--n-envs", type=int, default=64, help="game copies (the shipped entry's)")
    parser.add_argument("--backend", default="batched", choices=["batched", "pettingzoo"])
    parser.add_argument(
        "--clock",
        default="wall",
        choices=sorted(CLOCKS),
        help="wall time, or this thread's CPU time (steadier beside other runs on the cores)",
    )
    parser.add_argument("--ppo", action="store_true", help="PPO learn instead of env stepping")
    parser.add_argument("--ppo-steps", type=int, default=36_864)
    args = parser.parse_args()
    if args.ppo:
        ppo: dict[str, list[float]] = {"clean": [], "noisy": []}
        for r in range(args.rounds):
            for name in ("clean", "noisy")[:: 1 if r % 2 == 0 else -1]:
                ppo[name].append(ppo_speed(NOISE if name == "noisy" else {}, args.ppo_steps))
        clean_speed, noisy_speed = np.median(ppo["clean"]), np.median(ppo["noisy"])
        print(f"PPO learn, shipped simple_spread_v3 entry, {args.ppo_steps:,} agent-steps")
        print(f"no noise:        {clean_speed:9.0f} agent-steps/s (median of {args.rounds})")
        print(f"all three noise: {noisy_speed:9.0f} agent-steps/s  {NOISE}")
        print(f"ratio noisy/clean: {noisy_speed / clean_speed:.3f} (target >= 0.97)")
        return
    from sb3_robust_cl.noise.compiled import compiled_block_draw, use_compiled

    compiled = compiled_block_draw(np.random.default_rng(0)) is not None
    kwargs = {"seed": 0, "backend": args.backend}
    clean = sb3_robust_cl.make_vec_env("simple_spread_v3", args.n_envs, **kwargs)
    noisy = sb3_robust_cl.make_vec_env("simple_spread_v3", args.n_envs, noise=NOISE, **kwargs)
    actions = np.random.default_rng(0).integers(0, 5, (args.steps, clean.num_envs))
    # the same noisy env with the compiled draw and with numpy's (the same samples)
    draws = ("compiled", "numpy") if compiled else ("numpy",)
    speeds: dict[str, list[float]] = {name: [] for name in ("clean", *draws)}
    for r in range(args.rounds):
        names = list(speeds)[:: 1 if r % 2 == 0 else -1]
        for name in names:
            use_compiled(name != "numpy")
            speeds[name].append(
                agent_steps_per_second(
                    clean if name == "clean" else noisy, actions, args.steps, CLOCKS[args.clock]
                )
            )
    use_compiled(True)
    clean_speed = np.median(speeds["clean"])
    print(f"{args.backend}, {args.n_envs} copies of simple_spread_v3, {args.clock} clock")
    print(f"no noise:        {clean_speed:9.0f} agent-steps/s (median of {args.rounds})")
    for name in draws:
        noisy_speed = np.median(speeds[name])
        step_us = 1e6 * noisy.num_envs * (1 / noisy_speed - 1 / clean_speed)
        print(
            f"all three noise, {name} draw: {noisy_speed:9.0f} agent-steps/s, ratio noisy/clean "
            f"{noisy_speed / clean_speed:.3f} (env-only target >= 0.95), noise {step_us:.0f} us a step"
        )
    if not compiled:
        print("(numba is not installed: the compiled draw is not there; pip install numba)")


if __name__ == "__main__":
    main()
