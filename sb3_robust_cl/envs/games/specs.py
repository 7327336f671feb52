"""The three MPE games of the paper: their ids, aliases, goal conditions and engines.

Success is decided from the world's true state (never from noisy observations), with
distances taken from the entity sizes: an agent "occupies" a landmark, or "reaches" a goal,
when the two discs overlap, i.e. their centres are closer than the sum of their radii
(:mod:`sb3_robust_cl.envs.games.success`; ``docs/success.md`` states and justifies each one).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sb3_robust_cl.envs.games.engine import ENGINES, BatchedMPE
from sb3_robust_cl.envs.games.mpe2_versions import import_game
from sb3_robust_cl.envs.games.success import GoalFn, good_agent_at_goal, spread_occupied

__all__ = ["GAMES", "GameSpec", "get_game", "is_adversary", "resolve_game"]


def is_adversary(agent_name: str) -> bool:
    """mpe2 names the adversaries ``adversary_<i>``; every other agent plays the good side."""
    return str(agent_name).startswith("adversary")


@dataclass(frozen=True)
class GameSpec:
    """What the plugin needs to know about one MPE game."""

    #: the id runs, zoo entries and sweeps use: the mpe2 1.1 name, the same game on 1.2
    id: str
    #: the game's mpe2 module under any supported release's name (``mpe2_versions``)
    module: str
    paper_name: str
    aliases: tuple[str, ...]
    goal_met: GoalFn
    default_noise_agents: str  # "all" or "good": the paper's setting

    @property
    def engine(self) -> type[BatchedMPE]:
        """The batched engine of this game."""
        return ENGINES[self.id]

    def raw_env_fn(self) -> Callable[..., Any]:
        """The installed mpe2's ``raw_env`` constructor for this game (imported lazily).

        :raises UnsupportedMPE2Error: mpe2 is missing or outside the supported range.
        """
        return import_game(self.module).raw_env

    def is_adversary(self, agent_name: str) -> bool:
        return is_adversary(agent_name)


GAMES: dict[str, GameSpec] = {
    spec.id: spec
    for spec in (
        GameSpec(
            id="simple_spread_v3",
            module="simple_spread_v3",
            paper_name="Cooperative Navigation",
            aliases=("cooperative_navigation", "cn", "simple_spread", "simple_spread_v4"),
            goal_met=spread_occupied,
            default_noise_agents="all",
        ),
        GameSpec(
            id="simple_push_v3",
            module="simple_push_v3",
            paper_name="Keep Away",
            aliases=("keep_away", "ka", "simple_push"),
            goal_met=good_agent_at_goal,
            default_noise_agents="good",
        ),
        GameSpec(
            id="simple_adversary_v3",
            module="simple_adversary_v3",
            paper_name="Physical Deception",
            aliases=("physical_deception", "pd", "simple_adversary"),
            goal_met=good_agent_at_goal,
            default_noise_agents="good",
        ),
    )
}

_ALIASES = {alias: spec.id for spec in GAMES.values() for alias in (spec.id, *spec.aliases)}


def resolve_game(name: str) -> str:
    """Map a game id or paper alias (case and ``-``/space-insensitive) to its mpe2 id.

    :raises ValueError: for an unknown name, suggesting the closest id.
    """
    key = str(name).strip().lower().replace("-", "_").replace(" ", "_")
    if key in _ALIASES:
        return _ALIASES[key]
    close = difflib.get_close_matches(key, list(_ALIASES), n=1, cutoff=0.5)
    hint = f"did you mean {_ALIASES[close[0]]!r}? " if close else ""
    raise ValueError(
        f"unknown game {name!r}: {hint}known games: {', '.join(GAMES)}; for another "
        "PettingZoo game pass a factory, make_vec_env(lambda: game.parallel_env(), n_envs)"
    )


def get_game(name: str) -> GameSpec:
    """The :class:`GameSpec` of a game id or alias."""
    return GAMES[resolve_game(name)]
