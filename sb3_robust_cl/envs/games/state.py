"""The true state of B copies of an MPE world, as arrays: what success rules, scripted
policies and the renderer read, whichever backend produced it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["WorldState", "distances", "world_state_of"]


@dataclass(frozen=True)
class WorldState:
    """Positions and sizes of every entity of ``B`` game copies.

    :param agent_pos: ``(B, n_agents, 2)`` true positions.
    :param agent_vel: ``(B, n_agents, 2)`` true velocities.
    :param landmark_pos: ``(B, n_landmarks, 2)``.
    :param goal: ``(B,)`` index of the goal landmark (keep-away, deception), -1 if none.
    :param agent_size: ``(n_agents,)`` radii.
    :param landmark_size: ``(n_landmarks,)`` radii.
    :param is_adversary: ``(n_agents,)`` bool.
    """

    agent_pos: np.ndarray
    agent_vel: np.ndarray
    landmark_pos: np.ndarray
    goal: np.ndarray
    agent_size: np.ndarray
    landmark_size: np.ndarray
    is_adversary: np.ndarray

    @property
    def n_copies(self) -> int:
        return int(self.agent_pos.shape[0])

    @property
    def goal_pos(self) -> np.ndarray:
        """``(B, 2)`` position of each copy's goal landmark."""
        return self.landmark_pos[np.arange(self.n_copies), self.goal]

    def agent_landmark_distances(self) -> np.ndarray:
        """``(B, n_agents, n_landmarks)`` centre distances, computed as mpe2 does."""
        return distances(self.agent_pos[:, :, None, :] - self.landmark_pos[:, None, :, :])


def distances(delta: np.ndarray) -> np.ndarray:
    """Euclidean length over the last axis (of size 2), bit-identical to mpe2's
    ``np.sqrt(np.sum(np.square(delta)))`` on one pair."""
    return np.sqrt(np.square(delta[..., 0]) + np.square(delta[..., 1]))


def world_state_of(worlds: list[Any]) -> WorldState:
    """The :class:`WorldState` of a list of mpe2 ``World`` objects (one per copy)."""
    first = worlds[0]
    has_goal = getattr(type(first.agents[0]), "goal_a", None) is not None
    goal = [w.landmarks.index(w.agents[0].goal_a) if has_goal else -1 for w in worlds]
    return WorldState(
        agent_pos=np.array([[a.state.p_pos for a in w.agents] for w in worlds], dtype=np.float64),
        agent_vel=np.array([[a.state.p_vel for a in w.agents] for w in worlds], dtype=np.float64),
        landmark_pos=np.array(
            [[lm.state.p_pos for lm in w.landmarks] for w in worlds], dtype=np.float64
        ),
        goal=np.asarray(goal, dtype=np.int64),
        agent_size=np.array([a.size for a in first.agents], dtype=np.float64),
        landmark_size=np.array([lm.size for lm in first.landmarks], dtype=np.float64),
        is_adversary=np.array([bool(getattr(a, "adversary", False)) for a in first.agents]),
    )
