"""Noise levels: the one place a level is checked, wherever it enters (the CLI's ``--noise``,
a YAML ``noise:`` block, a sweep file, a Python call to ``make_vec_env``). A checked set of
levels is a :class:`Levels` mapping; code that receives one does not check it again.

A level is a number (sigma, in the kind's own units), or a range ``(low, high)`` for domain
randomisation: each game copy then draws its level uniformly from the range at every
episode start.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

from sb3_robust_cl.noise.registry import NOISE_KINDS, get_kind

__all__ = ["Level", "Levels", "check_level", "describe_levels", "format_level", "parse_noise"]

Level = float | tuple[float, float]


class Levels(dict):
    """``{kind: level}`` for every kind of the registry, checked by :func:`parse_noise` (the
    only maker of one)."""


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, str):  # PyYAML reads 1e-1 (no dot) as text
        try:
            return float(value)
        except ValueError:
            return None
    # numpy's scalars too (np.float32(0.2), np.int64(1)): numbers.Real covers them
    return float(value) if isinstance(value, numbers.Real) else None


def check_level(kind: str, value: Any, where: str) -> float:
    """One level of ``kind``: a finite number >= 0 and at most the kind's ``max_level`` (the
    message names the maximum and why). ``where`` names the value for the message."""
    spec = get_kind(kind)
    number = _number(value)
    if number is None or not math.isfinite(number) or number < 0:
        raise ValueError(f"`{where}` must be a finite number >= 0, got {value!r}")
    if number > spec.max_level:
        raise ValueError(
            f"`{where}` is {value}: the highest {kind} level is {spec.max_level:g} "
            f"({spec.max_level_why})"
        )
    return number


def parse_noise(noise: Mapping[str, Any] | None, where: str = "noise") -> Levels:
    """Check a ``{kind: level}`` mapping (a level may be ``[low, high]``); every kind of the
    registry is in the result, at 0 unless given. Unknown kinds and bad levels raise a
    ``ValueError`` naming the value. A :class:`Levels` is returned as it is."""
    if isinstance(noise, Levels):
        return noise
    if noise is not None and not isinstance(noise, Mapping):
        raise ValueError(f"`{where}` must be a mapping like {{obs: 0.5}}, got {noise!r}")
    levels = Levels({kind: 0.0 for kind in NOISE_KINDS})
    for kind, value in (noise or {}).items():
        get_kind(kind, f"`{where}`")
        name = f"{where}.{kind}"
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise ValueError(f"a range in `{name}` must be [low, high], got {list(value)!r}")
            low = check_level(kind, value[0], f"{name} low")
            high = check_level(kind, value[1], f"{name} high")
            if low > high:
                raise ValueError(f"the range in `{name}` needs low <= high, got {list(value)!r}")
            levels[kind] = (low, high)
        else:
            levels[kind] = check_level(kind, value, name)
    return levels


def format_level(level: float) -> str:
    """A level as people and run ids write it: ``0.15``, ``20``, never ``0.15000000000000002``."""
    return format(float(level), "g")


def describe_levels(noise: Mapping[str, Any]) -> str:
    """The noise a run trains at, for people: ``obs 0.3, action 0-1`` (a range: domain
    randomisation), kinds at 0 left out; ``""`` when every kind is at 0. The one wording of
    the console's start line and ``enjoy``'s panel titles."""
    parts = []
    for kind in NOISE_KINDS:
        level = noise.get(kind, 0.0)
        if isinstance(level, (list, tuple)):
            parts.append(f"{kind} {format_level(level[0])}-{format_level(level[1])}")
        elif float(level) > 0:
            parts.append(f"{kind} {format_level(level)}")
    return ", ".join(parts)
