"""One observation space for every agent: zero-padding plus a one-hot indicator.

SuperSuit's ``pad_observations_v0`` and ``agent_indicator_v0`` do the same, but each converts
the parallel game to AEC and back, which more than halves the stepping speed here (SPEC
section 7). This wrapper stays parallel and costs one ``np.concatenate`` per agent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["PadWithIndicator"]


class PadWithIndicator(BaseParallelWrapper):
    """Zero-pad every observation to the longest and append a one-hot column block.

    :param env: a PettingZoo parallel game with flat ``Box`` observations.
    :param by: ``"role"`` (adversary / good agent, as SuperSuit's ``type_only``), ``"agent"``
        (one column per agent: breaks the symmetry of identical agents under a shared
        policy), or ``"none"`` (padding only).
    """

    def __init__(self, env: Any, by: str = "role") -> None:
        if by not in ("role", "agent", "none"):
            raise ValueError(f"`by` must be 'role', 'agent' or 'none', got {by!r}")
        super().__init__(env)
        agents = list(env.possible_agents)
        self.own_dims = {a: int(env.observation_space(a).shape[0]) for a in agents}
        width = max(self.own_dims.values())
        if by == "agent":
            groups = agents
        elif by == "role":
            groups = sorted({a.split("_")[0] for a in agents})
        else:
            groups = []
        self._suffix = {}
        for a in agents:
            pad = np.zeros(width - self.own_dims[a], dtype=np.float32)
            one_hot = np.zeros(len(groups), dtype=np.float32)
            if groups:
                one_hot[groups.index(a if by == "agent" else a.split("_")[0])] = 1.0
            self._suffix[a] = np.concatenate([pad, one_hot])
        size = width + len(groups)
        self._space = spaces.Box(-np.inf, np.inf, (size,), np.float32)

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
