"""An SB3 ``VecEnv`` over SuperSuit's concatenated MPE game copies: one sub-env per agent.

SuperSuit (``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``) does the vectorising;
this adapter gives it what SB3 needs and SuperSuit lacks (SPEC section 7):

- seeding: every game copy gets its own seed drawn from one ``SeedSequence``, so copies
  never overlap across seeds (``seed + i`` schemes do), and unseeded copies never start
  identical (SuperSuit's copies are clones with the same RNG state);
- time limits: an episode that ends by ``max_cycles`` is reported as SB3 expects,
  ``info["TimeLimit.truncated"] = True`` with the ``terminal_observation``, so the learner
  bootstraps instead of treating it as a true end;
- actions: the games always run mpe2's continuous interface. A discrete policy's action
  ``k`` is executed as the one-hot 5-vector ``e_k`` (which mpe2 maps to the same force as
  discrete action ``k``), and a float ``(num_envs, 5)`` array is executed as given, unclipped:
  that is how action noise reaches the game (see ``VecActionNoise``);
- ``get_attr``/``set_attr``/``env_method`` reach the game copy that holds each agent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

__all__ = ["MultiAgentVecEnv"]

ACTION_DIM = 5


class MultiAgentVecEnv(VecEnv):
    """Shared-policy view of ``n_copies`` MPE games: sub-env ``i`` is agent ``i % n_agents`` of
    copy ``i // n_agents``.

    :param concat_env: SuperSuit ``ConcatVecEnv`` (``base_class="gymnasium"``, ``num_cpus=0``).
    :param agent_names: agent names of one copy, in sub-env order.
    :param obs_feature_mask: ``(num_envs, obs_dim)`` bool, True where an observation column
        is the game's own (False for padding and the role indicator).
    :param continuous_actions: the policy's action space: ``Box(0, 1, (5,))`` if True, else
        ``Discrete(5)``.
    :param game: the mpe2 game id, for reference.
    """

    accepts_one_hot_actions = True

    def __init__(
        self,
        concat_env: Any,
        agent_names: Sequence[str],
        obs_feature_mask: np.ndarray,
        *,
        continuous_actions: bool = False,
        game: str = "",
    ) -> None:
        self.concat_env = concat_env
        self.game = game
        self.n_agents = len(agent_names)
        self.n_copies = len(concat_env.vec_envs)
        num_envs = self.n_agents * self.n_copies
        self.agent_names = [name for _ in range(self.n_copies) for name in agent_names]
        self.copy_index = np.repeat(np.arange(self.n_copies), self.n_agents)
        self.obs_feature_mask = np.asarray(obs_feature_mask, dtype=bool)
        self.continuous_actions = continuous_actions
        if continuous_actions:
            action_space: spaces.Space = spaces.Box(0.0, 1.0, (ACTION_DIM,), np.float32)
        else:
            action_space = spaces.Discrete(ACTION_DIM)
        super().__init__(num_envs, concat_env.observation_space, action_space)
        self._one_hot = np.eye(ACTION_DIM, dtype=np.float32)
        self._base_seed: int | None = None
        self._started = False
        self._actions: np.ndarray | None = None

    @property
    def games(self) -> list[Any]:
        """The parallel game of every copy (outermost wrapper), in copy order."""
        return [vec.par_env for vec in self.concat_env.vec_envs]

    @property
    def worlds(self) -> list[Any]:
        """The true MPE world of every copy (positions: ``world.agents[i].state.p_pos``)."""
        return [game.unwrapped.world for game in self.games]

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next ``reset``: copy ``c`` gets the ``c``-th child of ``SeedSequence(seed)``.
        Later resets without a seed continue each copy's stream (SB3's convention)."""
        self._base_seed = None if seed is None else int(seed)
        return [self._base_seed] * self.num_envs

    def _copy_seeds(self) -> list[int | None]:
        if self._base_seed is None and self._started:
            return [None] * self.n_copies  # continue each copy's own stream
        # first reset without a seed: fresh entropy, since SuperSuit's copies are clones
        sequence = np.random.SeedSequence(self._base_seed)
        return [int(s) for s in sequence.generate_state(self.n_copies, dtype=np.uint32)]

    def reset(self) -> np.ndarray:
        seeds = self._copy_seeds()
        self._base_seed = None
        self._started = True
        observations, infos = [], []
        for vec, seed in zip(self.concat_env.vec_envs, seeds):
            obs, info = vec.reset(seed=seed)
            observations.append(obs)
            infos.extend(info)
        self.reset_infos = infos
        self._reset_options()
        return self.concat_env.concat_obs(observations)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.ndim == 2 and actions.shape[1] == ACTION_DIM and actions.dtype.kind == "f":
            self._actions = actions.astype(np.float32, copy=False)
        elif not self.continuous_actions:
            self._actions = self._one_hot[actions.reshape(self.num_envs).astype(np.int64)]
        else:
            self._actions = actions.reshape(self.num_envs, ACTION_DIM).astype(np.float32)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terms, truncs, infos = self.concat_env.step(self._actions)
        terms = np.asarray(terms, dtype=bool)
        truncs = np.asarray(truncs, dtype=bool)
        dones = terms | truncs
        for i in np.flatnonzero(dones):
            infos[i]["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.concat_env.close()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.concat_env.render()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [game.render() for game in self.games]

    def _targets(self, indices: VecEnvIndices) -> list[Any]:
        games = self.games
        return [games[self.copy_index[i]] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(game.unwrapped, attr_name) for game in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for game in self._targets(indices):
            setattr(game.unwrapped, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            getattr(game.unwrapped, method_name)(*method_args, **method_kwargs)
            for game in self._targets(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
