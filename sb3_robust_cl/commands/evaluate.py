"""``sb3-robust-cl evaluate``: a saved model at fixed noise levels, over whole game episodes."""

from __future__ import annotations

import argparse

from sb3_robust_cl.commands.arguments import (
    PROG,
    add_action_choice,
    add_model_choice,
    add_trust_flags,
    add_verbose,
    check_folder,
    key_values,
    parse_noise_levels,
    positive_int,
    refuse_training_only,
    seed,
)

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run"]

SUMMARY = "evaluate a saved model over game episodes and noise levels"
EXAMPLE = f"{PROG} evaluate logs/ppo/simple_spread_v3_1 --n-episodes 1000 --noise obs=0,0.25,0.5"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``evaluate``'s flags."""
    parser.add_argument("model", help="a saved .zip or a run folder")
    parser.add_argument(
        "--n-episodes", type=positive_int, default=1000, help="game episodes per level"
    )
    parser.add_argument(
        "--noise",
        nargs="+",
        default=[],
        metavar="KIND=L1,L2",
        help="levels to evaluate at, a grid: obs=0,0.25,0.5 action=0.1",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of the evaluation episodes")
    parser.add_argument(
        "--n-envs", type=positive_int, default=200, help="game copies stepped at once"
    )
    add_model_choice(parser, "evaluate")
    add_action_choice(parser, stochastic_help="sampled actions")
    parser.add_argument(
        "--success-rule",
        choices=("held", "any", "final"),
        default=None,
        help="the rule is_success reports; none: the run's",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override game options of the run",
    )
    parser.add_argument(
        "-o",
        "--output",
        default=None,
        help="folder for evaluation.csv/.json; none: the run folder",
    )
    add_trust_flags(parser)
    add_verbose(parser)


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
