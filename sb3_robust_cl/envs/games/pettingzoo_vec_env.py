"""The ``pettingzoo`` backend: an SB3 ``VecEnv`` over SuperSuit's concatenated copies of any
PettingZoo parallel game (mpe2's, or a user's own).

SuperSuit (``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``) does the vectorising;
:class:`~sb3_robust_cl.envs.games.shared_vec_env.SharedPolicyVecEnv` adds what SB3 needs and
SuperSuit lacks (seeding, time limits, one-hot actions);
``get_attr``/``set_attr``/``env_method`` reach the game copy that holds each agent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from sb3_robust_cl.envs.games.render import WorldRenderer
from sb3_robust_cl.envs.games.shared_vec_env import SharedPolicyVecEnv
from sb3_robust_cl.envs.games.state import WorldState, world_state_of

__all__ = ["MultiAgentVecEnv"]


class MultiAgentVecEnv(SharedPolicyVecEnv):
    """Shared-policy view of SuperSuit's ``n_copies`` game copies.

    :param concat_env: SuperSuit ``ConcatVecEnv`` (``base_class="gymnasium"``, ``num_cpus=0``).
    :param agent_names: agent names of one copy, in sub-env order.
    :param obs_feature_mask: ``(n_agents, obs_dim)`` bool, True on a game's own columns.
    :param action_space: None for the MPE games (run through mpe2's continuous interface,
        see :class:`SharedPolicyVecEnv`); a user's game passes its own action space, and
        actions go to it unchanged.
    :param continuous_actions: with ``action_space=None``: ``Box(0, 1, (5,))`` or ``Discrete(5)``.
    :param game: the game id, for reference.
    :param renderer: draws a copy's world for ``render``/``get_images`` (MPE games).
    """

    def __init__(
        self,
        concat_env: Any,
        agent_names: Sequence[str],
        obs_feature_mask: np.ndarray,
        *,
        action_space: spaces.Space | None = None,
        continuous_actions: bool = False,
        game: str = "",
        renderer: WorldRenderer | None = None,
    ) -> None:
        self.concat_env = concat_env
        self.renderer = renderer
        super().__init__(
            len(concat_env.vec_envs),
            agent_names,
            concat_env.observation_space,
            obs_feature_mask,
            action_space=action_space,
            continuous_actions=continuous_actions,
            game=game,
        )
        self._actions: np.ndarray | None = None

    @property
    def games(self) -> list[Any]:
        """The parallel game of every copy (outermost wrapper), in copy order."""
        return [vec.par_env for vec in self.concat_env.vec_envs]

    @property
    def worlds(self) -> list[Any]:
        """The true MPE world of every copy (positions: ``world.agents[i].state.p_pos``)."""
        return [game.unwrapped.world for game in self.games]

    def world_state(self) -> WorldState:
        return world_state_of(self.worlds)

    def reset(self) -> np.ndarray:
        observations, infos = [], []
        for vec, seed in zip(self.concat_env.vec_envs, self._next_copy_seeds()):
            obs, info = vec.reset(seed=seed)
            observations.append(obs)
            infos.extend(info)
        self.reset_infos = infos
        self._reset_options()
        return self.concat_env.concat_obs(observations)

    def step_async(self, actions: np.ndarray) -> None:
        if self.accepts_one_hot_actions:
            self._actions = self._game_actions(actions)
        else:
            self._actions = np.asarray(actions)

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
        super().close()

    def _images_without_renderer(self, copies: Sequence[int]) -> list[np.ndarray | None]:
        return [self.games[c].render() for c in copies]  # a user's game draws itself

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
