"""``sb3-robust-cl train -optimize``: the flags checked, then the search of
:mod:`sb3_robust_cl.run.search` (rl-zoo's ``-optimize``, with Optuna) on the entry they name;
its outputs are listed there."""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_robust_cl.commands.arguments import CliError, check_folder, config_from_args

__all__ = ["run"]


def run(args: argparse.Namespace) -> int:
    """``train -optimize``: search the hyperparameters of the entry ``args`` names."""
    if not args.env:
        raise CliError("train -optimize: --env is required (e.g. --env simple_spread_v3)")
    if args.curriculum:
        raise CliError(
            "train -optimize searches a fixed-noise run's hyperparameters; --curriculum does not "
            "apply: drop it (train the curriculum with the best entry afterwards)"
        )
    if args.algo != "ppo":
        raise CliError(
            f"train -optimize samples PPO's hyperparameters: --algo {args.algo} is not supported"
        )
    from sb3_robust_cl.run.search import STORAGE_SCHEMES, optimize

    if args.storage and args.storage.split("://")[0].split("+")[0] not in STORAGE_SCHEMES:
        raise CliError(
            f"--storage {args.storage!r}: use a database URL Optuna takes "
            f"({', '.join(s + '://' for s in STORAGE_SCHEMES)}), e.g. sqlite:///study.db"
        )
    check_folder(args.log_folder, "-f/--log-folder")
    config = config_from_args(args)
    if args.storage and args.storage.startswith("sqlite:///"):
        folder = Path(args.storage[len("sqlite:///") :]).parent
        if not folder.is_dir():
            raise CliError(f"--storage {args.storage!r}: no folder {str(folder)!r}")
    from sb3_robust_cl.config.zoo import read_entry

    # best.yml keeps the entry's own budget; -n is each trial's
    budget = read_entry(config.algo, config.env, args.conf_file).get("n_timesteps")
    base = {**config.raw, "n_timesteps": budget} if budget is not None else dict(config.raw)
    optimize(
        config.algo,
        config.env,
        base,
        n_trials=args.n_trials,
        n_timesteps=config.n_timesteps,
        n_jobs=args.n_jobs,
        sampler=args.sampler,
        pruner=args.pruner,
        storage=args.storage,
        study_name=args.study_name,
        n_startup_trials=args.n_startup_trials,
        n_evaluations=args.n_evaluations,
        eval_episodes=args.eval_episodes,
        seed=0 if args.seed is None else args.seed,
        output=Path(args.log_folder) / "optimize",
        verbose=args.verbose,
    )
    return 0
