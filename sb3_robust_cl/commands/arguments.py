"""What the commands share about arguments: the user-error type (one line, exit code 2), the
folder check, ``key:value`` and ``kind=level`` parsing, and the zoo config a run's flags name."""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "PROG",
    "CliError",
    "check_folder",
    "config_from_args",
    "key_values",
    "parse_noise_levels",
    "refuse_training_only",
]

PROG = "sb3-robust-cl"


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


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
