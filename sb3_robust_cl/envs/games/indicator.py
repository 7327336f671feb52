"""One observation space for every agent: zero-padding plus a one-hot indicator.

SuperSuit's ``pad_observations_v0`` and ``agent_indicator_v0`` do the same, but each converts
the parallel game to AEC and back, which slowed simple_spread stepping from ~3.6k to ~2.1k
env-steps/s in one measurement here. This wrapper stays parallel and costs one
``np.concatenate`` per agent; the batched engine uses the same :class:`ObservationLayout`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["ObservationLayout", "PadWithIndicator", "observation_layout"]

INDICATORS = ("role", "agent", "none")


class ObservationLayout:
    """Where each agent's features sit in the shared observation: its own features first,
    zeros up to the widest agent's, then a one-hot block (by role or by agent).

    :param agent_names: the agents of one copy, in order.
    :param own_dims: each agent's own observation size.
    :param by: ``"role"`` (adversary / good agent, as SuperSuit's ``type_only``), ``"agent"``
        (one column per agent), or ``"none"`` (padding only).
    :param constant_columns: per agent, own columns that are the same in every state; they
        are left out of ``feature_mask`` (noise never touches them).
    """

    def __init__(
        self,
        agent_names: list[str],
        own_dims: list[int],
        by: str = "role",
        constant_columns: list[list[int]] | None = None,
    ) -> None:
        if by not in INDICATORS:
            raise ValueError(f"`by` must be one of {INDICATORS}, got {by!r}")
        self.own_dims = [int(d) for d in own_dims]
        self.width = max(self.own_dims)
        if by == "agent":
            groups = list(agent_names)
            keys = list(agent_names)
        elif by == "role":
            keys = [a.split("_")[0] for a in agent_names]
            groups = sorted(set(keys))
        else:
            groups, keys = [], []
        self.size = self.width + len(groups)
        #: ``(n_agents, size)`` what follows each agent's own features (padding, one-hot)
        self.suffix = np.zeros((len(agent_names), self.size), dtype=np.float32)
        for row, key in enumerate(keys):
            self.suffix[row, self.width + groups.index(key)] = 1.0
        #: ``(n_agents, size)`` True on each agent's own feature columns
        self.feature_mask = np.zeros((len(agent_names), self.size), dtype=bool)
        for row, dim in enumerate(self.own_dims):
            self.feature_mask[row, :dim] = True
            if constant_columns is not None:
                self.feature_mask[row, constant_columns[row]] = False


def observation_layout(
    par_env: Any, by: str, constant_columns: list[list[int]] | None = None
) -> ObservationLayout:
    """The :class:`ObservationLayout` of a PettingZoo parallel game."""
    agents = list(par_env.possible_agents)
    dims = [par_env.observation_space(a).shape[0] for a in agents]
    return ObservationLayout(agents, dims, by, constant_columns)


class PadWithIndicator(BaseParallelWrapper):
    """Zero-pad every observation to the longest and append a one-hot column block.

    :param env: a PettingZoo parallel game with flat ``Box`` observations.
    :param by: ``"role"`` (adversary / good agent, as SuperSuit's ``type_only``), ``"agent"``
        (one column per agent: breaks the symmetry of identical agents under a shared
        policy), or ``"none"`` (padding only).
    """

    def __init__(self, env: Any, by: str = "role") -> None:
        super().__init__(env)
        layout = observation_layout(env, by)
        agents = list(env.possible_agents)
        self.own_dims = dict(zip(agents, layout.own_dims))
        self._suffix = {
            a: layout.suffix[row, layout.own_dims[row] :] for row, a in enumerate(agents)
        }
        self._space = spaces.Box(-np.inf, np.inf, (layout.size,), np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._space

    def _extend(self, observations: dict) -> dict:
        return {
            a: np.concatenate([np.asarray(o, np.float32), self._suffix[a]])
            for a, o in observations.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._extend(observations), infos

    def step(self, actions: dict) -> Any:
        observations, rewards, terms, truncs, infos = self.env.step(actions)
        return self._extend(observations), rewards, terms, truncs, infos
