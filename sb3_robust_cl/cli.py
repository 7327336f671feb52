"""``sb3-robust-cl``: train, evaluate, demo, sweep, report.

Bad input is one line on stderr and exit code 2, checked before anything is built or written;
another failure is one line and exit code 1 (``--verbose 2`` adds the traceback); Ctrl-C or
SIGTERM saves what there is and exits with 130.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import sys
import tempfile
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import yaml

__all__ = ["main"]

PROG = "sb3-robust-cl"
#: ``train --resume`` flags that may differ from the saved run's; any other must match it.
RESUME_MAY_CHANGE = (
    "n_timesteps",
    "progress",
    "verbose",
    "save_freq",
    "save_minutes",
    "trust_pickle",
)


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise CliError(f"{self.prog}: {message} (see {self.prog} --help)")


def _positive_int(text: str) -> int:
    """An integer >= 1 (``1e6`` is accepted for ``1000000``)."""
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if not math.isfinite(number) or number != int(number) or number < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return int(number)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**31 - 1], got {text!r}")
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def check_folder(path: str | Path, flag: str) -> Path:
    """A folder that exists or can be made: not a file, not below a file, writable. Checked
    by making (and removing) an empty folder in its nearest existing parent, so nothing is
    left behind."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise CliError(f"{flag} {str(path)!r} is a file, not a folder: name a folder")
    probe = folder if folder.exists() else folder.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise CliError(
            f"{flag} {str(path)!r}: {str(probe)!r} is a file, so no folder can be made in it"
        )
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{PROG}-check-", dir=probe))
    except OSError as error:
        raise CliError(
            f"{flag} {str(path)!r}: cannot make a folder in {str(probe)!r} ({error.strerror})"
        ) from None
    return folder


def _key_values(values: Sequence[str], flag: str) -> dict[str, Any]:
    """rl-zoo's ``key:value`` pairs (values parsed as safe Python literals)."""
    from sb3_robust_cl.config.zoo import parse_hyperparam_value

    out = {}
    for item in values:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise CliError(f"{flag} expects key:value pairs, got {item!r}")
        try:
            out[key] = parse_hyperparam_value(text)
        except ValueError as error:
            raise CliError(f"{flag} {item!r}: {error}") from None
    return out


def parse_noise_levels(values: Sequence[str], *, many: bool) -> dict[str, list[float]]:
    """``obs=0.5 action=0.2`` (or, with ``many``, ``obs=0,0.25,0.5``) into levels per kind,
    checked at the door by the one level check
    (:func:`sb3_robust_cl.noise.levels.check_level`), so the message names the flag."""
    from sb3_robust_cl.noise.levels import check_level
    from sb3_robust_cl.noise.registry import get_kind

    out: dict[str, list[float]] = {}
    given: dict[str, str] = {}
    for item in values:
        kind, sep, text = item.partition("=")
        if not sep:
            raise CliError(f"--noise expects kind=level, got {item!r} (e.g. obs=0.5)")
        try:
            get_kind(kind)
        except ValueError as error:
            raise CliError(f"--noise {item!r}: {error}") from None
        if kind in given:
            raise CliError(
                f"--noise gives {kind} twice ({given[kind]} and {item}): give each kind once"
                + (f", with its levels as a list ({kind}=0,0.5)" if many else "")
            )
        given[kind] = item
        levels = []
        for part in text.split(",") if many else [text]:
            try:
                levels.append(check_level(kind, part, f"--noise {item}"))
            except ValueError as error:
                raise CliError(f"{PROG}: error: {error}") from None
        out[kind] = levels
    return out


def _refuse_training_only(levels: Any, verb: str) -> None:
    """Kinds that do not act at evaluation (reward) have no place in evaluating or watching."""
    from sb3_robust_cl.noise.registry import evaluable

    for kind in set(levels) - set(evaluable(levels)):
        raise CliError(
            f"{verb}: {kind} noise is never applied at evaluation; drop {kind}=... from --noise"
        )


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every flag's default in its help; examples kept as written."""


def _verb(sub: Any, name: str, summary: str, example: str) -> argparse.ArgumentParser:
    return sub.add_parser(
        name,
        help=summary,
        description=f"{summary}.\n\nexample:\n  {example}",
        formatter_class=_Formatter,
    )


