"""Pictures of a game copy, drawn by mpe2's own renderer from a
:class:`~sb3_robust_cl.envs.games.state.WorldState` (so both backends draw the same world)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from sb3_robust_cl.envs.games.state import WorldState

__all__ = ["WorldRenderer"]


class _GoalOnly:
    """Stands in for a generator in ``reset_world`` so mpe2 paints its colours for a given
    goal; the positions it draws are overwritten afterwards."""

    def __init__(self, goal: int) -> None:
        self.goal = goal

    def integers(self, *args: Any, **kwargs: Any) -> int:
        return self.goal

    def uniform(self, low: float, high: float, size: Any = None) -> np.ndarray:
        return np.zeros(size)


class WorldRenderer:
    """Keeps one mpe2 game in ``rgb_array`` mode and draws any copy's state with it.

    :param raw_env_fn: the game's mpe2 ``raw_env`` constructor.
    :param game_kwargs: the game's own kwargs (``N``, ...).
    """

    def __init__(self, raw_env_fn: Callable[..., Any], game_kwargs: Mapping[str, Any]) -> None:
        self._raw_env_fn = raw_env_fn
        self._kwargs = dict(game_kwargs)
        self._raw: Any = None

    def draw(self, state: WorldState, copy: int) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 picture of copy ``copy``."""
        if self._raw is None:
            self._raw = self._raw_env_fn(render_mode="rgb_array", **self._kwargs)
            self._raw.reset(seed=0)
        raw = self._raw
        world = raw.world
        goal = int(state.goal[copy])
        raw.scenario.reset_world(world, _GoalOnly(max(goal, 0)))
        for i, agent in enumerate(world.agents):
            agent.state.p_pos = state.agent_pos[copy, i].copy()
            agent.state.p_vel = state.agent_vel[copy, i].copy()
        for i, landmark in enumerate(world.landmarks):
            landmark.state.p_pos = state.landmark_pos[copy, i].copy()
        return raw.render()

    def close(self) -> None:
        if self._raw is not None:
            self._raw.close()
            self._raw = None
