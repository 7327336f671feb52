"""State (observation) uncertainty: ``s' = TN(s, mu)`` on what the policy sees."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_cl_callbacks.vec_chain import nearest_attr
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
        # the noise of one step, laid out like the observations: zero wherever noise must not
        # reach, so that adding it is one pass that also copies
        self._noise = np.zeros(self.feature_mask.shape, dtype=np.float32)
        # the common mask, every sub-env and one run of columns: the noise is one block
        columns = np.flatnonzero(self.feature_mask[0])
        contiguous = len(columns) > 0 and columns[-1] - columns[0] + 1 == len(columns)
        common = contiguous and bool((self.feature_mask == self.feature_mask[0]).all())
        self._columns = slice(columns[0], columns[-1] + 1) if common else None
        self._block = self._noise[:, self._columns] if common else None

    def _perturb(self, obs: np.ndarray) -> np.ndarray:
        if self._block is not None and self._range is None:
            unit = self._stream.take(self._count).reshape(self._block.shape)
            np.multiply(unit, np.float32(self._std), out=self._block)
        else:
            self._noise.reshape(-1)[self._flat] = self.sample((self._count,), self._where[0])
        return obs + self._noise

    def _perturb_rows(self, rows: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``obs[j]`` (an observation of sub-env ``rows[j]``) plus noise, in one draw."""
        if self._columns is not None and self._range is None:  # the common mask: one block
            noisy = np.array(obs, copy=True)
            block = noisy[:, self._columns]
            block += self.sample(block.shape)
            return noisy
        columns = self.feature_mask[rows]
        sample_rows = rows[np.nonzero(columns)[0]]
        noisy = np.array(obs, copy=True)
        noisy[columns] += self.sample((len(sample_rows),), sample_rows)
        return noisy

    def reset(self) -> np.ndarray:
        obs = super().reset()  # fresh levels for every copy under a range
        return self._perturb(obs) if self.active else obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        if not self.active:
            return obs, rewards, dones, infos
        if np.count_nonzero(dones):  # the ending episodes' last views, at their own levels
            ended = [
                i
                for i in np.flatnonzero(np.asarray(dones, dtype=bool) & self.agent_mask).tolist()
                if "terminal_observation" in infos[i]
            ]
            if ended:
                # (np.concatenate of the flat views costs a third of np.stack here)
                last = np.concatenate([infos[i]["terminal_observation"] for i in ended])
                noisy = self._perturb_rows(np.array(ended), last.reshape(len(ended), -1))
                for i, row in zip(ended, list(noisy)):
                    infos[i]["terminal_observation"] = row
            self._redraw_ended(dones)  # the new episodes' first views, at their new levels
        return self._perturb(obs), rewards, dones, infos
