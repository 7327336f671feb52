"""What both backends' SB3 VecEnvs share: one sub-env per agent of every game copy.

Sub-env ``i`` is agent ``i % n_agents`` of copy ``i // n_agents``, in the game's
``possible_agents`` order. Both backends

- seed copy ``c`` with the ``c``-th child of ``SeedSequence(seed)`` (``seed + i`` schemes
  overlap across seeds; SuperSuit's unseeded copies are clones with one RNG state), and
  continue each copy's own stream at later resets, as SB3 expects;
- accept a policy's ``Discrete(5)`` actions, its ``Box(0, 1, (5,))`` actions, or float
  ``(num_envs, 5)`` rows that are executed as given, unclipped, through mpe2's continuous
  interface (action ``k`` is the one-hot ``e_k``, which mpe2 maps to the same force as
  discrete action ``k``): that is how action noise reaches the game;
- report a time limit as ``info["TimeLimit.truncated"] = True`` with the
  ``terminal_observation``, so the learner bootstraps instead of treating it as an end;
- expose the true state as a :class:`~sb3_robust_cl.envs.games.state.WorldState`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from sb3_robust_cl.envs.games.state import WorldState

__all__ = ["ACTION_DIM", "SharedPolicyVecEnv"]

ACTION_DIM = 5


class SharedPolicyVecEnv(VecEnv):
    """Base of the shared-policy VecEnvs (see the module doc).

    :param n_copies: game copies.
    :param agent_names: agent names of one copy, in sub-env order.
    :param observation_space: one agent's (shared) observation space.
    :param obs_feature_mask: ``(n_agents, obs_dim)`` bool, True where an observation column
        is the game's own (False for padding and the indicator); tiled over copies.
    :param action_space: the policy's action space; ``None`` gives ``Box(0, 1, (5,))`` if
        ``continuous_actions`` else ``Discrete(5)``, executed through mpe2's continuous
        interface.
    :param continuous_actions: see ``action_space``.
    :param game: the game id, for reference.
    """

    def __init__(
        self,
        n_copies: int,
        agent_names: Sequence[str],
        observation_space: spaces.Space,
        obs_feature_mask: np.ndarray,
        *,
        action_space: spaces.Space | None = None,
        continuous_actions: bool = False,
        game: str = "",
    ) -> None:
        self.game = game
        self.n_agents = len(agent_names)
        self.n_copies = int(n_copies)
        num_envs = self.n_agents * self.n_copies
        self.agent_names = [name for _ in range(self.n_copies) for name in agent_names]
        self.copy_index = np.repeat(np.arange(self.n_copies), self.n_agents)
        mask = np.asarray(obs_feature_mask, dtype=bool)
        if mask.shape[0] == self.n_agents and num_envs != self.n_agents:
            mask = np.tile(mask, (self.n_copies, 1))
        self.obs_feature_mask = mask
        self.continuous_actions = continuous_actions
        #: float one-hot rows reach the game's continuous interface (for action noise)
        self.accepts_one_hot_actions = action_space is None
        if action_space is None:
            if continuous_actions:
                action_space = spaces.Box(0.0, 1.0, (ACTION_DIM,), np.float32)
            else:
                action_space = spaces.Discrete(ACTION_DIM)
        super().__init__(num_envs, observation_space, action_space)
        if self.accepts_one_hot_actions:
            self.render_mode = "rgb_array"  # the MPE games are drawn from their state
        self._one_hot = np.eye(ACTION_DIM, dtype=np.float32)
        self._base_seed: int | None = None
        self._started = False

    # --- seeding -----------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next ``reset``: copy ``c`` gets the ``c``-th child of ``SeedSequence(seed)``.
        Later resets without a seed continue each copy's stream (SB3's convention)."""
        self._base_seed = None if seed is None else int(seed)
        return [self._base_seed] * self.num_envs

    def _next_copy_seeds(self) -> list[int | None]:
        """Per-copy seeds for a ``reset``: children of the seed, or None to continue."""
        if self._base_seed is None and self._started:
            seeds: list[int | None] = [None] * self.n_copies
        else:
            sequence = np.random.SeedSequence(self._base_seed)  # fresh entropy if None
            seeds = [int(s) for s in sequence.generate_state(self.n_copies, dtype=np.uint32)]
        self._base_seed = None
        self._started = True
        return seeds

    # --- actions -----------------------------------------------------------------------
    def _game_actions(self, actions: np.ndarray) -> np.ndarray:
        """The ``(num_envs, 5)`` float32 rows the game's continuous interface executes."""
        actions = np.asarray(actions)
        if actions.ndim == 2 and actions.shape[1] == ACTION_DIM and actions.dtype.kind == "f":
            return actions.astype(np.float32, copy=False)
        if not self.continuous_actions:
            return self._one_hot[actions.reshape(self.num_envs).astype(np.int64)]
        return actions.reshape(self.num_envs, ACTION_DIM).astype(np.float32)

    # --- state -------------------------------------------------------------------------
    def world_state(self) -> WorldState:
        """The true state of every copy (positions, velocities, goals, sizes)."""
        raise NotImplementedError

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """A picture of copy 0's world (``"rgb_array"``), drawn by mpe2's renderer."""
        if mode not in (None, "rgb_array"):
            raise ValueError(f"render mode must be 'rgb_array', got {mode!r}")
        images = self.get_images(copies=[0])
        return images[0] if images else None

    #: draws a copy's world from :meth:`world_state` (``games.render``); None draws nothing
    renderer: Any = None

    def get_images(self, copies: Sequence[int] | None = None) -> Sequence[np.ndarray | None]:
        """One picture per game copy (not per sub-env: the agents of a copy share a world)."""
        copies = range(self.n_copies) if copies is None else copies
        if self.renderer is None:
            return self._images_without_renderer(copies)
        state = self.world_state()
        return [self.renderer.draw(state, c) for c in copies]

    def _images_without_renderer(self, copies: Sequence[int]) -> list[np.ndarray | None]:
        return [None for _ in copies]

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
