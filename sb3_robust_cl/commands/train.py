"""``sb3-robust-cl train``: one run from a zoo entry, with fixed noise or a curriculum, or
``--resume`` of a saved run with its own settings (``-optimize``: a hyperparameter search,
:mod:`sb3_robust_cl.commands.optimize`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sb3_robust_cl.commands.arguments import (
    PROG,
    CliError,
    add_trust_flags,
    add_verbose,
    check_folder,
    command_parser,
    config_from_args,
    finite,
    integer,
    positive_int,
    seed,
)

__all__ = ["EXAMPLE", "RESUME_MAY_CHANGE", "SUMMARY", "add_arguments", "run"]

SUMMARY = "train from a zoo YAML entry (fixed noise or curriculum)"
EXAMPLE = f"{PROG} train --env simple_spread_v3 --curriculum obs --skip-ahead -tb logs/tb"

#: ``train --resume`` flags that may differ from the saved run's; any other must match it.
RESUME_MAY_CHANGE = (
    "n_timesteps",
    "progress",
    "verbose",
    "save_freq",
    "save_minutes",
    "trust_pickle",
    "trust_code",  # trust is the command line's, never a saved file's
    "tensorboard_log",  # where the resumed run logs, when given
)
#: of those, the ones that keep the saved run's value when the flag is left out
KEPT_UNLESS_GIVEN = ("n_timesteps", "tensorboard_log")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``train``'s flags: rl-zoo's names where rl-zoo has the flag."""
    from sb3_robust_cl.config.checks import ALGOS
    from sb3_robust_cl.noise.registry import NOISE_KINDS
    from sb3_robust_cl.run.cadence import DEFAULT_EVAL_FREQ, DEFAULT_SAVE_FREQ, DEFAULT_SAVE_MINUTES

    parser.add_argument(
        "--algo",
        default="ppo",
        type=str.lower,
        choices=ALGOS,
        help="algorithm (zoo_configs/ has ppo and a2c entries; the others need your own -conf)",
    )
    parser.add_argument("--env", help="game id or paper alias, e.g. simple_spread_v3 or cn")
    parser.add_argument(
        "-n",
        "--n-timesteps",
        type=positive_int,
        default=None,
        help="agent-steps, a positive integer; none: the entry's",
    )
    parser.add_argument(
        "-f", "--log-folder", default="logs", help="runs go to LOG_FOLDER/<algo>/<env>_<N>/"
    )
    parser.add_argument(
        "-tb", "--tensorboard-log", default="", help="TensorBoard folder; empty: none"
    )
    parser.add_argument("--seed", type=seed, default=None, help="seed; none: a random one, saved")
    parser.add_argument(
        "-conf", "--conf-file", default=None, help="zoo YAML; none: zoo_configs/<algo>.yml"
    )
    parser.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override entry keys, e.g. n_envs:32 learning_rate:lin_3e-4",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override game options, e.g. N:2 max_cycles:50 backend:pettingzoo",
    )
    parser.add_argument(
        "--eval-env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="game options of the evaluation env only, over --env-kwargs (e.g. "
        "success_rule:final max_cycles:50); they must keep the spaces",
    )
    parser.add_argument(
        "-i",
        "--trained-agent",
        default="",
        metavar="MODEL.zip",
        help="start from this model's weights (a .zip of a run of this project, read without "
        "unpickling; its run's VecNormalize statistics come with it); a new run with this "
        "command's settings and budget",
    )
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help=f"agent-steps between evaluations, the plain ones and the curriculum's; none: "
        f"{DEFAULT_EVAL_FREQ}, and the curriculum block's eval_freq for the curriculum; -1 "
        "turns the plain evaluations off",
    )
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=100, help="game episodes per evaluation"
    )
    parser.add_argument(
        "--save-freq",
        type=integer,
        default=-1,
        help="keep a numbered checkpoint rl_model_<steps>_steps.zip every SAVE_FREQ "
        "agent-steps (rl-zoo's; 0 or less: none). <env>.zip, its statistics and the "
        "curriculum state are saved at the same cadence (every "
        f"{DEFAULT_SAVE_FREQ} agent-steps without this flag) or every --save-minutes, "
        "whichever comes first",
    )
    parser.add_argument(
        "--save-minutes",
        type=finite,
        default=DEFAULT_SAVE_MINUTES,
        help="minutes between the same saves, whichever comes first; 0: only by steps",
    )
    parser.add_argument(
        "--monitor-csv",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="write the training episodes to RUN/monitor.csv in SB3's Monitor format, as "
        "rl-zoo runs have it (rl_zoo3.plots.plot_train and SB3's load_results read it); "
        "on unless --no-monitor-csv",
    )
    parser.add_argument("--progress", action="store_true", help="show a progress bar")
    parser.add_argument(
        "--noise",
        nargs="+",
        default=[],
        metavar="KIND=LEVEL",
        help="fixed levels: obs=0.5 action=0.2 reward=10",
    )
    parser.add_argument(
        "--curriculum",
        nargs="+",
        default=None,
        metavar="KIND",
        help=f"run the lookahead curriculum over these kinds ({', '.join(NOISE_KINDS)})",
    )
    parser.add_argument(
        "--skip-ahead",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="SkipAhead after each mastered level; none: the entry's curriculum.skip_ahead",
    )
    parser.add_argument(
        "--resume", default=None, metavar="RUN_DIR", help="continue an interrupted run"
    )
    add_trust_flags(parser)
    add_verbose(parser)
    search = parser.add_argument_group("hyperparameter search (rl-zoo's -optimize, with Optuna)")
    search.add_argument(
        "-optimize",
        "--optimize-hyperparameters",
        dest="optimize",
        action="store_true",
        help="search PPO's hyperparameters instead of training once; -n is each trial's budget",
    )
    search.add_argument("--n-trials", type=int, default=10, help="trials to run now")
    search.add_argument("--n-jobs", type=int, default=1, help="trials in parallel")
    search.add_argument(
        "--sampler", default="tpe", choices=["tpe", "random"], help="Optuna sampler"
    )
    search.add_argument(
        "--pruner", default="median", choices=["median", "none"], help="Optuna pruner"
    )
    search.add_argument(
        "--storage", default=None, help="Optuna storage, e.g. sqlite:///study.db (resumable)"
    )
    search.add_argument("--study-name", default=None, help="none: <env>_<algo>")
    search.add_argument(
        "--n-startup-trials", type=int, default=5, help="random trials before TPE and pruning"
    )
    search.add_argument(
        "--n-evaluations", type=int, default=4, help="intermediate evaluations per trial"
    )


