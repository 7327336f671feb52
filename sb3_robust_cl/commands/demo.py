"""``sb3-robust-cl demo``: a short lookahead curriculum on cooperative navigation.

A smaller game than the paper's (2 agents, 2 landmarks, 50-step episodes) so that PPO masters
the noise-free level within a minute on 2 cores (batched engine); then observation noise rises
in steps of 0.1, with SkipAhead, until a level cannot be mastered within the patience or the
budget ends. A level counts as mastered when a 50-episode evaluation beats 0.9 and a
200-episode confirmation agrees.
It prints the levels mastered and where the model and TensorBoard logs are.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_robust_cl.commands.arguments import PROG, add_verbose, check_folder, positive_int

__all__ = ["DEMO_TIMESTEPS", "EXAMPLE", "SUMMARY", "add_arguments", "run", "run_demo"]

SUMMARY = "a short curriculum on cooperative navigation"
EXAMPLE = f"{PROG} demo"
DEMO_TIMESTEPS = 1_500_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``demo``'s flags."""
    parser.add_argument("-f", "--log-folder", default="logs", help="where the run goes")
    parser.add_argument(
        "-n", "--n-timesteps", type=positive_int, default=None, help="agent-steps; none: 1,500,000"
    )
    add_verbose(parser)


def run_demo(
    log_folder: str | Path = "logs", *, n_timesteps: int | None = None, seed: int = 0
) -> None:
    """Train the demo curriculum into ``log_folder`` and evaluate the result."""
    from sb3_robust_cl.config.zoo import load_config
    from sb3_robust_cl.run.evaluation import evaluate_run
    from sb3_robust_cl.run.training import train

    steps = int(n_timesteps or DEMO_TIMESTEPS)
    config = load_config(
        "ppo",
        "simple_spread_v3",
        hyperparams={
            "n_timesteps": steps,
            # the reduced game learns fastest with the earlier, smaller updates
            "n_envs": 16,
            "n_steps": 128,
            "batch_size": 1024,  # 32 sub-envs x 128 steps = 4 minibatches
            "learning_rate": 7e-4,
            "ent_coef": 0.0,
            "normalize": False,
            "critic": "local",  # the 2-agent game masters without the centralized critic
            "curriculum": {
                "kinds": {"obs": {"step": 0.1, "limit": 2.0}},
                "threshold": 0.9,
                "skip_ahead": True,
                "eval_freq": 40_000,
                "n_eval_episodes": 50,
                "probe_episodes": 50,
                "confirm_episodes": 200,  # a level counts once 200 more episodes agree
                "patience": 15,
            },
        },
        env_kwargs={"N": 2, "max_cycles": 50},
    )
    log_folder = Path(log_folder)
    print(
        f"demo: lookahead curriculum on observation noise, cooperative navigation (N=2), {steps:,} agent-steps"
    )
    result = train(
        config,
        log_folder=log_folder,
        tensorboard_log=log_folder / "tensorboard",
        seed=seed,
        eval_freq=0,
        progress=True,
        curriculum_kinds=["obs"],
        skip_ahead=True,
        args={"command": "demo", "n_timesteps": steps, "seed": seed},
    )
    mastered = (result.mastered or {}).get("obs")
    print(
        f"levels mastered: obs {mastered if mastered is not None else 'none (level 0 not yet mastered)'}"
    )
    levels = sorted({0.0, *([mastered] if mastered else []), round((mastered or 0.0) + 0.2, 10)})
    evaluate_run(  # the demo's result is this model: its table is the run's evaluation.*
        result.mastered_model_path or result.model_path,
        {"obs": levels},
        n_episodes=100,
        seed=1,
        output=result.run_dir,
    )
    print(f"model: {result.model_path}")
    print(f"curriculum checkpoints and state: {result.run_dir / 'curriculum'}")
    print(f"TensorBoard: tensorboard --logdir {result.tensorboard_dir}")


def run(args: argparse.Namespace) -> int:

    check_folder(args.log_folder, "-f/--log-folder")
    run_demo(args.log_folder, n_timesteps=args.n_timesteps)
    return 0
