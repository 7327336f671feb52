"""The ``batched`` backend (the default for the three games): an SB3 ``VecEnv`` over a
:class:`~sb3_robust_cl.envs.games.engine.BatchedMPE`, which steps every copy at once.

Same contract as the ``pettingzoo`` backend, value for value: observations (padding and
indicator included), rewards, ends, ``info["true_reward"]``, the success rules,
``terminal_observation`` and ``TimeLimit.truncated`` (``tests/test_engine_equivalence.py``).
``get_attr``/``set_attr``/``env_method`` reach the engine, which every sub-env shares.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from sb3_robust_cl.envs.games.engine import BatchedMPE
from sb3_robust_cl.envs.games.indicator import ObservationLayout
from sb3_robust_cl.envs.games.render import WorldRenderer
from sb3_robust_cl.envs.games.shared_vec_env import SharedPolicyVecEnv
from sb3_robust_cl.envs.games.state import WorldState
from sb3_robust_cl.envs.games.success import GoalFn, SuccessTracker

__all__ = ["BatchedMPEVecEnv"]


class BatchedMPEVecEnv(SharedPolicyVecEnv):
    """Shared-policy view of a batched engine: sub-env ``i`` is agent ``i % n_agents`` of
    copy ``i // n_agents``.

    :param engine: the batched game.
    :param layout: padding and indicator of the shared observation.
    :param goal_met: the game's goal condition on a :class:`WorldState`.
    :param success_rule: which rule ``info["is_success"]`` reports.
    :param hold_steps: consecutive steps the ``"held"`` rule asks for.
    :param continuous_actions: the policy acts with ``Box(0, 1, (5,))`` instead of ``Discrete(5)``.
    :param renderer: draws a copy for ``render``/``get_images``.
    """

    def __init__(
        self,
        engine: BatchedMPE,
        layout: ObservationLayout,
        goal_met: GoalFn,
        *,
        success_rule: str = "held",
        hold_steps: int = 10,
        continuous_actions: bool = False,
        renderer: WorldRenderer | None = None,
    ) -> None:
        self.engine = engine
        self.layout = layout
        self.renderer = renderer
        self._goal_met = goal_met
        self.tracker = SuccessTracker(engine.n_copies, success_rule, hold_steps)
        space = spaces.Box(-np.inf, np.inf, (layout.size,), np.float32)
        super().__init__(
            engine.n_copies,
            engine.agent_names,
            space,
            layout.feature_mask,
            continuous_actions=continuous_actions,
            game=engine.game_id,
        )
        self._obs = np.broadcast_to(
            layout.suffix, (engine.n_copies, engine.n_agents, layout.size)
        ).copy()
        self._actions: np.ndarray | None = None

    def _observations(self) -> np.ndarray:
        self.engine.observe(self._obs)
        return self._obs.reshape(self.num_envs, -1).copy()

    def world_state(self) -> WorldState:
        return self.engine.state()

    def reset(self) -> np.ndarray:
        copies = np.arange(self.n_copies)
        self.engine.reset_copies(copies, self._next_copy_seeds())
        self.tracker.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_options()
        return self._observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._game_actions(actions).reshape(self.n_copies, self.n_agents, -1)

    def step_wait(self) -> VecEnvStepReturn:
        engine = self.engine
        rewards, terminated, truncated = engine.step(self._actions)
        self.tracker.update(self._goal_met(engine.state()))
        obs = self._observations()
        true_rewards = rewards.reshape(-1).tolist()
        infos: list[dict[str, Any]] = [{"true_reward": r} for r in true_rewards]
        ended = np.flatnonzero(terminated | truncated)
        if len(ended):
            n = self.n_agents
            for c in ended:
                verdicts = self.tracker.verdicts(c)
                limit = bool(truncated[c] and not terminated[c])
                for row in range(c * n, (c + 1) * n):
                    infos[row].update(verdicts)
                    infos[row]["terminal_observation"] = obs[row].copy()
                    infos[row]["TimeLimit.truncated"] = limit
            engine.reset_copies(ended)
            self.tracker.reset(ended)
            obs = self._observations()
        dones = np.repeat(terminated | truncated, self.n_agents)
        return obs, rewards.reshape(-1).astype(np.float32), dones, infos

    # every sub-env shares one engine: attributes and methods are the engine's
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.engine, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.engine, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        result = getattr(self.engine, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]