def run(args: argparse.Namespace) -> int:
    """Train (or resume) the run ``args`` names, or (``-optimize``) search hyperparameters."""
    if args.optimize:
        return _optimize(args)
    from sb3_robust_cl.run.cadence import DEFAULT_SAVE_FREQ
    from sb3_robust_cl.run.training import train

    if args.resume and args.trained_agent:
        raise CliError(
            "train: --resume continues a run from its own model; -i/--trained-agent starts a "
            "new run from another's: drop one"
        )
    if args.resume:
        args = _resume_args(args)
    if not args.env:
        raise CliError("train: --env is required (e.g. --env simple_spread_v3)")
    if args.skip_ahead and not args.curriculum:
        raise CliError("train: --skip-ahead is a curriculum option: add --curriculum KIND ...")
    curriculum_noise = sorted(
        set(args.curriculum or []) & {item.split("=")[0] for item in args.noise or []}
    )
    if curriculum_noise:
        kind = curriculum_noise[0]
        raise CliError(
            f"train: --noise {kind}=... and --curriculum {kind}: the curriculum sets the {kind} "
            f"level itself; drop one"
        )
    trained_agent = None
    if args.trained_agent and not args.resume:
        trained_agent = Path(args.trained_agent)
        if trained_agent.suffix != ".zip" or not trained_agent.is_file():
            what = "is not a .zip" if trained_agent.is_file() else "not found"
            raise CliError(
                f"train: -i/--trained-agent {args.trained_agent!r}: {what}; name a saved model "
                "zip (e.g. logs/ppo/simple_spread_v3_1/simple_spread_v3.zip)"
            )
    if not args.resume:
        check_folder(args.log_folder, "-f/--log-folder")
    if args.tensorboard_log:
        check_folder(args.tensorboard_log, "-tb/--tensorboard-log")
    config = _resumed_config(args) if args.resume else config_from_args(args)
    eval_config = None
    if args.eval_env_kwargs:
        try:
            eval_config = config_from_args(args, eval_env_kwargs=args.eval_env_kwargs)
        except ValueError as error:  # a game option only the evaluation env is given
            raise ValueError(f"--eval-env-kwargs: {error}") from None
    result = train(
        config,
        log_folder=args.log_folder,
        tensorboard_log=args.tensorboard_log or None,
        seed=args.seed,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        progress=args.progress,
        curriculum_kinds=args.curriculum,
        skip_ahead=args.skip_ahead,
        resume=args.resume,
        args={k: v for k, v in vars(args).items() if k != "command"},
        verbose=args.verbose,
        save_freq=args.save_freq if args.save_freq > 0 else DEFAULT_SAVE_FREQ,
        save_minutes=args.save_minutes,
        checkpoint_freq=args.save_freq,
        init_model=trained_agent,
        eval_config=eval_config,
        monitor_csv=args.monitor_csv is not False,  # on by default, as rl-zoo runs
        trust_pickle=args.trust_pickle,
    )
    _print_result(result)
    return 130 if result.interrupted else 0


