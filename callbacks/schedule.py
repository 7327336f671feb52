"""The lookahead curriculum as a pure state machine.

:class:`CurriculumSchedule` decides which difficulty levels the environment must show next,
given the success rates a driver reports. It knows nothing about Stable-Baselines3: the
driver (:class:`~sb3_cl_callbacks.CurriculumCallback`, or a test with a scripted
list of success rates) trains, evaluates and calls :meth:`CurriculumSchedule.report`.

It generalises Algorithms 1-3 of "Robustness to Multi-Modal Environment Uncertainty in
MARL using Curriculum Learning" (Agrawal et al., 2023) to any number of kinds: all kinds
start at their ``start`` level; once that is mastered, kinds are raised one at a time by
their ``step`` in round-robin order, each trained until mastered or saturated, until every
kind is saturated. SkipAhead probes (evaluation without training at higher levels) follow
each mastery for the kinds whose ``skip_ahead`` flag allows them.

The schedule names no kind: whether a kind may be probed is the caller's word
(:attr:`KindSchedule.skip_ahead`). A probe evaluates the model at a higher level without
training there, so it only says something about a kind that acts at evaluation; the caller
must pass ``skip_ahead=False`` for a kind that does not (e.g. reward noise, which the
evaluation env does not apply).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from .settings import SETTINGS

__all__ = ["KindSchedule", "CurriculumSchedule", "EVENTS", "wilson_lower_bound"]

#: Names of the events recorded in :attr:`CurriculumSchedule.history`.
EVENTS = (
    "mastered",  # an evaluation at the current levels (and its confirmation) beat the threshold
    "not_mastered",  # an evaluation did not beat the threshold
    "confirming",  # an evaluation beat the threshold; a confirmation evaluation is due
    "unconfirmed",  # the confirmation did not agree: not mastered (or the probe failed)
    "probe_passed",  # a SkipAhead probe passed; the probed level is now current and mastered
    "probe_failed",  # a SkipAhead probe failed; the kind stays at its last passing level
    "raised",  # one kind was raised by its step; training at the new levels starts
    "limit",  # raising a kind would exceed its limit: it saturates without training
    "saturated",  # patience ran out; the kind goes back to its last mastered level
    "done",  # every kind is saturated
)

#: Levels are rounded to this many decimals (0.1 + 0.2 is level 0.3), in every schedule.
LEVEL_DECIMALS = 10


def wilson_lower_bound(success: float, n: int, z: float = 1.96) -> float:
    """The Wilson score lower bound of a success rate ``success`` observed over ``n`` trials:
    the rate the data still allow at ``z`` standard errors below (Wilson, 1927)."""
    if n < 1:
        raise ValueError(f"`n` must be >= 1, got {n!r}")
    centre = success + z * z / (2 * n)
    spread = z * math.sqrt(success * (1 - success) / n + z * z / (4 * n * n))
    return max(0.0, (centre - spread) / (1 + z * z / n))


def _check_number(name: str, value: Any, kind: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"kind {kind!r}: `{name}` must be a finite number, got {value!r}")
    return float(value)


@dataclass
class KindSchedule:
    """How one difficulty knob (a noise kind, or anything else) is stepped.

    :param name: the kind's name, e.g. ``"obs"``; free text, used in logs and file names.
    :param step: how much one raise adds to the level (> 0).
    :param start: the level at stage 0.
    :param limit: the highest level ever trained or probed (>= ``start``); ``None`` means no
        limit, so the kind saturates only when patience runs out.
    :param skip_ahead: whether SkipAhead may probe this kind after a mastery (default yes).
        It is the caller's duty to pass ``False`` for a kind that does not act at evaluation
        (such as reward noise): a probe at a higher level of it would measure nothing.
    :param patience: evaluations at one level without mastering before this kind saturates;
        ``None`` uses the schedule's ``patience``.
    """

    name: str
    step: float
    start: float = 0.0
    limit: float | None = None
    skip_ahead: bool = True
    patience: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a kind's name must be a non-empty string, got {self.name!r}")
        self.step = _check_number("step", self.step, self.name)
        if self.step <= 0:
            raise ValueError(
                f"kind {self.name!r}: `step` must be > 0, got {self.step!r}; "
                "use a positive increment such as 0.05"
            )
        self.start = _check_number("start", self.start, self.name)
        if self.limit is not None:
            self.limit = _check_number("limit", self.limit, self.name)
            if self.limit < self.start:
                raise ValueError(
                    f"kind {self.name!r}: `limit` must be >= start ({self.start!r}), "
                    f"got {self.limit!r}; raise the limit or lower the start"
                )
        if not isinstance(self.skip_ahead, bool):
            raise ValueError(
                f"kind {self.name!r}: `skip_ahead` must be True or False, got {self.skip_ahead!r}"
            )
        if self.patience is not None:
            _check_patience(self.patience, f"kind {self.name!r}: `patience`")

    def level(self, k: int) -> float:
        """The level after ``k`` steps above ``start``, rounded so ``0.1 * 3 == 0.3``."""
        return round(self.start + k * self.step, LEVEL_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0

    def within_limit(self, k: int) -> bool:
        """Whether the level after ``k`` steps is still at or below the limit."""
        return self.limit is None or self.level(k) <= round(self.limit, LEVEL_DECIMALS)

    def to_dict(self) -> dict[str, Any]:
        """The kind as plain JSON data."""
        return dataclasses.asdict(self)


def _index(value: Any, what: str, high: int) -> int:
    """A saved count or index: an integer in ``[0, high]`` (a saved state may be edited)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= high:
        raise ValueError(f"state[{what!r}] must be an integer in [0, {high}], got {value!r}")
    return value