def build_parser() -> argparse.ArgumentParser:
    from sb3_robust_cl import __version__
    from sb3_robust_cl.config.zoo import ALGOS
    from sb3_robust_cl.noise.registry import NOISE_KINDS
    from sb3_robust_cl.run.training import (
        DEFAULT_EVAL_FREQ,
        DEFAULT_SAVE_FREQ,
        DEFAULT_SAVE_MINUTES,
    )

    verbose = {"type": int, "default": 1, "help": "0 quiet, 1 normal, 2 also tracebacks"}
    trust = {
        "action": "store_true",
        "help": "load pickled files (models, VecNormalize statistics) the unsafe way: "
        "unpickling can run any code, so only for files you trust",
    }
    parser = _Parser(prog=PROG, description=__doc__, formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    train = _verb(
        sub,
        "train",
        "train from a zoo YAML entry (fixed noise or curriculum)",
        f"{PROG} train --env simple_spread_v3 --curriculum obs --skip-ahead -tb logs/tb",
    )
    train.add_argument("--algo", default="ppo", type=str.lower, choices=ALGOS, help="algorithm")
    train.add_argument("--env", help="game id or paper alias, e.g. simple_spread_v3 or cn")
    train.add_argument(
        "-n",
        "--n-timesteps",
        type=_positive_int,
        default=None,
        help="agent-steps, a positive integer; none: the entry's",
    )
    train.add_argument(
        "-f", "--log-folder", default="logs", help="runs go to LOG_FOLDER/<algo>/<env>_<N>/"
    )
    train.add_argument(
        "-tb", "--tensorboard-log", default="", help="TensorBoard folder; empty: none"
    )
    train.add_argument("--seed", type=_seed, default=None, help="seed; none: a random one, saved")
    train.add_argument(
        "-conf", "--conf-file", default=None, help="zoo YAML; none: zoo_configs/<algo>.yml"
    )
    train.add_argument(
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override entry keys, e.g. n_envs:32 learning_rate:lin_3e-4",
    )
    train.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override game options, e.g. N:2 max_cycles:50 backend:pettingzoo",
    )
    train.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help=f"agent-steps between evaluations, the plain ones and the curriculum's; none: "
        f"{DEFAULT_EVAL_FREQ}, and the curriculum block's eval_freq for the curriculum; -1 "
        "turns the plain evaluations off",
    )
    train.add_argument(
        "--eval-episodes", type=_positive_int, default=100, help="game episodes per evaluation"
    )
    train.add_argument(
        "--save-freq",
        type=int,
        default=DEFAULT_SAVE_FREQ,
        help="agent-steps between saves of the model, its statistics and the curriculum "
        "state; -1: only by time",
    )
    train.add_argument(
        "--save-minutes",
        type=_finite,
        default=DEFAULT_SAVE_MINUTES,
        help="minutes between the same saves, whichever comes first; 0: only by steps",
    )
    train.add_argument("--progress", action="store_true", help="show a progress bar")
    train.add_argument(
        "--noise",
        nargs="+",
        default=[],
        metavar="KIND=LEVEL",
        help="fixed levels: obs=0.5 action=0.2 reward=10",
    )
    train.add_argument(
        "--curriculum",
        nargs="+",
        default=None,
        metavar="KIND",
        help=f"run the lookahead curriculum over these kinds ({', '.join(NOISE_KINDS)})",
    )
    train.add_argument(
        "--skip-ahead",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="SkipAhead after each mastered level; none: the entry's curriculum.skip_ahead",
    )
    train.add_argument(
        "--resume", default=None, metavar="RUN_DIR", help="continue an interrupted run"
    )
    train.add_argument("--trust-pickle", **trust)
    train.add_argument(
        "--verbose", type=int, default=1, help="0 quiet, 1 evaluations and events, 2 tracebacks"
    )
    search = train.add_argument_group("hyperparameter search (rl-zoo's -optimize, with Optuna)")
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

    evaluate = _verb(
        sub,
        "evaluate",
        "evaluate a saved model over game episodes and noise levels",
        f"{PROG} evaluate logs/ppo/simple_spread_v3_1 --n-episodes 1000 --noise obs=0,0.25,0.5",
    )
    evaluate.add_argument("model", help="a saved .zip or a run folder")
    evaluate.add_argument(
        "--n-episodes", type=_positive_int, default=1000, help="game episodes per level"
    )
    evaluate.add_argument(
        "--noise",
        nargs="+",
        default=[],
        metavar="KIND=L1,L2",
        help="levels to evaluate at, a grid: obs=0,0.25,0.5 action=0.1",
    )
    evaluate.add_argument("--seed", type=_seed, default=0, help="seed of the evaluation episodes")
    evaluate.add_argument(
        "--n-envs", type=_positive_int, default=200, help="game copies stepped at once"
    )
    group = evaluate.add_mutually_exclusive_group()
    group.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="deterministic actions",
    )
    group.add_argument(
        "--stochastic", dest="deterministic", action="store_false", help="sampled actions"
    )
    evaluate.add_argument(
        "--success-rule",
        choices=("held", "any", "final"),
        default=None,
        help="the rule is_success reports; none: the run's",
    )
    evaluate.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="override game options of the run",
    )
    evaluate.add_argument(
        "-o",
        "--output",
        default=None,
        help="folder for evaluation.csv/.json; none: the run folder",
    )
    evaluate.add_argument("--trust-pickle", **trust)
    evaluate.add_argument("--verbose", **verbose)

    demo = _verb(sub, "demo", "a short curriculum on cooperative navigation", f"{PROG} demo")
    demo.add_argument("-f", "--log-folder", default="logs", help="where the run goes")
    demo.add_argument(
        "-n", "--n-timesteps", type=_positive_int, default=None, help="agent-steps; none: 1,500,000"
    )
    demo.add_argument("--verbose", **verbose)

    sweep = _verb(
        sub,
        "sweep",
        "run a grid of baseline, curriculum and domain-randomisation runs on Ray",
        f"{PROG} sweep zoo_configs/sweeps/smoke.yml -f sweeps/smoke --max-concurrent 2",
    )
    sweep.add_argument("sweep_file", metavar="SWEEP.yml", help="e.g. zoo_configs/sweeps/smoke.yml")
    sweep.add_argument("-f", "--folder", required=True, metavar="DIR", help="results and runs")
    sweep.add_argument("--address", default=None, help="join this Ray cluster; none: local")
    sweep.add_argument(
        "--max-concurrent",
        type=_positive_int,
        default=None,
        metavar="N",
        help="runs at once; none: CPUs",
    )
    sweep.add_argument(
        "--dry-run",
        action="store_true",
        help="check every run (config, envs, model: built once, not trained) and list their state",
    )
    sweep.add_argument("--verbose", **verbose)

    report = _verb(
        sub,
        "report",
        "tables and plots from a sweep folder",
        f"{PROG} report sweeps/smoke -o sweeps/smoke/report",
    )
    report.add_argument("folder", metavar="DIR", help="a sweep folder (sweep -f DIR)")
    report.add_argument("-o", "--output", required=True, metavar="OUT", help="report folder")
    report.add_argument("--verbose", **verbose)

    enjoy = _verb(
        sub,
        "enjoy",
        "watch a trained policy play under noise (GIF/MP4, or per-episode success)",
        f"{PROG} enjoy logs/ppo/simple_spread_v3_1 --noise obs=0.3 --gif obs03.gif "
        "--compare logs/ppo/simple_spread_v3_2",
    )
    enjoy.add_argument("model", metavar="MODEL_OR_RUN", help="a run folder or a .zip inside one")
    enjoy.add_argument("--noise", nargs="*", default=[], metavar="KIND=LEVEL", help="e.g. obs=0.3")
    enjoy.add_argument("--n-episodes", type=_positive_int, default=3, help="episodes to play")
    enjoy.add_argument("--seed", type=_seed, default=0, help="seed of the layouts and the noise")
    output = enjoy.add_mutually_exclusive_group()
    output.add_argument("--gif", default=None, metavar="OUT.gif", help="write a GIF")
    output.add_argument(
        "--mp4", default=None, metavar="OUT.mp4", help="write an MP4 (imageio-ffmpeg)"
    )
    enjoy.add_argument("--fps", type=_positive_int, default=10, help="frames per second")
    enjoy.add_argument(
        "--every", type=_positive_int, default=1, help="draw one step in EVERY (smaller files)"
    )
    enjoy.add_argument(
        "--compare", default=None, metavar="OTHER", help="a second policy, drawn side by side"
    )
    enjoy.add_argument("--trust-pickle", **trust)
    enjoy.add_argument("--verbose", **verbose)

    listing = _verb(sub, "list", "the games, the noise kinds and the zoo entries", f"{PROG} list")
    parser.commands = {  # type: ignore[attr-defined]
        "train": train,
        "evaluate": evaluate,
        "demo": demo,
        "sweep": sweep,
        "report": report,
        "enjoy": enjoy,
        "list": listing,
    }
    return parser


