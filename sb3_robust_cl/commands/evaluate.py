"""``sb3-robust-cl evaluate``: a saved model at fixed noise levels, over whole game episodes."""

from __future__ import annotations

import argparse

from sb3_robust_cl.commands.arguments import (
    check_folder,
    key_values,
    parse_noise_levels,
    refuse_training_only,
)

__all__ = ["run"]


def run(args: argparse.Namespace) -> int:
    from sb3_robust_cl.run.evaluation import evaluate_run
    from sb3_robust_cl.run.layout import select_model

    levels = parse_noise_levels(args.noise, many=True)
    refuse_training_only(levels, "evaluate")
    if args.output is not None:
        check_folder(args.output, "-o/--output")
    model = select_model(
        args.model,
        load_best=args.load_best,
        load_checkpoint=args.load_checkpoint,
        load_last_checkpoint=args.load_last_checkpoint,
    )
    evaluate_run(
        model,
        levels,
        n_episodes=args.n_episodes,
        seed=args.seed,
        n_envs=args.n_envs,
        deterministic=args.deterministic,
        success_rule=args.success_rule,
        env_kwargs=key_values(args.env_kwargs, "--env-kwargs"),
        output=args.output,
        trust_pickle=args.trust_pickle,
    )
    return 0
