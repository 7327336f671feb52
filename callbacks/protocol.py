"""What :class:`~sb3_cl_callbacks.CurriculumCallback` needs from a curriculum algorithm.

A curriculum algorithm is a *schedule*: a pure state machine (no SB3 inside) that says which
level of each difficulty kind the environments must show, and learns from the success rates
the callback reports. :class:`Schedule` is all the callback requires; the lookahead extras
are optional capabilities, each a small protocol of its own that the callback checks with
``isinstance`` before using it:

- :class:`SupportsProbes`: evaluations without training at higher levels (SkipAhead);
- :class:`SupportsConfirmation`: a second, larger evaluation before a success counts;
- :class:`SupportsTimesteps`: levels that move with the learner's timesteps between
  evaluations (the callback tells the schedule the time every ``update_freq`` calls).

:class:`~sb3_cl_callbacks.CurriculumSchedule` (the lookahead curriculum) has the first two;
:class:`~sb3_cl_callbacks.LinearRampSchedule` has only the last. A schedule with none of them
is a few lines: see "Writing your own curriculum algorithm" in ``docs/callbacks.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

__all__ = [
    "OUTCOMES",
    "Schedule",
    "SupportsConfirmation",
    "SupportsProbes",
    "SupportsTimesteps",
    "missing_members",
]

#: What :meth:`Schedule.report` may return, and what the callback does on each.
OUTCOMES = (
    "mastered",  # the levels beat the threshold: the callback keeps the model as the mastered one
    "not_mastered",  # nothing to do but train on
    "saturated",  # give up the current levels: the callback restores the mastered model
    "confirm",  # only with SupportsConfirmation: evaluate again at confirmation_levels
)


@runtime_checkable
class Schedule(Protocol):
    """The minimum a curriculum algorithm implements to be driven by the callback.

    The callback sets :attr:`levels` on the training and evaluation envs, evaluates every
    ``eval_freq`` calls and hands the success rate to :meth:`report`; the outcome tells it
    whether to keep the model (``"mastered"``) or put the kept one back (``"saturated"``).
    When :attr:`done`, it restores the mastered model and stops ``learn`` (or, with
    ``train_on``, trains on at :attr:`levels` and evaluates at :attr:`mastered`).

    :attr:`history` entries are dicts ``{"event", "kind", "levels", "success", "timesteps"}``
    (:data:`~sb3_cl_callbacks.EVENTS` names the lookahead's); the callback prints them with
    ``verbose=1`` and saves them with the state.

    :meth:`to_dict` returns JSON data ``{"config": ..., "state": ...}``: ``config`` is what
    the schedule was built with (a resume with a different one is refused), ``state`` what
    changed since, with the ``history`` list in it. ``from_dict`` (a classmethod) rebuilds a
    schedule that continues exactly where the saved one stopped.
    """

    #: Short name of the algorithm (e.g. ``"lookahead"``, ``"ramp"``), written in the
    #: callback's state file: resuming a state written by another algorithm is refused.
    algorithm: ClassVar[str]
    #: Success rate in (0, 1) that a success must beat; the callback's held evaluations
    #: (``train_on``) use it too.
    threshold: float
    history: list[dict[str, Any]]

    @property
    def levels(self) -> dict[str, float]:
        """The level of each kind the training env must show now (the keys are the kinds)."""
        ...

    @property
    def mastered(self) -> dict[str, float | None]:
        """The levels the kept model mastered, ``None`` for a kind with none yet."""
        ...

    @property
    def done(self) -> bool:
        """Whether the curriculum is over (no more :meth:`report` calls are expected)."""
        ...

    def report(self, success: float, timesteps: int) -> str:
        """Take the success rate of an evaluation at :attr:`levels` made at ``timesteps``
        agent-steps; return one of :data:`OUTCOMES`."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Configuration and state as JSON data ``{"config": ..., "state": ...}``."""
        ...

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Schedule:
        """Rebuild a schedule saved by :meth:`to_dict`."""
        ...


@runtime_checkable
class SupportsProbes(Protocol):
    """SkipAhead: after a ``"mastered"``, the callback evaluates (without training) at each
    level set :meth:`next_probe` returns until it returns ``None``; only the evaluation env
    is moved. A schedule that never probes simply lacks these methods."""

    def next_probe(self) -> dict[str, float] | None:
        """The levels to evaluate next without training, ``None`` when no probe is due."""
        ...

    def report_probe(self, success: float, timesteps: int) -> bool:
        """Take the success rate at the levels :meth:`next_probe` returned; return whether
        the probe passed. With :class:`SupportsConfirmation`, a probe may set
        :attr:`~SupportsConfirmation.confirming` instead."""
        ...


@runtime_checkable
class SupportsConfirmation(Protocol):
    """A success only counts once a second evaluation (``confirm_episodes`` episodes) agrees.

    The callback requires ``confirm_episodes`` exactly when :attr:`confirm` is true.
    """

    #: Whether this schedule asks for confirmations (``report`` may return ``"confirm"``).
    confirm: bool

    @property
    def confirming(self) -> bool:
        """Whether a confirmation is due (after :meth:`report` or a probe)."""
        ...

    @property
    def confirmation_levels(self) -> dict[str, float] | None:
        """The levels the due confirmation evaluates at, ``None`` if none is due."""
        ...

    def report_confirmation(
        self, success: float, timesteps: int, episodes: int | None = None
    ) -> str:
        """Take the confirmation's success rate (over ``episodes`` episodes); return an
        outcome as :meth:`Schedule.report` (or, for a probe, ``"probe_passed"``/
        ``"probe_failed"``)."""
        ...


@runtime_checkable
class SupportsTimesteps(Protocol):
    """Levels that move with the learner's timesteps, not only at evaluations.

    The callback calls :meth:`set_timesteps` at training start, every ``update_freq``
    callback calls and before each evaluation, and sets :attr:`Schedule.levels` on the envs
    whenever they changed. :meth:`Schedule.report` receives the timesteps too.
    """

    def set_timesteps(self, timesteps: int) -> None:
        """The learner has made ``timesteps`` agent-steps (``model.num_timesteps``)."""
        ...


def missing_members(obj: Any, protocol: type = Schedule) -> list[str]:
    """The members of ``protocol`` that ``obj`` lacks: ``[]`` when it implements it.

    ``isinstance(obj, protocol)`` says only yes or no; this says what to add.
    """
    names = [name for name in vars(protocol) if not name.startswith("_")]
    names += [name for name in getattr(protocol, "__annotations__", {}) if name not in names]
    return [name for name in names if not hasattr(obj, name)]
