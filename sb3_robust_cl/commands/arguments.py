"""What the commands share about arguments: the user-error type (one line, exit code 2), the
parser and help formatter every command's flags go into, the argument types and flag groups
several commands take, the folder check, ``key:value`` and ``kind=level`` parsing, and the zoo
config a run's flags name. Nothing here imports torch: ``--help`` stays fast."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

__all__ = [
    "PROG",
    "CliError",
    "CommandParser",
    "HelpFormatter",
    "add_action_choice",
    "add_model_choice",
    "add_trust_flags",
    "add_verbose",
    "check_folder",
    "command_parser",
    "config_from_args",
    "finite",
    "integer",
    "key_values",
    "parse_noise_levels",
    "positive_int",
    "refuse_training_only",
    "seed",
]

PROG = "sb3-robust-cl"


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


class CommandParser(argparse.ArgumentParser):
    """argparse's parser whose errors are one line and exit code 2 (a :class:`CliError`)."""

    def error(self, message: str) -> NoReturn:
        raise CliError(f"{self.prog}: {message} (see {self.prog} --help)")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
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


def command_parser(add_arguments: Callable[[argparse.ArgumentParser], None]) -> CommandParser:
    """A parser of one command's flags alone (its defaults tell a flag the user gave from one
    left out)."""
    parser = CommandParser(prog=PROG)
    add_arguments(parser)
    return parser


def _whole_number(text: str, what: str, minimum: int | None = None) -> int:
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    too_small = minimum is not None and number < minimum
    if not math.isfinite(number) or number != int(number) or too_small:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return int(number)


def positive_int(text: str) -> int:
    """An integer >= 1 (``1e6`` is accepted for ``1000000``)."""
    return _whole_number(text, "a positive integer", minimum=1)


def seed(text: str) -> int:
    """A seed: an integer in ``[0, 2**31 - 1]``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**31 - 1], got {text!r}")
    return value


def integer(text: str) -> int:
    """An integer (``1e5`` is accepted for ``100000``)."""
    return _whole_number(text, "an integer")


def finite(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def add_verbose(parser: argparse.ArgumentParser) -> None:
    """``--verbose``, the same on every command."""
    parser.add_argument(
        "--verbose", type=int, default=1, help="0 quiet, 1 progress and events, 2 also tracebacks"
    )


def add_trust_flags(parser: argparse.ArgumentParser, *, pickle: bool = True) -> None:
    """``--trust-pickle`` (with ``pickle``) and ``--trust-code``: what a command may do with
    the files it reads; without them it unpickles nothing and resolves only known packages."""
    if pickle:
        parser.add_argument(
            "--trust-pickle",
            action="store_true",
            help="load pickled files (models, VecNormalize statistics) the unsafe way: "
            "unpickling can run any code, so only for files you trust",
        )
    parser.add_argument(
        "--trust-code",
        action="append",
        default=[],
        metavar="PACKAGE",
        help="let the files read (zoo, run folder, sweep file) name wrapper and callback "
        "classes of PACKAGE ('all': any package); without it only classes of "
        "stable_baselines3, sb3_robust_cl, sb3_cl_callbacks, supersuit, gymnasium and rl_zoo3 "
        "resolve (importing a module runs it); repeatable",
    )


def add_model_choice(parser: argparse.ArgumentParser, verb: str) -> None:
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
        type=positive_int,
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


def add_action_choice(parser: argparse.ArgumentParser, *, stochastic_help: str) -> None:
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


def check_folder(path: str | Path, flag: str) -> Path:
    """A folder that exists or can be made: not a file, not below a file, writable. Checked
    by making (and removing) an empty folder in its nearest existing parent, so nothing is
    left behind."""
    if not str(path).strip():
        raise CliError(f"{flag} is empty: name a folder")
    long_parts = [part for part in Path(path).parts if len(os.fsencode(part)) > 255]
    if long_parts:
        raise CliError(
            f"{flag}: the name {long_parts[0][:40]!r}... is longer than 255 bytes, more than "
            "a file system takes: use a shorter name"
        )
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


def key_values(values: Sequence[str], flag: str) -> dict[str, Any]:
    """rl-zoo's ``key:value`` pairs (values parsed as safe Python literals)."""
    from sb3_robust_cl.config.zoo import parse_hyperparam_value

    out = {}
    for item in values:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise CliError(f"{flag} expects key:value pairs, got {item!r}")
        if key in out:
            raise CliError(f"{flag} gives {key!r} twice ({item!r}): give each key once")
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


def refuse_training_only(levels: Any, verb: str) -> None:
    """Kinds that do not act at evaluation (reward) have no place in evaluating or watching."""
    from sb3_robust_cl.noise.registry import evaluable

    for kind in set(levels) - set(evaluable(levels)):
        raise CliError(
            f"{verb}: {kind} noise is never applied at evaluation; drop {kind}=... from --noise"
        )


def config_from_args(args: argparse.Namespace, *, eval_env_kwargs: Sequence[str] = ()) -> Any:
    """The run config that ``train``'s flags name: the zoo entry of ``--env`` in ``-conf``
    (default ``zoo_configs/<algo>.yml``), with ``--hyperparams``, ``-n``, ``--noise`` and
    ``--env-kwargs`` merged in once (a ``noise:`` override merges into the entry's block);
    with ``eval_env_kwargs`` (``--eval-env-kwargs``), the evaluation env's config: those
    game options over ``--env-kwargs``."""
    from sb3_robust_cl.config.zoo import load_config

    noise = {k: v[0] for k, v in parse_noise_levels(args.noise, many=False).items()}
    hyperparams = key_values(args.hyperparams, "--hyperparams")
    if args.n_timesteps is not None:
        hyperparams["n_timesteps"] = args.n_timesteps
    if noise:
        hyperparams["noise"] = noise
    return load_config(
        args.algo,
        args.env,
        args.conf_file,
        hyperparams=hyperparams,
        env_kwargs={
            **key_values(args.env_kwargs, "--env-kwargs"),
            **key_values(eval_env_kwargs, "--eval-env-kwargs"),
        },
    )
