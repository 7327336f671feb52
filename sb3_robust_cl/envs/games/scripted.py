"""Hand-written reference policies: success-rule sanity checks and evaluation baselines.

They read the true world (``venv.world_state()``, either backend), so they serve to calibrate the success rules
(a policy that solves the game must score high, one that stands still must score low), not
as learners.
"""

from __future__ import annotations

from itertools import permutations
from typing import Any

import numpy as np

__all__ = ["random_actions", "spread_assignment_actions", "still_actions"]


def still_actions(venv: Any) -> np.ndarray:
    """Discrete no-op for every agent."""
    return np.zeros(venv.num_envs, dtype=np.int64)


def random_actions(venv: Any, rng: np.random.Generator) -> np.ndarray:
    """Uniform discrete actions."""
    return rng.integers(0, 5, size=venv.num_envs)


def _toward(offset: np.ndarray, deadband: float) -> int:
    if np.abs(offset).max() < deadband:
        return 0
    if abs(offset[0]) >= abs(offset[1]):
        return 2 if offset[0] > 0 else 1
    return 4 if offset[1] > 0 else 3


def spread_assignment_actions(
    venv: Any, *, lookahead: float = 0.5, deadband: float = 0.03
) -> np.ndarray:
    """Cooperative navigation: agents take the landmark assignment of least total distance
    and steer to it, braking with a velocity lookahead (discrete actions)."""
    actions = np.zeros(venv.num_envs, dtype=np.int64)
    n_agents = venv.n_agents
    state = venv.world_state()
    for copy in range(state.n_copies):
        agents = state.agent_pos[copy]
        velocities = state.agent_vel[copy]
        landmarks = state.landmark_pos[copy]
        best = min(
            permutations(range(len(landmarks)), n_agents),
            key=lambda p: np.linalg.norm(landmarks[list(p)] - agents, axis=1).sum(),
        )
        for i, target in enumerate(best):
            offset = landmarks[target] - (agents[i] + lookahead * velocities[i])
            actions[copy * n_agents + i] = _toward(offset, deadband)
    return actions
