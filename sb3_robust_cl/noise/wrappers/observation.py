"""State (observation) uncertainty: ``s' = TN(s, mu)`` on what the policy sees."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_cl_callbacks import nearest_attr
from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = ["VecObservationNoise"]


class VecObservationNoise(VecNoiseWrapper):
    """Add truncated-normal noise to the observations of the masked agents.

    Only the policy's input changes: the game's world, its rewards and physics keep the true
    state. Columns that are not the game's own (padding, the agent-role indicator) are never
    perturbed: the venv's ``obs_feature_mask`` (``make_vec_env`` provides it) says which those
    are. ``info["terminal_observation"]`` is perturbed the same way.

    Example::

        venv = VecObservationNoise(make_vec_env("simple_spread_v3", 4), std=0.5, seed=0)
        venv.std = 0.75  # the next step is observed at the new level

    :param venv: observations must be a flat ``Box``.
    :param std: sigma ``mu``, in observation units. Other parameters as in
        :class:`~sb3_robust_cl.noise.wrappers.base.VecNoiseWrapper`.
    """

    noise_kind: ClassVar[str] = "obs"
    _seed_offset: ClassVar[int] = 1

    def __init__(self, venv: Any, std: float = 0.0, **kwargs: Any) -> None:
        super().__init__(venv, std, **kwargs)
        shape = venv.observation_space.shape
        if shape is None or len(shape) != 1:
            raise ValueError(
                f"observation noise needs flat Box observations, got {venv.observation_space}"
            )
        # the nearest layer's mask (a central state below widens it with columns noise must
        # not reach)
        features = nearest_attr(venv, "obs_feature_mask")
        if features is None:
            features = np.ones((self.num_envs, shape[0]), dtype=bool)
        self.feature_mask = np.asarray(features, dtype=bool) & self.agent_mask[:, None]
        self._where = np.nonzero(self.feature_mask)
        self._flat = np.flatnonzero(self.feature_mask)
        self._count = len(self._flat)

    def _perturb(self, obs: np.ndarray) -> np.ndarray:
        noisy = np.array(obs, copy=True)
        flat = noisy.reshape(-1)
        flat[self._flat] += self.sample((self._count,), self._where[0]).astype(noisy.dtype)
        return noisy

    def _perturb_row(self, row: int, obs: np.ndarray) -> np.ndarray:
        columns = self.feature_mask[row]
        noisy = np.array(obs, copy=True)
        count = int(columns.sum())
        noisy[columns] += self.sample((count,), np.full(count, row)).astype(noisy.dtype)
        return noisy

    def reset(self) -> np.ndarray:
        obs = super().reset()  # fresh levels for every copy under a range
        return self._perturb(obs) if self.active else obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        if not self.active:
            return obs, rewards, dones, infos
        for i in np.flatnonzero(dones):  # the ending episode's last view, at its own level
            if "terminal_observation" in infos[i] and self.agent_mask[i]:
                infos[i]["terminal_observation"] = self._perturb_row(
                    i, infos[i]["terminal_observation"]
                )
        self._redraw_ended(dones)  # the new episode's first view, at its new level
        return self._perturb(obs), rewards, dones, infos