def _run_list(args: argparse.Namespace) -> int:
    from sb3_robust_cl.config.zoo import default_config_path, read_yaml_mapping
    from sb3_robust_cl.envs.games import GAMES
    from sb3_robust_cl.noise.registry import KINDS

    print("games (id: paper name, aliases; agents):")
    for spec in GAMES.values():
        engine = spec.engine(1, 1)
        roles = ", ".join(engine.agent_names)
        print(f"  {spec.id}: {spec.paper_name}, aliases {', '.join(spec.aliases)}; {roles}")
    print("noise kinds (curriculum step; acts at evaluation):")
    for kind in KINDS.values():
        acts = "yes" if kind.acts_at_evaluation else "no (training only)"
        print(f"  {kind.name}: step {kind.step:g}; {acts}")
    folder = default_config_path("ppo").parent
    print(f"zoo entries ({folder}):")
    for path in sorted(folder.glob("*.yml")):
        entries = read_yaml_mapping(path, "config file")
        print(f"  {path.name}: {', '.join(map(str, entries))}")
    print(f"sweep files: {', '.join(p.name for p in sorted((folder / 'sweeps').glob('*.yml')))}")
    return 0


def _run_train(args: argparse.Namespace) -> int:
    from sb3_robust_cl.config.zoo import load_config
    from sb3_robust_cl.run.training import train

    if args.resume:
        args = _resume_args(args)
    if not args.env:
        raise CliError("train: --env is required (e.g. --env simple_spread_v3)")
    if not args.resume:
        check_folder(args.log_folder, "-f/--log-folder")
    if args.tensorboard_log:
        check_folder(args.tensorboard_log, "-tb/--tensorboard-log")
    noise = {k: v[0] for k, v in parse_noise_levels(args.noise, many=False).items()}
    hyperparams = _key_values(args.hyperparams, "--hyperparams")
    if args.n_timesteps is not None:
        hyperparams["n_timesteps"] = args.n_timesteps
    if noise:
        hyperparams["noise"] = {**(_entry_noise(args) or {}), **noise}
    config = load_config(
        args.algo,
        args.env,
        args.conf_file,
        hyperparams=hyperparams,
        env_kwargs=_key_values(args.env_kwargs, "--env-kwargs"),
    )
    if args.optimize:
        return _run_optimize(args, config)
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
        save_freq=args.save_freq,
        save_minutes=args.save_minutes,
        trust_pickle=args.trust_pickle,
    )
    _print_result(result)
    return 130 if result.interrupted else 0