def _most_steps(kind: Any) -> int:
    """The most steps a kind can be raised: to its limit, or a million without one."""
    if getattr(kind, "limit", None) is None:
        return 10**6
    return int(math.floor((kind.limit - kind.start) / kind.step + 1e-9)) + 1


def _check_patience(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(
            f"{what} must be an integer >= 1 (evaluations without mastering before a kind "
            f"saturates), got {value!r}"
        )
    return value


def make_kind(name: Any, spec: Any, cls: type, required: str, example: str) -> Any:
    """A kind dataclass ``cls`` (:class:`KindSchedule`, ``KindRamp``) named ``name`` from a
    mapping ``spec`` (or a copy of a ready one), with a "did you mean" for an unknown key and
    the ``required`` key's ``example`` when it is missing."""
    if isinstance(spec, cls):
        if spec.name != name:
            raise ValueError(f"kind {name!r} is given a {cls.__name__} named {spec.name!r}")
        return copy.copy(spec)
    if not isinstance(spec, Mapping):
        raise ValueError(
            f"kind {name!r}: expected a mapping such as {example} or a {cls.__name__}, got {spec!r}"
        )
    allowed = tuple(f.name for f in dataclasses.fields(cls) if f.name != "name")
    unknown = [key for key in spec if key not in allowed]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(str(key), allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(
            f"kind {name!r}: unknown key {key!r}{hint} Allowed keys: {', '.join(allowed)}"
        )
    if required not in spec:
        raise ValueError(f"kind {name!r}: `{required}` is required, e.g. {example}")
    return cls(name=name, **dict(spec))


def _make_kind(name: Any, spec: Mapping[str, Any] | KindSchedule) -> KindSchedule:
    return make_kind(name, spec, KindSchedule, "step", "{'step': 0.05, 'limit': 2.0}")


class CurriculumSchedule:
    """Lookahead curriculum over one or more difficulty kinds (pure, no training inside).

    A driver alternates training and evaluation at :attr:`levels` and reports each success
    rate with :meth:`report`. After a mastery, while :attr:`probing` is true it evaluates the
    levels :meth:`next_probe` returns (without training) and reports them with
    :meth:`report_probe`. When :meth:`report` returns ``"saturated"``, the driver restores the
    model that mastered :attr:`mastered`. Training stops when :attr:`done`.

    Example::

        schedule = CurriculumSchedule({"obs": {"step": 0.1, "limit": 0.3}})
        schedule.report(0.95, timesteps=1000)        # stage 0 mastered; probes follow
        while (levels := schedule.next_probe()) is not None:
            schedule.report_probe(0.5, timesteps=1000)
        schedule.levels                              # {'obs': 0.1}: train here next

    :param kinds: ordered mapping from kind name to its :class:`KindSchedule` or a mapping of
        :class:`KindSchedule` fields (``step``, ``start``, ``limit``, ``skip_ahead``,
        ``patience``). The order is the round-robin order of raises.
    :param threshold: success rate in (0, 1] at which a level set counts as mastered.
    :param patience: evaluations at one level set without mastering before the kind being
        raised saturates.
    :param stage0_patience: evaluations at stage 0 (every kind at its start level) without
        mastering before the whole curriculum gives up; ``None`` uses ``patience``. Learning
        the task at all usually takes far longer than re-mastering one raised level.
    :param confirm: a success above the threshold (training evaluation or probe) only
        counts once a second, independent evaluation (usually a larger one, see
        :meth:`report_confirmation`) is also above it: one lucky evaluation no longer
        masters a level.
    :param confirm_z: with a number, the confirmation passes only when the Wilson lower
        bound of its success rate (``confirm_z`` standard errors; 1.96 is a one-sided 97.5%
        bound) is above the threshold, not its point estimate: a level confirmed at 0.91 over
        500 episodes (lower bound 0.88) is not taken for one whose success is above 0.9.
        Needs the episode count in :meth:`report_confirmation`. ``None``: the point estimate.

    Success must be strictly above ``threshold`` ("> 90%", as the paper says).

    It implements :class:`~sb3_cl_callbacks.Schedule` with the optional
    :class:`~sb3_cl_callbacks.SupportsProbes` and
    :class:`~sb3_cl_callbacks.SupportsConfirmation`.
    """

    #: The name :class:`~sb3_cl_callbacks.CurriculumCallback` writes in its state file.
    algorithm: ClassVar[str] = "lookahead"

    def __init__(
        self,
        kinds: Mapping[str, Mapping[str, Any] | KindSchedule],
        *,
        threshold: float = SETTINGS["threshold"].default,
        patience: int = 10,
        stage0_patience: int | None = None,
        confirm: bool = False,
        confirm_z: float | None = None,
    ) -> None:
        if not isinstance(kinds, Mapping) or not kinds:
            raise ValueError(
                f"`kinds` must be a non-empty mapping such as {{'obs': {{'step': 0.05}}}}, "
                f"got {kinds!r}"
            )
        self.kinds: list[KindSchedule] = [_make_kind(name, spec) for name, spec in kinds.items()]
        SETTINGS["threshold"].check(threshold)  # one rule: a success rate in (0, 1)
        if not isinstance(confirm, bool):
            raise ValueError(f"`confirm` must be True or False, got {confirm!r}")
        self.confirm = confirm
        if confirm_z is not None and (
            isinstance(confirm_z, bool)
            or not isinstance(confirm_z, (int, float))
            or not 0 < confirm_z < 10
        ):
            raise ValueError(
                f"`confirm_z` must be a number of standard errors in (0, 10) (1.96: 95%) or "
                f"None, got {confirm_z!r}"
            )
        self.confirm_z = None if confirm_z is None else float(confirm_z)
        self.threshold = float(threshold)
        self.patience = _check_patience(patience, "`patience`")
        self.stage0_patience = (
            None
            if stage0_patience is None
            else _check_patience(stage0_patience, "`stage0_patience`")
        )
        self._names = [kind.name for kind in self.kinds]

        n = len(self.kinds)
        self._k: list[int] = [0] * n  # current level of each kind, in steps above start
        self._mastered_k: list[int | None] = [None] * n
        self._saturated: list[bool] = [False] * n
        self._raising: int | None = None  # kind trained at a raised level; None at stage 0
        self._last_raised: int | None = None
        self._evals_at_level = 0
        self._stage = 0
        self._done = False
        self._probe_queue: list[int] = []  # kinds still to probe after the last mastery
        self._skip_ahead_jumps = 0
        # ("train", None) or ("probe", kind index) while a confirmation is due
        self._confirming: tuple[str, int | None] | None = None
        self.history: list[dict[str, Any]] = []

    # ------------------------------------------------------------------ state, read-only
    @property
    def names(self) -> list[str]:
        """Kind names in round-robin order."""
        return list(self._names)

    @property
    def levels(self) -> dict[str, float]:
        """The level of each kind the environment must show now (for training)."""
        return {kind.name: kind.level(k) for kind, k in zip(self.kinds, self._k, strict=True)}

    @property
    def mastered(self) -> dict[str, float | None]:
        """The highest mastered level of each kind, ``None`` before stage 0 is mastered."""
        return {
            kind.name: None if k is None else kind.level(k)
            for kind, k in zip(self.kinds, self._mastered_k, strict=True)
        }

    @property
    def saturated(self) -> dict[str, bool]:
        """Whether each kind is saturated (never raised again)."""
        return dict(zip(self._names, self._saturated, strict=True))

    @property
    def raising(self) -> str | None:
        """The kind being trained at a raised level, ``None`` at stage 0 or when done."""
        return None if self._raising is None else self._names[self._raising]

    @property
    def stage(self) -> int:
        """Number of raises so far (0 while training at the start levels)."""
        return self._stage

    @property
    def done(self) -> bool:
        """Whether every kind is saturated, so training should stop."""
        return self._done

    @property
    def probing(self) -> bool:
        """Whether SkipAhead probes are pending; call :meth:`next_probe` until ``None``."""
        return bool(self._probe_queue)

    @property
    def confirming(self) -> bool:
        """Whether a confirmation evaluation is due at :attr:`confirmation_levels`; report
        it with :meth:`report_confirmation`."""
        return self._confirming is not None

    @property
    def confirmation_levels(self) -> dict[str, float] | None:
        """The levels the due confirmation evaluates, ``None`` if none is due."""
        if self._confirming is None:
            return None
        return self._pending_levels(*self._confirming)

    @property
    def evals_at_level(self) -> int:
        """Evaluations below threshold at the current level set."""
        return self._evals_at_level

    @property
    def skip_ahead_jumps(self) -> int:
        """Total number of steps jumped by passing SkipAhead probes."""
        return self._skip_ahead_jumps

    # ------------------------------------------------------------------ driver API
    def report(self, success: float, timesteps: int = 0) -> str:
        """Report the success rate of an evaluation at :attr:`levels` after training.

        :param success: success rate in [0, 1].
        :param timesteps: the learner's timestep count, stored in the history.
        :return: ``"mastered"``, ``"not_mastered"``, ``"saturated"`` (restore the model
            that mastered :attr:`mastered`) or, with ``confirm``, ``"confirm"``: evaluate
            again at the same levels and call :meth:`report_confirmation`.
        """
        if self._done:
            raise RuntimeError("the curriculum is done; no more evaluations are expected")
        if self._confirming is not None:
            raise RuntimeError("a confirmation is due; report it with report_confirmation()")
        if self._probe_queue:
            raise RuntimeError("SkipAhead probes are pending; report them with report_probe()")
        success = self._check_success(success)
        if success > self.threshold and self.confirm:
            self._confirming = ("train", None)
            self._log("confirming", self.raising, success, timesteps)
            return "confirm"
        return self._settle(success, timesteps)

    def report_confirmation(
        self, success: float, timesteps: int = 0, episodes: int | None = None
    ) -> str:
        """Report the confirmation evaluation at :attr:`confirmation_levels` (``episodes``:
        how many it played, needed by ``confirm_z``).

        :return: for a training evaluation, as :meth:`report` (``"mastered"``,
            ``"not_mastered"`` or ``"saturated"``); for a probe, ``"probe_passed"`` or
            ``"probe_failed"``.
        """
        if self._confirming is None:
            raise RuntimeError("no confirmation is due; see report() and report_probe()")
        success = self._check_success(success)
        passed = self.confirms(success, episodes)
        what, i = self._confirming
        self._confirming = None
        if not passed:
            name = self.raising if what == "train" else self._names[i]  # type: ignore[index]
            self._log("unconfirmed", name, success, timesteps, levels=self._pending_levels(what, i))
        if what == "probe":
            settled = self._settle_probe(success, timesteps, passed)
            return "probe_passed" if settled else "probe_failed"
        return self._settle(success, timesteps, passed)

    def confirms(self, success: float, episodes: int | None = None) -> bool:
        """Whether a confirmation at ``success`` over ``episodes`` passes: above the threshold,
        or with ``confirm_z`` its Wilson lower bound above it."""
        if self.confirm_z is None:
            return success > self.threshold
        if episodes is None or episodes < 1:
            raise ValueError("`confirm_z` needs the confirmation's episode count (`episodes`)")
        return wilson_lower_bound(success, episodes, self.confirm_z) > self.threshold

    def _pending_levels(self, what: str, i: int | None) -> dict[str, float]:
        levels = self.levels
        if what == "probe" and i is not None:
            levels[self._names[i]] = self.kinds[i].level(self._k[i] + 1)
        return levels

    def _settle(self, success: float, timesteps: int, passed: bool | None = None) -> str:
        kind = self.raising
        if success > self.threshold if passed is None else passed:
            self._mastered_k = list(self._k)
            self._log("mastered", kind, success, timesteps)
            if self._raising is None:
                self._probe_queue = [i for i, k in enumerate(self.kinds) if k.skip_ahead]
            elif self.kinds[self._raising].skip_ahead:
                self._probe_queue = [self._raising]
            self._advance(timesteps)
            return "mastered"

        self._evals_at_level += 1
        self._log("not_mastered", kind, success, timesteps)
        if self._evals_at_level < self._patience_now():
            return "not_mastered"
        if self._raising is None:  # stage 0 never mastered: nothing to raise from
            self._saturated = [True] * len(self.kinds)
            self._log("saturated", None, success, timesteps)
        else:
            i = self._raising
            mastered_k = self._mastered_k[i]
            assert mastered_k is not None  # a kind is raised only from a mastered level
            self._k[i] = mastered_k
            self._saturated[i] = True
            self._raising = None
            self._log("saturated", self._names[i], success, timesteps)
        self._advance(timesteps)
        return "saturated"

    def next_probe(self) -> dict[str, float] | None:
        """The levels to evaluate next without training, or ``None`` if no probe is pending."""
        if not self._probe_queue:
            return None
        i = self._probe_queue[0]
        levels = self.levels
        levels[self._names[i]] = self.kinds[i].level(self._k[i] + 1)
        return levels

    def report_probe(self, success: float, timesteps: int = 0) -> bool:
        """Report the success rate at the levels :meth:`next_probe` returned.

        :param success: success rate in [0, 1] of the probe evaluation.
        :param timesteps: the learner's timestep count, stored in the history.
        :return: whether the probe passed (its levels are now current and mastered); with
            ``confirm``, a probe above the threshold returns False and :attr:`confirming`
            is True: evaluate again and call :meth:`report_confirmation`.
        """
        if self._confirming is not None:
            raise RuntimeError("a confirmation is due; report it with report_confirmation()")
        if not self._probe_queue:
            raise RuntimeError("no SkipAhead probe is pending; see next_probe()")
        success = self._check_success(success)
        if success > self.threshold and self.confirm:
            i = self._probe_queue[0]
            self._confirming = ("probe", i)
            self._log("confirming", self._names[i], success, timesteps, levels=self.next_probe())
            return False
        return self._settle_probe(success, timesteps)

    def _settle_probe(self, success: float, timesteps: int, passed: bool | None = None) -> bool:
        i = self._probe_queue[0]
        name = self._names[i]
        passed = success > self.threshold if passed is None else passed
        if passed:
            self._k[i] += 1
            self._mastered_k[i] = self._k[i]
            self._skip_ahead_jumps += 1
            self._log("probe_passed", name, success, timesteps)
        else:
            self._probe_queue.pop(0)
            levels = self.levels
            levels[name] = self.kinds[i].level(self._k[i] + 1)
            self._log("probe_failed", name, success, timesteps, levels=levels)
        self._advance(timesteps)
        return passed

    # ------------------------------------------------------------------ internals
    def _patience_now(self) -> int:
        if self._raising is None:
            return self.patience if self.stage0_patience is None else self.stage0_patience
        own = self.kinds[self._raising].patience
        return self.patience if own is None else own

    def _advance(self, timesteps: int) -> None:
        """Drop probes that would exceed a limit; once none is left, raise the next kind."""
        while self._probe_queue:
            i = self._probe_queue[0]
            if self.kinds[i].within_limit(self._k[i] + 1):
                return  # a probe is pending for the driver
            self._probe_queue.pop(0)
        if self._raising is not None and not self._saturated[self._raising]:
            # Just mastered a raised level: the raised kind is no longer "being raised".
            self._raising = None
        n = len(self.kinds)
        start = -1 if self._last_raised is None else self._last_raised
        for offset in range(1, n + 1):
            i = (start + offset) % n
            if self._saturated[i]:
                continue
            kind = self.kinds[i]
            self._last_raised = i
            if not kind.within_limit(self._k[i] + 1):
                self._saturated[i] = True
                self._log("limit", kind.name, None, timesteps)
                continue
            self._k[i] += 1
            self._raising = i
            self._evals_at_level = 0
            self._stage += 1
            self._log("raised", kind.name, None, timesteps)
            return
        self._raising = None
        self._done = True
        self._log("done", None, None, timesteps)

    def _check_success(self, success: Any) -> float:
        if isinstance(success, bool) or not isinstance(success, (int, float)):
            raise ValueError(f"success rate must be a number in [0, 1], got {success!r}")
        if not 0 <= success <= 1:
            raise ValueError(f"success rate must be in [0, 1], got {success!r}")
        return float(success)

    def _log(
        self,
        event: str,
        kind: str | None,
        success: float | None,
        timesteps: int,
        levels: dict[str, float] | None = None,
    ) -> None:
        self.history.append(
            {
                "event": event,
                "kind": kind,
                "levels": self.levels if levels is None else levels,
                "success": success,
                "timesteps": int(timesteps),
            }
        )

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """The whole schedule (configuration and state) as JSON-serialisable data."""
        return {
            "config": {
                "kinds": [kind.to_dict() for kind in self.kinds],
                "threshold": self.threshold,
                "patience": self.patience,
                "stage0_patience": self.stage0_patience,
                "confirm": self.confirm,
                **({} if self.confirm_z is None else {"confirm_z": self.confirm_z}),
            },
            "state": {
                "k": list(self._k),
                "mastered_k": list(self._mastered_k),
                "saturated": list(self._saturated),
                "raising": self._raising,
                "last_raised": self._last_raised,
                "evals_at_level": self._evals_at_level,
                "stage": self._stage,
                "done": self._done,
                "probe_queue": list(self._probe_queue),
                "skip_ahead_jumps": self._skip_ahead_jumps,
                "confirming": None if self._confirming is None else list(self._confirming),
                "history": copy.deepcopy(self.history),
            },
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CurriculumSchedule:
        """Rebuild a schedule saved by :meth:`to_dict`; it continues exactly where it stopped."""
        try:
            config, state = data["config"], data["state"]
            kinds = {spec["name"]: KindSchedule(**spec) for spec in config["kinds"]}
            schedule = cls(
                kinds,
                threshold=config["threshold"],
                patience=config["patience"],
                stage0_patience=config.get("stage0_patience"),
                confirm=bool(config.get("confirm", False)),
                confirm_z=config.get("confirm_z"),
            )
            n = len(schedule.kinds)
            if not isinstance(state, Mapping):
                raise TypeError(f"state is {type(state).__name__}, not a mapping")
            for key in ("k", "mastered_k", "saturated", "probe_queue", "history"):
                if not isinstance(state[key], list):
                    raise TypeError(f"state[{key!r}] is {state[key]!r}, not a list")
            for key in ("k", "mastered_k", "saturated"):
                if len(state[key]) != n:
                    raise ValueError(f"state[{key!r}] has {len(state[key])} entries, not {n}")
            most = [_most_steps(kind) for kind in schedule.kinds]
            schedule._k = [_index(k, f"k[{i}]", most[i]) for i, k in enumerate(state["k"])]
            schedule._mastered_k = [
                None if k is None else _index(k, f"mastered_k[{i}]", most[i])
                for i, k in enumerate(state["mastered_k"])
            ]
            if not all(isinstance(v, bool) for v in state["saturated"]):
                raise TypeError(
                    f"state['saturated'] must hold true/false, got {state['saturated']!r}"
                )
            schedule._saturated = list(state["saturated"])
            for key in ("raising", "last_raised"):
                if state[key] is not None:
                    _index(state[key], key, n - 1)
            schedule._raising = state["raising"]
            schedule._last_raised = state["last_raised"]
            schedule._evals_at_level = _index(state["evals_at_level"], "evals_at_level", 10**9)
            schedule._stage = _index(state["stage"], "stage", 10**9)
            if not isinstance(state["done"], bool):
                raise TypeError(f"state['done'] must be true or false, got {state['done']!r}")
            schedule._done = state["done"]
            schedule._probe_queue = [_index(i, "probe_queue", n - 1) for i in state["probe_queue"]]
            schedule._skip_ahead_jumps = _index(
                state["skip_ahead_jumps"], "skip_ahead_jumps", 10**9
            )
            pending = state.get("confirming")
            if pending is not None and (
                not isinstance(pending, list)
                or len(pending) != 2
                or pending[0] not in ("train", "probe")
                or (pending[1] is not None and _index(pending[1], "confirming", n - 1) is None)
            ):
                raise ValueError(f"state['confirming'] is not a pending confirmation: {pending!r}")
            schedule._confirming = None if pending is None else (str(pending[0]), pending[1])
            if not all(isinstance(entry, Mapping) for entry in state["history"]):
                raise TypeError("state['history'] must be a list of evaluations")
            schedule.history = copy.deepcopy(list(state["history"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(
                f"not a saved {cls.__name__} (see to_dict()): {type(error).__name__}: {error}"
            ) from None
        return schedule

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(levels={self.levels}, mastered={self.mastered}, "
            f"stage={self._stage}, done={self._done})"
        )