def _same(key: str, given: Any, saved: Any) -> bool:
    if key == "env" and given and saved:
        from sb3_robust_cl.envs.games import get_game

        return get_game(str(given)).id == get_game(str(saved)).id
    if isinstance(given, (list, tuple)) and isinstance(saved, (list, tuple)):
        return list(given) == list(saved)
    return given == saved


def _optimize(args: argparse.Namespace) -> int:
    """``train -optimize``: refuse the flags that only mean something for one run, then
    search."""
    given = [
        flag
        for flag, value in (
            ("-i/--trained-agent", args.trained_agent),
            ("--eval-env-kwargs", args.eval_env_kwargs),
            ("--save-freq", args.save_freq > 0),
            ("--monitor-csv", args.monitor_csv),
        )
        if value
    ]
    if given:
        raise CliError(
            f"train -optimize: {', '.join(given)} apply to one training run, not to a "
            "search's trials: drop them (use them when training the best entry)"
        )
    from sb3_robust_cl.commands import optimize

    return optimize.run(args)


def _resumed_config(args: argparse.Namespace) -> Any:
    """The resumed run's config from its ``-conf`` entry as the file is now (a changed entry
    trains on, as rl-zoo's ``-i`` does), said out loud when it differs from the run's own
    ``<env>/config.yml``; from that saved config when the file is gone (moved, or resumed
    from another folder)."""
    from sb3_robust_cl.config.yaml_files import load_yaml_file
    from sb3_robust_cl.config.zoo import build_config
    from sb3_robust_cl.run.layout import CONFIG_FILE
    from sb3_robust_cl.run.training import as_saved_yaml

    files = list(Path(args.resume).glob(f"*/{CONFIG_FILE}"))
    saved = load_yaml_file(files[0], "run config") if len(files) == 1 else None
    if not isinstance(saved, dict) or "algo" not in saved or "env" not in saved:
        return config_from_args(args)  # an older run folder: its entry as the file is now
    algo, env = saved.pop("algo"), saved.pop("env")
    if args.conf_file is not None and not Path(args.conf_file).is_file():
        print(
            f"train --resume: the run's -conf file {args.conf_file!r} is gone; resuming with "
            f"the settings it trained with ({files[0]})"
        )
        budget = {} if args.n_timesteps is None else {"n_timesteps": args.n_timesteps}
        return build_config(algo, env, saved, hyperparams=budget)
    config = config_from_args(args)
    changed = sorted(
        key
        for key in set(saved) | set(config.raw)
        if key != "n_timesteps" and saved.get(key) != as_saved_yaml(config.raw.get(key))
    )
    if changed:
        print(
            f"warning: the entry for {env} changed since the run started ({', '.join(changed)}; "
            f"it trained with {files[0]}): the resumed run trains with the entry as it is now"
        )
    return config


def _logged_there(run_dir: Path, env: str, algo: str, tb_dir: Path) -> bool:
    """Whether the run in ``run_dir`` logged to a TensorBoard folder of ``tb_dir``: the one it
    recorded is there, and names this run as its own (so a crafted ``args.yml`` cannot send a
    resume's writes into another run's folder)."""
    from sb3_robust_cl.run.training import recorded_tensorboard_run, tensorboard_owner

    folder = recorded_tensorboard_run(run_dir, env, algo, tb_dir)
    owner = tensorboard_owner(folder) if folder is not None else None
    return owner is not None and owner.resolve() == run_dir.resolve()


