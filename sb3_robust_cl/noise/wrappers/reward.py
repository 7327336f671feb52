"""Reward uncertainty: ``r' = TN(r, epsilon)``, seen by the learner only."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = ["VecRewardNoise"]


class VecRewardNoise(VecNoiseWrapper):
    """Add truncated-normal noise to the rewards of the masked agents.

    Only the reward handed to the learner changes; ``info["true_reward"]`` keeps the game's
    own (set here when the venv below did not set it), and episode statistics recorded by a
    ``VecMonitor`` below this wrapper stay noise-free. Reward noise plays no part at
    evaluation: build evaluation envs without it.

    :param std: sigma ``epsilon``, in reward units. Other parameters as in
        :class:`~sb3_robust_cl.noise.wrappers.base.VecNoiseWrapper`.
    """

    noise_kind: ClassVar[str] = "reward"
    _seed_offset: ClassVar[int] = 3

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        if not self.active:
            return obs, rewards, dones, infos
        if infos and "true_reward" not in infos[0]:  # the plugin's games set it already
            for info, reward in zip(infos, rewards):
                info.setdefault("true_reward", float(reward))
        noise = self.sample((len(self._rows),), self._rows)
        if isinstance(self._all_rows, slice):  # every sub-env: one add that also copies
            noisy = np.asarray(rewards, dtype=np.float32) + noise
        else:
            noisy = np.array(rewards, dtype=np.float32, copy=True)
            noisy[self._all_rows] += noise
        self._redraw_ended(dones)  # this reward is the ending episode's, at its own level
        return obs, noisy, dones, infos
