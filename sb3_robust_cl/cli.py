"""sb3-robust-cl: shared-policy SB3 training on multi-agent games that stays robust to noisy
rewards, observations and actions (train, evaluate, enjoy, demo, sweep, report, list).

Bad input is one line on stderr and exit code 2, checked before anything is built or written;
another failure is one line and exit code 1 (--verbose 2 adds the traceback); Ctrl-C or
SIGTERM saves what there is and exits with 130.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from sb3_robust_cl.commands.arguments import PROG, CliError
from sb3_robust_cl.config.code import trusted_code
from sb3_robust_cl.envs.games.mpe2_versions import UnsupportedMPE2Error

__all__ = ["main"]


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


def _int(text: str) -> int:
    """An integer (``1e5`` is accepted for ``100000``)."""
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not math.isfinite(number) or number != int(number):
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}")
    return int(number)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every flag's default in its help where it says something (not for required flags,
    switches, or flags whose default is "none"); examples kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            action.required
            or action.default in (None, argparse.SUPPRESS, [])
            or isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
            or "%(default)" in text
        ):
            return text
        return super()._get_help_string(action)


def _add_model_choice(parser: argparse.ArgumentParser, verb: str) -> None:
    """rl-zoo's --load-best / --load-checkpoint N / --load-last-checkpoint: which model of a
    run folder the command ``verb`` s (``run.layout.select_model``)."""
    pick = parser.add_mutually_exclusive_group()
    pick.add_argument(
        "--load-best",
        action="store_true",
        help=f"{verb} the run folder's best_model.zip (best evaluation) instead of <env>.zip",
    )
    pick.add_argument(
        "--load-checkpoint",
        type=_positive_int,
        default=None,
        metavar="N",
        help=f"{verb} the run folder's numbered checkpoint rl_model_N_steps.zip (train "
        "--save-freq)",
    )
    pick.add_argument(
        "--load-last-checkpoint",
        action="store_true",
        help=f"{verb} the run folder's newest numbered checkpoint",
    )


def _add_action_choice(parser: argparse.ArgumentParser, *, stochastic_help: str) -> None:
    """``--deterministic`` (the default) or ``--stochastic``, into ``args.deterministic``."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="the policy's deterministic actions (the default)",
    )
    group.add_argument(
        "--stochastic", dest="deterministic", action="store_false", help=stochastic_help
    )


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
    trust_code = {
        "action": "append",
        "default": [],
        "metavar": "PACKAGE",
        "help": "let the files read (zoo, run folder, sweep file) name wrapper and callback "
        "classes of PACKAGE ('all': any package); without it only classes of "
        "stable_baselines3, sb3_robust_cl, sb3_cl_callbacks, supersuit, gymnasium and rl_zoo3 "
        "resolve (importing a module runs it); repeatable",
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
    train.add_argument(
        "--algo",
        default="ppo",
        type=str.lower,
        choices=ALGOS,
        help="algorithm (zoo_configs/ has ppo and a2c entries; the others need your own -conf)",
    )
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
        "-params",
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
        "--eval-env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="game options of the evaluation env only, over --env-kwargs (e.g. "
        "success_rule:final max_cycles:50); they must keep the spaces",
    )
    train.add_argument(
        "-i",
        "--trained-agent",
        default="",
        metavar="MODEL.zip",
        help="start from this model's weights (a .zip of a run of this project, read without "
        "unpickling; its run's VecNormalize statistics come with it); a new run with this "
        "command's settings and budget",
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
        type=_int,
        default=-1,
        help="keep a numbered checkpoint rl_model_<steps>_steps.zip every SAVE_FREQ "
        "agent-steps (rl-zoo's; 0 or less: none). <env>.zip, its statistics and the "
        "curriculum state are saved at the same cadence (every "
        f"{DEFAULT_SAVE_FREQ} agent-steps without this flag) or every --save-minutes, "
        "whichever comes first",
    )
    train.add_argument(
        "--save-minutes",
        type=_finite,
        default=DEFAULT_SAVE_MINUTES,
        help="minutes between the same saves, whichever comes first; 0: only by steps",
    )
    train.add_argument(
        "--monitor-csv",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="write the training episodes to RUN/monitor.csv in SB3's Monitor format, as "
        "rl-zoo runs have it (rl_zoo3.plots.plot_train and SB3's load_results read it); "
        "on unless --no-monitor-csv",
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
    train.add_argument("--trust-code", **trust_code)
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
    _add_model_choice(evaluate, "evaluate")
    _add_action_choice(evaluate, stochastic_help="sampled actions")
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
    evaluate.add_argument("--trust-code", **trust_code)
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
    sweep.add_argument(
        "--storage",
        default=None,
        metavar="URI",
        help="where rows, results.csv and run folders go: a folder or a URI fsspec opens "
        "(s3://bucket/prefix, credentials from the environment); none: DIR",
    )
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
    sweep.add_argument("--trust-code", **trust_code)
    sweep.add_argument("--verbose", **verbose)

    report = _verb(
        sub,
        "report",
        "tables and plots from one sweep folder or several (one report)",
        f"{PROG} report sweeps/smoke -o sweeps/smoke/report",
    )
    report.add_argument(
        "folders",
        metavar="DIR",
        nargs="+",
        help="sweep folders (sweep -f DIR) or storage URIs (sweep --storage URI), one or more",
    )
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
    _add_model_choice(enjoy, "play")
    _add_action_choice(
        enjoy, stochastic_help="actions sampled from the policy (both policies, with --compare)"
    )
    enjoy.add_argument("--fps", type=_positive_int, default=10, help="frames per second")
    enjoy.add_argument(
        "--every", type=_positive_int, default=1, help="draw one step in EVERY (smaller files)"
    )
    enjoy.add_argument(
        "--compare",
        default=None,
        metavar="OTHER",
        help="a second policy (a run folder's <env>.zip, or a .zip), drawn side by side; the "
        "--load-* flags pick MODEL_OR_RUN's model only",
    )
    enjoy.add_argument("--trust-pickle", **trust)
    enjoy.add_argument("--trust-code", **trust_code)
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


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _dispatch(args: argparse.Namespace, parser: _Parser) -> int:
    """Hand the parsed arguments to the command they name (imported only when it runs)."""
    import importlib

    if args.command == "train" and args.optimize:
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
        return importlib.import_module("sb3_robust_cl.commands.optimize").run(args)
    if args.command == "train":
        from sb3_robust_cl.commands import train

        return train.run(args, parser.commands["train"])  # type: ignore[attr-defined]
    name = {"list": "listing"}.get(args.command, args.command)
    return importlib.import_module(f"sb3_robust_cl.commands.{name}").run(args)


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
        with trusted_code(getattr(args, "trust_code", None) or []):
            return _dispatch(args, parser)
    except CliError as error:
        print(str(error), file=sys.stderr)
        return 2
    except UnsupportedMPE2Error as error:  # an install to fix, not a bug: one line, exit 2
        print(f"{PROG}: error: {error}", file=sys.stderr)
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
