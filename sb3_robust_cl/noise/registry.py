"""The registry of noise kinds: one table that says everything the rest of the package needs
to know about a kind. Config, env building, training, sweeps, reports, evaluation and the CLI
read it; none of them names a kind.

Adding a kind is one :class:`NoiseKind` in :data:`KINDS` and the wrapper (or level holder) in
its own file (docs/noise.md walks through the dynamics kind as the example).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = [
    "KINDS",
    "NOISE_KINDS",
    "NoiseKind",
    "evaluable",
    "get_kind",
    "stack_order",
]


@dataclass(frozen=True)
class NoiseKind:
    """What one kind of uncertainty is and how the package treats it.

    :param name: the key users write (``--noise obs=0.3``, ``noise: {obs: 0.3}``).
    :param wrapper_name: the class in :mod:`sb3_robust_cl.noise.wrappers` that holds the
        kind's level (its ``std``) and applies it (:attr:`wrapper`; named, so that reading
        the registry imports no SB3); the curriculum finds it by its ``noise_kind``.
    :param stack_position: place in the wrapper stack, innermost (nearest the game) first.
    :param step: the default curriculum step (the paper's, where it has one).
    :param limit: the default curriculum limit; ``None``: the kind saturates only when
        patience runs out.
    :param max_level: the highest level accepted as input, with ``max_level_why`` saying why.
    :param acts_at_evaluation: whether the kind changes what an evaluation sees. Reward noise
        only changes what the learner is paid, so an evaluation holds it at 0.
    :param may_probe: whether SkipAhead may probe the kind (an evaluation without training
        tells something about a level only when the kind acts at evaluation).
    :param label: the name in reports and plots (the paper's symbol).
    :param backends: the env backends that can apply it (``None``: every backend).
    """

    name: str
    wrapper_name: str
    stack_position: int
    step: float
    limit: float | None
    max_level: float
    max_level_why: str
    acts_at_evaluation: bool
    may_probe: bool
    label: str
    backends: tuple[str, ...] | None = None

    @property
    def wrapper(self) -> type[VecNoiseWrapper]:
        """The ``VecEnvWrapper`` class of the kind (imported on first use)."""
        from sb3_robust_cl.noise import wrappers

        return getattr(wrappers, self.wrapper_name)

    def curriculum_spec(self) -> dict[str, Any]:
        """The kind's default curriculum settings (``step``, ``limit``, ``skip_ahead``)."""
        spec: dict[str, Any] = {"step": self.step, "skip_ahead": self.may_probe}
        if self.limit is not None:
            spec["limit"] = self.limit
        return spec


KINDS: dict[str, NoiseKind] = {
    kind.name: kind
    for kind in (
        NoiseKind(
            name="obs",
            wrapper_name="VecObservationNoise",
            stack_position=2,
            step=0.05,
            limit=None,
            max_level=100.0,
            max_level_why="observations are positions and velocities of order 1",
            acts_at_evaluation=True,
            may_probe=True,
            label="observation mu",
        ),
        NoiseKind(
            name="action",
            wrapper_name="VecActionNoise",
            stack_position=1,
            step=0.1,
            limit=None,
            max_level=100.0,
            max_level_why="actions are in [0, 1]",
            acts_at_evaluation=True,
            may_probe=True,
            label="action nu",
        ),
        NoiseKind(
            name="reward",
            wrapper_name="VecRewardNoise",
            stack_position=3,
            step=1.0,
            limit=None,
            max_level=10_000.0,
            max_level_why="rewards are of order 1 to 100 per step",
            acts_at_evaluation=False,
            may_probe=False,
            label="reward epsilon",
        ),
        NoiseKind(
            name="dynamics",
            wrapper_name="VecDynamicsNoise",
            stack_position=0,
            step=0.05,
            limit=0.5,
            max_level=1.0,
            max_level_why="the level is the spread of the factors 1 + x on each agent's mass "
            "and control gain: at 1 (truncate 2) they already span 0.1 (the floor) to 3",
            acts_at_evaluation=True,
            may_probe=True,
            label="dynamics delta",
            backends=("batched",),
        ),
    )
}

#: Every kind's name, in the registry's order (the order of tables and columns).
NOISE_KINDS: tuple[str, ...] = tuple(KINDS)


def get_kind(name: Any, where: str = "") -> NoiseKind:
    """The kind called ``name``; an unknown name is a ``ValueError`` that names the kinds
    (and ``where`` the name was found)."""
    kind = KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        close = difflib.get_close_matches(str(name), NOISE_KINDS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        place = f" in {where}" if where else ""
        raise ValueError(
            f"unknown noise kind {name!r}{place}: {hint}use one of {', '.join(NOISE_KINDS)}"
        )
    return kind


def stack_order(names: Iterable[str] = NOISE_KINDS) -> list[NoiseKind]:
    """The kinds called ``names`` in wrapper-stack order, innermost first."""
    return sorted((get_kind(n) for n in names), key=lambda k: k.stack_position)


def evaluable(levels: Mapping[str, Any]) -> dict[str, Any]:
    """``levels`` without the kinds that do not act at evaluation."""
    return {k: v for k, v in levels.items() if get_kind(k).acts_at_evaluation}
