"""Curriculum algorithms by name, for configuration files (``algorithm: ramp``).

:data:`SCHEDULES` is the one table of the algorithms this package ships; each class's
``algorithm`` attribute is its key. ``CurriculumCallback.from_config`` reads it.
The lookahead's settings are the callback's own arguments (``kinds``, ``threshold``,
``patience``, ...); every other entry has ``config_keys`` and a ``from_config(mapping)``.
"""

from __future__ import annotations

import difflib

from .protocol import SupportsProbes, missing_members
from .ramp import LinearRampSchedule
from .schedule import CurriculumSchedule

__all__ = ["DEFAULT_ALGORITHM", "SCHEDULES", "can_probe", "schedule_class"]

#: The algorithm of a curriculum that names none: the lookahead.
DEFAULT_ALGORITHM = CurriculumSchedule.algorithm

#: Algorithm name -> schedule class.
SCHEDULES: dict[str, type] = {
    CurriculumSchedule.algorithm: CurriculumSchedule,
    LinearRampSchedule.algorithm: LinearRampSchedule,
}


def schedule_class(name: str) -> type:
    """The schedule class of algorithm ``name``; an unknown name raises ``ValueError`` with a
    "did you mean ...?"."""
    try:
        return SCHEDULES[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), SCHEDULES, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ValueError(
            f"unknown curriculum algorithm {name!r}: {hint}use one of {', '.join(SCHEDULES)}"
        ) from None


def can_probe(name: str) -> bool:
    """Whether algorithm ``name`` probes higher levels without training (SkipAhead): its
    schedule implements :class:`~sb3_cl_callbacks.protocol.SupportsProbes`."""
    return not missing_members(schedule_class(name), SupportsProbes)
