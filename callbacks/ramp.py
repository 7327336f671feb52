"""Difficulty levels that rise linearly with the learner's timesteps, as a pure schedule.

:class:`LinearRampSchedule` is the plainest curriculum that is not a fixed level: each kind
stays at its ``start`` level for ``warmup_steps`` agent-steps, then goes in a straight line to
its ``target`` over ``ramp_steps`` agent-steps, whatever the evaluations say. It is the
worked example of "Writing your own curriculum algorithm" in ``docs/callbacks.md``, and a
baseline for the lookahead curriculum: the same levels, reached on a clock instead of on merit.

Like :class:`~sb3_cl_callbacks.CurriculumSchedule` it knows nothing about Stable-Baselines3;
it implements :class:`~sb3_cl_callbacks.Schedule` and
:class:`~sb3_cl_callbacks.SupportsTimesteps` (no probes, no confirmations).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from .schedule import LEVEL_DECIMALS, make_kind
from .settings import SETTINGS

__all__ = ["KindRamp", "LinearRampSchedule"]


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    return float(value)


def _steps(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{what} must be an integer >= 0 (agent-steps), got {value!r}")
    return value


def _unknown_key(keys: Any, allowed: tuple[str, ...], where: str) -> None:
    unknown = [key for key in keys if key not in allowed]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(str(key), allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"{where}: unknown key {key!r}{hint} Allowed keys: {', '.join(allowed)}")


@dataclass
class KindRamp:
    """How one difficulty kind rises.

    :param name: the kind's name, e.g. ``"obs"``.
    :param target: the level at the end of the ramp (and after it).
    :param start: the level before and at the start of the ramp; may be above ``target``
        for a knob that gets harder downwards.
    :param step: with a number (> 0), levels move from ``start`` towards ``target`` in whole
        steps (a staircase under the line, ending exactly at ``target``), so that checkpoint
        names and logs show round levels; ``None`` (default) moves them continuously.
    :param warmup_steps: agent-steps at ``start`` before this kind's ramp begins; ``None``
        uses the schedule's (a later warm-up raises kinds one after the other).
    :param ramp_steps: agent-steps from ``start`` to ``target``; ``None`` uses the
        schedule's. 0 jumps to ``target`` when the warm-up ends.
    """

    name: str
    target: float
    start: float = 0.0
    step: float | None = None
    warmup_steps: int | None = None
    ramp_steps: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a kind's name must be a non-empty string, got {self.name!r}")
        where = f"kind {self.name!r}"
        self.target = _number(self.target, f"{where}: `target`")
        self.start = _number(self.start, f"{where}: `start`")
        if self.step is not None:
            self.step = _number(self.step, f"{where}: `step`")
            if self.step <= 0:
                raise ValueError(
                    f"{where}: `step` must be > 0, got {self.step!r}; use a positive size such "
                    "as 0.05, or None for a continuous ramp"
                )
        for key in ("warmup_steps", "ramp_steps"):
            if getattr(self, key) is not None:
                _steps(getattr(self, key), f"{where}: `{key}`")

    def level(self, timesteps: int, warmup_steps: int, ramp_steps: int) -> float:
        """The level after ``timesteps`` agent-steps (this kind's own warm-up and ramp length
        win over the schedule's ``warmup_steps`` and ``ramp_steps``), rounded to 10 decimals."""
        warmup = warmup_steps if self.warmup_steps is None else self.warmup_steps
        ramp = ramp_steps if self.ramp_steps is None else self.ramp_steps
        if timesteps >= warmup + ramp:
            return self.target
        if timesteps <= warmup:
            return self.start
        span = self.target - self.start
        moved = (timesteps - warmup) / ramp * abs(span)
        if self.step is not None:
            moved = math.floor(round(moved / self.step, LEVEL_DECIMALS)) * self.step
        return round(self.start + math.copysign(moved, span), LEVEL_DECIMALS) + 0.0

    def end(self, warmup_steps: int, ramp_steps: int) -> int:
        """The agent-steps from which this kind is at ``target``."""
        warmup = warmup_steps if self.warmup_steps is None else self.warmup_steps
        return warmup + (ramp_steps if self.ramp_steps is None else self.ramp_steps)

    def to_dict(self) -> dict[str, Any]:
        """The kind as plain JSON data."""
        return dataclasses.asdict(self)


def _make_kind(name: Any, spec: Mapping[str, Any] | KindRamp) -> KindRamp:
    return make_kind(name, spec, KindRamp, "target", "{'target': 0.5}")


class LinearRampSchedule:
    """Levels that rise linearly with agent-steps; evaluations are recorded, never obeyed.

    At ``t`` agent-steps a kind is at ``start`` until ``warmup_steps``, then at
    ``start + (target - start) * (t - warmup_steps) / ramp_steps``, and at ``target`` from
    ``warmup_steps + ramp_steps`` on (:attr:`end_steps`: the last kind's end). The driver
    tells the time with :meth:`set_timesteps` (the callback does so every ``update_freq``
    calls, so the training env follows the line between evaluations) and reports each
    evaluation with :meth:`report`, which records it in :attr:`history` (``"mastered"`` when
    the success beats the threshold, else ``"not_mastered"``) and never moves a level.

    :attr:`mastered` holds the levels of the last evaluation that beat the threshold (so the
    callback keeps that model, and restores it at the end). The schedule is :attr:`done`
    after the first evaluation at or after :attr:`end_steps`, the one at the target levels:
    the callback then restores the mastered model and stops ``learn``, or with ``train_on``
    trains on at the target levels until the budget is spent, keeping the last model that
    holds :attr:`mastered`.

    Example::

        schedule = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=1_000)
        schedule.levels_at(300)                      # {'obs': 0.15}
        schedule.report(0.95, timesteps=300)         # "mastered": recorded, levels unchanged
        schedule.mastered                            # {'obs': 0.15}
        schedule.report(0.4, timesteps=1_000)        # "not_mastered"; the ramp is over
        schedule.done, schedule.mastered             # (True, {'obs': 0.15})

    :param kinds: ordered mapping from kind name to its :class:`KindRamp` or a mapping of its
        fields (``target`` required; ``start``, ``step``, ``warmup_steps``, ``ramp_steps``).
    :param ramp_steps: agent-steps (``model.num_timesteps``) from ``start`` to ``target``.
    :param warmup_steps: agent-steps at the start levels before the ramp begins (e.g. to
        learn the task without noise first).
    :param threshold: success rate in (0, 1) that an evaluation must beat to count as
        mastered.
    """

    algorithm: ClassVar[str] = "ramp"
    #: The keys :meth:`from_config` accepts (besides ``algorithm``).
    config_keys: ClassVar[tuple[str, ...]] = ("kinds", "ramp_steps", "warmup_steps", "threshold")

    def __init__(
        self,
        kinds: Mapping[str, Mapping[str, Any] | KindRamp],
        *,
        ramp_steps: int,
        warmup_steps: int = 0,
        threshold: float = SETTINGS["threshold"].default,
    ) -> None:
        if not isinstance(kinds, Mapping) or not kinds:
            raise ValueError(
                f"`kinds` must be a non-empty mapping such as {{'obs': {{'target': 0.5}}}}, "
                f"got {kinds!r}"
            )
        self.kinds: list[KindRamp] = [_make_kind(name, spec) for name, spec in kinds.items()]
        self.ramp_steps = _steps(ramp_steps, "`ramp_steps`")
        self.warmup_steps = _steps(warmup_steps, "`warmup_steps`")
        SETTINGS["threshold"].check(threshold)  # one rule: a success rate in (0, 1)
        self.threshold = float(threshold)
        self._timesteps = 0
        self._mastered: dict[str, float] | None = None
        self._done = False
        self.history: list[dict[str, Any]] = []

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> LinearRampSchedule:
        """Build from a YAML-style mapping, e.g. ``{"algorithm": "ramp", "kinds": {"obs":
        {"target": 0.5}}, "ramp_steps": 1_000_000}``; unknown keys raise ``ValueError``.
        :meth:`CurriculumCallback.from_config
        <sb3_cl_callbacks.CurriculumCallback.from_config>` takes a whole block
        (with the callback's settings such as ``eval_freq`` too)."""
        if not isinstance(config, Mapping):
            raise ValueError(f"a ramp config must be a mapping, got {config!r}")
        config = dict(config)
        algorithm = config.pop("algorithm", cls.algorithm)
        if algorithm != cls.algorithm:
            raise ValueError(
                f"{cls.__name__} builds `algorithm: {cls.algorithm}`, got {algorithm!r}"
            )
        _unknown_key(config, cls.config_keys, "ramp config")
        for key in ("kinds", "ramp_steps"):
            if key not in config:
                raise ValueError(
                    f"ramp config: `{key}` is required, e.g. {{kinds: {{obs: {{target: 0.5}}}}, "
                    "ramp_steps: 1000000}"
                )
        return cls(config.pop("kinds"), **config)

    # ------------------------------------------------------------------ state, read-only
    @property
    def names(self) -> list[str]:
        """Kind names, in the order given."""
        return [kind.name for kind in self.kinds]

    @property
    def timesteps(self) -> int:
        """The agent-steps last told (:meth:`set_timesteps` or :meth:`report`)."""
        return self._timesteps

    @property
    def end_steps(self) -> int:
        """The agent-steps from which every kind is at its target."""
        return max(kind.end(self.warmup_steps, self.ramp_steps) for kind in self.kinds)

    @property
    def levels(self) -> dict[str, float]:
        """The levels at :attr:`timesteps`."""
        return self.levels_at(self._timesteps)

    @property
    def mastered(self) -> dict[str, float | None]:
        """The levels of the last evaluation that beat the threshold (``None`` before one)."""
        if self._mastered is None:
            return dict.fromkeys(self.names)
        return dict(self._mastered)

    @property
    def done(self) -> bool:
        """Whether an evaluation at or after :attr:`end_steps` (at the targets) was reported."""
        return self._done

    def levels_at(self, timesteps: int) -> dict[str, float]:
        """The levels after ``timesteps`` agent-steps (a pure function of the time)."""
        return {
            kind.name: kind.level(timesteps, self.warmup_steps, self.ramp_steps)
            for kind in self.kinds
        }

    # ------------------------------------------------------------------ driver API
    def set_timesteps(self, timesteps: int) -> None:
        """The learner has made ``timesteps`` agent-steps: :attr:`levels` follows."""
        self._timesteps = _steps(timesteps, "`timesteps`")

    def report(self, success: float, timesteps: int) -> str:
        """Record an evaluation at the levels of ``timesteps``; the levels do not change.

        :return: ``"mastered"`` if ``success`` beats the threshold, else ``"not_mastered"``.
        """
        if self._done:
            raise RuntimeError("the ramp is done; no more evaluations are expected")
        if isinstance(success, bool) or not isinstance(success, (int, float)):
            raise ValueError(f"success rate must be a number in [0, 1], got {success!r}")
        if not 0 <= success <= 1:
            raise ValueError(f"success rate must be in [0, 1], got {success!r}")
        self.set_timesteps(timesteps)
        outcome = "mastered" if success > self.threshold else "not_mastered"
        if outcome == "mastered":
            self._mastered = self.levels
        self._log(outcome, float(success))
        if self._timesteps >= self.end_steps:
            self._done = True
            self._log("done", None)
        return outcome

    def _log(self, event: str, success: float | None) -> None:
        self.history.append(
            {
                "event": event,
                "kind": None,
                "levels": self.levels,
                "success": success,
                "timesteps": self._timesteps,
            }
        )

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """The whole schedule (configuration and state) as JSON-serialisable data."""
        return {
            "config": {
                "kinds": [kind.to_dict() for kind in self.kinds],
                "ramp_steps": self.ramp_steps,
                "warmup_steps": self.warmup_steps,
                "threshold": self.threshold,
            },
            "state": {
                "timesteps": self._timesteps,
                "mastered": None if self._mastered is None else dict(self._mastered),
                "done": self._done,
                "history": copy.deepcopy(self.history),
            },
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LinearRampSchedule:
        """Rebuild a schedule saved by :meth:`to_dict`; it continues exactly where it stopped."""
        try:
            config, state = data["config"], data["state"]
            schedule = cls(
                {spec["name"]: KindRamp(**spec) for spec in config["kinds"]},
                ramp_steps=config["ramp_steps"],
                warmup_steps=config["warmup_steps"],
                threshold=config["threshold"],
            )
            if not isinstance(state, Mapping):
                raise TypeError(f"state is {type(state).__name__}, not a mapping")
            timesteps = state["timesteps"]
            if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 0:
                raise TypeError(f"state['timesteps'] must be an integer >= 0, got {timesteps!r}")
            schedule.set_timesteps(timesteps)
            mastered = state["mastered"]
            if mastered is not None:
                if not isinstance(mastered, Mapping) or list(mastered) != schedule.names:
                    raise ValueError(f"state['mastered'] is {mastered!r}, not {schedule.names}")
                if not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in mastered.values()
                ):
                    raise TypeError(f"state['mastered'] must hold levels, got {mastered!r}")
                schedule._mastered = {k: float(v) for k, v in mastered.items()}
            if not isinstance(state["done"], bool):
                raise TypeError(f"state['done'] must be true or false, got {state['done']!r}")
            schedule._done = state["done"]
            history = state["history"]
            if not isinstance(history, list) or not all(isinstance(e, Mapping) for e in history):
                raise TypeError("state['history'] must be a list of evaluations")
            schedule.history = copy.deepcopy(history)
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(
                f"not a saved {cls.__name__} (see to_dict()): {type(error).__name__}: {error}"
            ) from None
        return schedule

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(levels={self.levels}, mastered={self.mastered}, "
            f"timesteps={self._timesteps}, done={self._done})"
        )
