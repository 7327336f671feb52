"""The global state a centralized critic sees, appended to each agent's observation.

MAPPO's critic ("The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games") reads
the global state during training while each agent's policy reads only its own observation.
In one SB3 VecEnv whose sub-envs are the agents, :class:`VecCentralState` appends to every
agent's row the true observations of every agent of its game copy plus a one-hot of the
agent's place in the copy; :class:`~sb3_robust_cl.policies.CentralCriticPolicy` hands the first
:attr:`VecCentralState.actor_dim` columns to the actor and the rest to the critic.

It sits directly on the game's VecEnv, below the noise wrappers, and its
``obs_feature_mask`` leaves the appended columns out: observation noise reaches the actor's
columns only, never the critic's state. Any game of the shared-policy VecEnvs works (the
batched engine's three games, mpe2 through SuperSuit, a user's PettingZoo game): the state is
built from the agents' true observations, which every game has.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_cl_callbacks.vec_chain import nearest_attr, walk_vec_env
from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = ["VecCentralState"]


class VecCentralState(VecEnvWrapper):
    """Append each copy's global state (every agent's true observation, in agent order, then
    the agent's one-hot id) to each agent's observation.

    :param venv: a shared-policy VecEnv of the plugin (``n_agents`` sub-envs per game copy, in
        copy order, as :func:`~sb3_robust_cl.make_vec_env` builds them) with flat ``Box``
        observations, and no noise wrapper or ``VecNormalize`` in it (they belong above).

    Train it with :class:`~sb3_robust_cl.policies.CentralCriticPolicy` only: a plain policy
    reads the whole row, so its actor would see every agent's noise-free observation.

    Example::

        env = make_vec_env("cn", 8, central_state=True)
        model = PPO(CentralCriticPolicy, env, policy_kwargs=central_critic_kwargs(env))
    """

    def __init__(self, venv: VecEnv) -> None:
        below = [
            type(layer).__name__
            for layer in walk_vec_env(venv)
            if isinstance(layer, (VecNoiseWrapper, VecNormalize))
        ]
        if below:
            raise ValueError(
                f"a central state must sit below the noise and normalisation, but {below} are "
                "under it (noise there would reach the critic's state, and the state would be "
                "built from observations already scaled with the actor's statistics): build "
                "the env with make_vec_env(..., central_state=True)"
            )
        n_agents = nearest_attr(venv, "n_agents")
        if not isinstance(n_agents, int) or n_agents < 1 or venv.num_envs % n_agents:
            raise ValueError(
                f"a central state needs a shared-policy VecEnv of make_vec_env (n_agents sub-envs "
                f"per copy), got {type(venv).__name__} with n_agents={n_agents!r}"
            )
        shape = getattr(venv.observation_space, "shape", None)
        if not isinstance(venv.observation_space, spaces.Box) or shape is None or len(shape) != 1:
            raise ValueError(
                f"a central state needs flat Box observations, got {venv.observation_space}"
            )
        # (named apart from the base's n_agents/n_copies: SB3 refuses an attribute at two layers)
        self._agents = n_agents
        self._copies = venv.num_envs // n_agents
        #: the columns the actor reads: the agent's own observation
        self.actor_dim = int(shape[0])
        #: the columns the critic reads: every agent's observation and the agent's id
        self.state_dim = n_agents * self.actor_dim + n_agents
        low = np.concatenate(
            [np.tile(venv.observation_space.low, n_agents + 1), np.zeros(n_agents)]
        ).astype(np.float32)
        high = np.concatenate(
            [np.tile(venv.observation_space.high, n_agents + 1), np.ones(n_agents)]
        ).astype(np.float32)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        self._ids = np.tile(np.eye(n_agents, dtype=np.float32), (self._copies, 1))
        base_mask = nearest_attr(venv, "obs_feature_mask")
        if base_mask is None:
            base_mask = np.ones((venv.num_envs, self.actor_dim), dtype=bool)
        #: noise acts on the actor's columns only (the critic's state stays true)
        self.obs_feature_mask = np.concatenate(
            [np.asarray(base_mask, dtype=bool), np.zeros((venv.num_envs, self.state_dim), bool)],
            axis=1,
        )

    def _with_state(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        joint = obs.reshape(self._copies, self._agents * self.actor_dim)
        state = np.repeat(joint, self._agents, axis=0)
        return np.concatenate([obs, state, self._ids], axis=1)

    def reset(self) -> np.ndarray:
        return self._with_state(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = [i for i in np.flatnonzero(dones) if "terminal_observation" in infos[i]]
        if ended:
            terminal = np.asarray(obs, dtype=np.float32).copy()
            for i in ended:
                terminal[i] = infos[i]["terminal_observation"]
            with_state = self._with_state(terminal)
            for i in ended:
                # the copy's agents end together: the state is their last true views
                infos[i]["terminal_observation"] = with_state[i]
        return self._with_state(obs), rewards, dones, infos