def _resume_args(args: argparse.Namespace) -> argparse.Namespace:
    """The saved run's arguments; a flag given now must agree with them (except
    :data:`RESUME_MAY_CHANGE`, e.g. ``-n`` to extend the budget)."""
    from sb3_robust_cl.config.yaml_files import load_yaml_file

    run_dir = Path(args.resume)
    files = list(run_dir.glob("*/args.yml")) if run_dir.is_dir() else []
    if len(files) != 1:
        raise CliError(
            f"--resume {str(run_dir)!r}: not a run folder (expected one <env>/args.yml inside)"
        )
    try:
        saved = load_yaml_file(files[0], "run arguments") or {}
    except ValueError as error:
        raise CliError(f"--resume {str(run_dir)!r}: {error}") from None
    if not isinstance(saved, dict):
        raise CliError(f"--resume {str(run_dir)!r}: {str(files[0])!r} is not a run's arguments")
    parser = command_parser(add_arguments)
    defaults = vars(parser.parse_args([]))
    flags = {a.dest: a.option_strings[-1] for a in parser._actions if a.option_strings}
    clashes = []
    for key, value in vars(args).items():
        if key in (*RESUME_MAY_CHANGE, "resume", "command") or key not in saved:
            continue
        if _same(key, value, defaults.get(key)) or _same(key, value, saved[key]):
            continue
        shown = " ".join(map(str, value)) if isinstance(value, list) else value
        was = " ".join(map(str, saved[key])) if isinstance(saved[key], list) else saved[key]
        clashes.append(f"{flags.get(key, key)} {shown} (the run has {was})")
    if clashes:
        raise CliError(
            f"--resume {str(run_dir)!r}: {'; '.join(clashes)}: a run resumes with its own "
            "settings; drop the flag(s), or start a new run"
        )
    merged = argparse.Namespace(
        **{**vars(args), **{k: v for k, v in saved.items() if k in vars(args)}}
    )
    merged.resume = str(run_dir)
    saved_tb = saved.get("tensorboard_log")
    if saved_tb and not args.tensorboard_log:
        # a folder the run's own file names: followed only where this run already logged
        from sb3_robust_cl.envs.games import get_game

        try:
            env_id = get_game(str(saved.get("env"))).id
        except ValueError:
            env_id = None
        algo = str(saved.get("algo") or "ppo")
        tb_dir = Path(str(saved_tb)) / str(env_id)
        if env_id is None or not _logged_there(run_dir, env_id, algo, tb_dir):
            raise CliError(
                f"--resume {str(run_dir)!r}: its args.yml names the TensorBoard folder "
                f"{str(saved_tb)!r}, which holds no logs of this run; pass -tb to say where "
                "the resumed run logs"
            )
    for key in RESUME_MAY_CHANGE:  # these are the command's now
        if key not in KEPT_UNLESS_GIVEN or getattr(args, key):
            setattr(merged, key, getattr(args, key))
    if isinstance(merged.n_timesteps, bool) or not isinstance(merged.n_timesteps, int):
        merged.n_timesteps = None
    elif merged.n_timesteps < 1:  # older versions saved -1 for "the entry's"
        merged.n_timesteps = None
    return merged


def _print_result(result: Any) -> None:
    from rich.console import Console

    console = Console()
    state = "interrupted; saved" if result.interrupted else "done"
    console.print(f"[bold]{state}[/bold]: model {result.model_path}")
    if result.mastered is not None:
        levels = ", ".join(f"{k} {'none' if v is None else v}" for k, v in result.mastered.items())
        console.print(f"levels mastered: {levels}")
        console.print(f"curriculum checkpoints and state: {result.run_dir / 'curriculum'}")
    if result.final_eval:
        e = result.final_eval
        console.print(
            f"final evaluation: success {e['success_mean']:.3f} +- {e['success_std']:.3f} "
            f"over {e['episodes']} episodes, true return {e['return_mean']:.2f}"
        )
    if result.tensorboard_dir:
        console.print(f"TensorBoard: tensorboard --logdir {result.tensorboard_dir}")
