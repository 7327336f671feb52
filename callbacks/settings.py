"""The curriculum callback's settings, declared once: name, default, bounds, what it means.

:class:`~sb3_cl_callbacks.curriculum.CurriculumCallback` takes its keyword defaults and checks
from this table, and a project that configures the callback from files reads the same table
(sb3-robust-cl's zoo ``curriculum:`` block, its sweep files and its docs do), so a default or
a bound is written in one place. Settings of the callback's machinery (``eval_env``,
``save_path``, ``evaluate_fn``, ``resume``, ...) are not here: no file sets them.

Example::

    SETTINGS["threshold"].default            # 0.9
    SETTINGS["threshold"].check(1.0)          # ValueError: ... in (0, 1) ...
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["SETTINGS", "Setting", "defaults", "settings_table"]


@dataclass(frozen=True)
class Setting:
    """One setting: its default, its type (``int``, ``float`` or ``bool``), its bounds and what
    it means; ``optional``: ``None`` is a value (the setting is off)."""

    name: str
    default: Any
    type: type
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    optional: bool = False
    #: builds the lookahead schedule (a ready ``schedule=`` has its own value)
    schedule: bool = False
    #: only the lookahead uses it: a linear ramp's block ignores it
    lookahead_only: bool = False

    def bounds(self) -> str:
        """The allowed values in words: ``in (0, 1)``, ``>= 1``, ``true or false``."""
        if self.type is bool:
            return "true or false"

        def text(x: float) -> str:
            return f"{int(x):,}" if self.type is int else f"{x:g}"

        if self.high is None:
            return f"{'>' if self.low_open else '>='} {text(self.low or 0)}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"in {left}{text(self.low or 0)}, {text(self.high)}{right}"

    def allows(self, value: float) -> bool:
        """Whether the number ``value`` is within the bounds."""
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return not (
            self.high is not None and (value > self.high or (self.high_open and value == self.high))
        )

    def check(self, value: Any, where: str | None = None) -> Any:
        """``value`` as this setting's type, or a one-line ``ValueError`` naming it and the
        allowed values."""
        where = where or self.name
        if value is None and self.optional:
            return None
        if self.type is bool:
            if not isinstance(value, bool):
                raise ValueError(f"`{where}` must be true or false, got {value!r}")
            return value
        number = value if isinstance(value, (int, float)) and not isinstance(value, bool) else None
        if number is None or not math.isfinite(number):
            raise ValueError(f"`{where}` must be a number {self.bounds()}, got {value!r}")
        if self.type is int and number != int(number):
            raise ValueError(f"`{where}` must be an integer {self.bounds()}, got {value!r}")
        if not self.allows(number):
            what = "an integer" if self.type is int else "a number"
            raise ValueError(f"`{where}` must be {what} {self.bounds()}, got {value!r}")
        return self.type(number)


_MAX_EPISODES = 1_000_000

SETTINGS: dict[str, Setting] = {
    s.name: s
    for s in (
        Setting(
            "threshold",
            0.9,
            float,
            "success rate a level set's evaluation must beat to be mastered",
            low=0.0,
            high=1.0,
            low_open=True,
            high_open=True,
            schedule=True,
        ),
        Setting("eval_freq", 10_000, int, "callback calls between evaluations", low=1),
        Setting(
            "n_eval_episodes",
            100,
            int,
            "episodes per evaluation",
            low=1,
            high=_MAX_EPISODES,
        ),
        Setting(
            "skip_ahead",
            False,
            bool,
            "after a mastery, probe higher levels without training (SkipAhead)",
            schedule=True,
            lookahead_only=True,
        ),
        Setting(
            "probe_episodes",
            100,
            int,
            "episodes per SkipAhead probe",
            low=1,
            high=_MAX_EPISODES,
            lookahead_only=True,
        ),
        Setting(
            "patience",
            10,
            int,
            "evaluations without mastery before the kind being raised saturates",
            low=1,
            schedule=True,
            lookahead_only=True,
        ),
        Setting(
            "stage0_patience",
            None,
            int,
            "the same for the noise-free stage (none: patience)",
            low=1,
            optional=True,
            schedule=True,
            lookahead_only=True,
        ),
        Setting(
            "confirm_episodes",
            None,
            int,
            "episodes of a second evaluation that must agree before a level counts (none: "
            "no confirmation)",
            low=1,
            high=_MAX_EPISODES,
            optional=True,
            lookahead_only=True,
        ),
        Setting(
            "confirm_z",
            None,
            float,
            "the confirmation counts when its Wilson lower bound at this z beats the threshold "
            "(none: its success rate)",
            low=0.0,
            high=10.0,
            low_open=True,
            optional=True,
            schedule=True,
        ),
        Setting(
            "train_on",
            False,
            bool,
            "once every kind saturated, train on at the mastered levels to the budget",
        ),
        Setting(
            "restore_at_end",
            True,
            bool,
            "end with the last model that held its levels (false: the model as trained)",
        ),
        Setting(
            "video_steps",
            0,
            int,
            "steps of a video recorded at each mastery (0: none)",
            low=0,
            high=100_000,
        ),
        Setting("deterministic", True, bool, "evaluate with deterministic actions"),
    )
}


def defaults() -> dict[str, Any]:
    """Every setting's default, by name."""
    return {name: s.default for name, s in SETTINGS.items()}


def settings_table() -> str:
    """The table as Markdown (docs/callbacks.md holds it; a test keeps the two the same)."""
    rows = ["| setting | default | allowed | what it does |", "|---|---|---|---|"]
    for s in SETTINGS.values():
        default = "none" if s.default is None else str(s.default).lower()
        default = f"{s.default:,}" if s.type is int and s.default is not None else default
        allowed = s.bounds() + (", or none" if s.optional else "")
        rows.append(f"| `{s.name}` | {default} | {allowed} | {s.help} |")
    return "\n".join(rows)