def _entry_noise(args: argparse.Namespace) -> dict | None:
    from sb3_robust_cl.config.zoo import default_config_path, read_yaml
    from sb3_robust_cl.envs.games import get_game

    data = read_yaml(args.conf_file or default_config_path(args.algo))
    entry = data.get(get_game(args.env).id) or {}
    return dict(entry.get("noise") or {}) if isinstance(entry, dict) else None


def _same(key: str, given: Any, saved: Any) -> bool:
    if key == "env" and given and saved:
        from sb3_robust_cl.envs.games import get_game

        return get_game(str(given)).id == get_game(str(saved)).id
    if isinstance(given, (list, tuple)) and isinstance(saved, (list, tuple)):
        return list(given) == list(saved)
    return given == saved


def _resume_args(args: argparse.Namespace) -> argparse.Namespace:
    """The saved run's arguments; a flag given now must agree with them (except
    :data:`RESUME_MAY_CHANGE`, e.g. ``-n`` to extend the budget)."""
    run_dir = Path(args.resume)
    files = list(run_dir.glob("*/args.yml")) if run_dir.is_dir() else []
    if len(files) != 1:
        raise CliError(
            f"--resume {str(run_dir)!r}: not a run folder (expected one <env>/args.yml inside)"
        )
    try:
        saved = yaml.safe_load(files[0].read_text()) or {}
    except yaml.YAMLError:
        saved = None
    if not isinstance(saved, dict):
        raise CliError(f"--resume {str(run_dir)!r}: {str(files[0])!r} is not a run's arguments")
    train_parser = build_parser().commands["train"]  # type: ignore[attr-defined]
    defaults = vars(train_parser.parse_args([]))
    flags = {a.dest: a.option_strings[-1] for a in train_parser._actions if a.option_strings}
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
    for key in RESUME_MAY_CHANGE:  # these are the command's now
        if key != "n_timesteps" or args.n_timesteps is not None:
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


def _run_evaluate(args: argparse.Namespace) -> int:
    from sb3_robust_cl.run.evaluation import evaluate_run

    levels = parse_noise_levels(args.noise, many=True)
    _refuse_training_only(levels, "evaluate")
    if args.output is not None:
        check_folder(args.output, "-o/--output")
    evaluate_run(
        args.model,
        levels,
        n_episodes=args.n_episodes,
        seed=args.seed,
        n_envs=args.n_envs,
        deterministic=args.deterministic,
        success_rule=args.success_rule,
        env_kwargs=_key_values(args.env_kwargs, "--env-kwargs"),
        output=args.output,
        trust_pickle=args.trust_pickle,
    )
    return 0


def _run_demo(args: argparse.Namespace) -> int:
    from sb3_robust_cl.commands.demo import run_demo

    check_folder(args.log_folder, "-f/--log-folder")
    run_demo(args.log_folder, n_timesteps=args.n_timesteps)
    return 0


def _run_sweep(args: argparse.Namespace) -> int:
    from sb3_robust_cl.commands.sweep import check_configs, load_sweep, plan, run_sweep

    check_folder(args.folder, "-f/--folder")
    sweep = load_sweep(args.sweep_file)
    if args.dry_run:
        check_configs(sweep, build=True)
        for run, state in plan(sweep, args.folder):
            print(f"{state:8} {run.run_id}  ({run.budget} agent-steps)")
        return 0
    summary = run_sweep(
        sweep, args.folder, address=args.address, max_concurrent=args.max_concurrent
    )
    return 1 if summary.failed else 0


def _run_report(args: argparse.Namespace) -> int:
    """``report.md`` and its plots are made in a temporary folder inside OUT, then each file
    is fsynced and renamed into OUT: a reader never sees half a report file."""
    from sb3_robust_cl.commands.report import write_report

    if not Path(args.folder).is_dir():
        raise CliError(f"report: sweep folder {args.folder!r} not found")
    out = check_folder(args.output, "-o/--output")
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        write_report(args.folder, staging)
        for path in sorted(staging.iterdir()):
            if path.is_file():
                with open(path, "rb") as handle:
                    os.fsync(handle.fileno())
                os.replace(path, out / path.name)
        dir_fd = os.open(out, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if made and not any(out.iterdir()):
            out.rmdir()
        raise
    shutil.rmtree(staging, ignore_errors=True)
    print(f"written: {out / 'report.md'}")
    return 0


def _run_optimize(args: argparse.Namespace, config: Any) -> int:
    from sb3_robust_cl.commands.optimize import optimize

    if args.storage and args.storage.startswith("sqlite:///"):
        folder = Path(args.storage[len("sqlite:///") :]).parent
        if not folder.is_dir():
            raise CliError(f"--storage {args.storage!r}: no folder {str(folder)!r}")
    optimize(
        config.algo,
        config.env,
        config.raw,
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


def _run_enjoy(args: argparse.Namespace) -> int:
    from sb3_robust_cl.commands.enjoy import load_policy, play, render_frames, write_video

    out = args.gif or args.mp4
    if out is not None and not Path(out).parent.is_dir():
        raise CliError(f"no folder {str(Path(out).parent)!r} for {out!r}: create it first")
    if out is not None and Path(out).is_dir():
        raise CliError(f"{out!r} is a folder: name the file to write")
    noise = {k: v[0] for k, v in parse_noise_levels(args.noise, many=False).items()}
    _refuse_training_only(noise, "enjoy")
    policies = [load_policy(args.model, trust_pickle=args.trust_pickle)]
    if args.compare:
        policies.append(load_policy(args.compare, trust_pickle=args.trust_pickle))
    runs = [(p.name, play(p, noise, args.n_episodes, args.seed)) for p in policies]
    for name, episodes in runs:
        for e, episode in enumerate(episodes, 1):
            outcome = "success" if episode.success else "failure"
            print(f"{name} episode {e}: {outcome}, true return {episode.true_return:.2f}")
    if out is not None:
        config = policies[0].config
        frames = render_frames(
            runs,
            config.env,
            noise,
            hold_steps=int(config.env_kwargs.get("hold_steps", 10)),
            every=args.every,
        )
        print(f"written: {write_video(frames, out, args.fps)} ({len(frames)} frames)")
    return 0


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    verbose = 1
    previous = None
    try:
        args = parser.parse_args(argv)
        verbose = getattr(args, "verbose", 1)
        try:  # SIGTERM is Ctrl-C: runs save, sweeps shut their Ray down
            previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        except ValueError:  # not the main thread
            previous = None
        handler = {
            "train": _run_train,
            "evaluate": _run_evaluate,
            "demo": _run_demo,
            "sweep": _run_sweep,
            "report": _run_report,
            "enjoy": _run_enjoy,
            "list": _run_list,
        }[args.command]
        return handler(args)
    except CliError as error:
        print(str(error), file=sys.stderr)
        return 2
    except ValueError as error:
        if verbose >= 2:
            traceback.print_exc()
        print(f"{PROG}: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug or the machine (disk full, ...): one line, exit 1
        if verbose >= 2:
            traceback.print_exc()
        text = " ".join(str(error).split())[:300]
        hint = "" if verbose >= 2 else " (--verbose 2 prints the traceback)"
        print(f"{PROG}: {type(error).__name__}: {text}{hint}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
