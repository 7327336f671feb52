"""A callback that saves the run on a cadence of its own, so ``kill -9`` loses little."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import unwrap_vec_normalize

from .persist import save_model, save_vecnormalize

__all__ = ["PeriodicCheckpointCallback"]


class PeriodicCheckpointCallback(BaseCallback):
    """Save the model every ``save_freq`` agent-steps or every ``save_seconds`` of wall time,
    whichever comes first, with the training env's ``VecNormalize`` statistics and whatever the
    ``on_save`` hooks write (e.g. a curriculum's state).

    The check runs at each rollout start, right after the model's update, so the saved model has
    learnt from every step its ``num_timesteps`` counts; a resumed run starts its next rollout
    from there. Every file is written atomically (:mod:`sb3_cl_callbacks.persist`): the
    statistics first, then the model, then the hooks, so a kill at any moment leaves the
    previous save or the new one. With ``save_at_start`` the model is also saved when training
    starts, so a run killed before its first interval can still be resumed (from step 0).

    Example::

        saver = PeriodicCheckpointCallback("run/model.zip", save_freq=100_000, save_seconds=300)
        model.learn(1_000_000, callback=saver)

    :param model_path: the zip to (over)write.
    :param stats_path: where the ``VecNormalize`` statistics go (``.npz``), if it normalises.
    :param save_freq: agent-steps between saves; 0 or less: no saves by steps.
    :param save_seconds: seconds between saves; 0 or less: no saves by time.
    :param on_save: callables run after each save (after the model is on disk).
    :param save_at_start: save once when training starts.
    """

    def __init__(
        self,
        model_path: str | os.PathLike[str],
        *,
        stats_path: str | os.PathLike[str] | None = None,
        save_freq: int = 100_000,
        save_seconds: float = 300.0,
        on_save: Sequence[Callable[[], None]] = (),
        save_at_start: bool = True,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=verbose)
        if isinstance(save_freq, bool) or not isinstance(save_freq, int):
            raise ValueError(f"`save_freq` must be an integer (agent-steps), got {save_freq!r}")
        if isinstance(save_seconds, bool) or not isinstance(save_seconds, (int, float)):
            raise ValueError(f"`save_seconds` must be a number, got {save_seconds!r}")
        self.model_path = Path(model_path)
        self.stats_path = None if stats_path is None else Path(stats_path)
        self.save_freq = save_freq
        self.save_seconds = float(save_seconds)
        self.on_save = list(on_save)
        self.save_at_start = save_at_start
        self.n_saves = 0
        self.last_saved_timesteps: int | None = None
        self._last_time = time.monotonic()

    def _on_training_start(self) -> None:
        self.last_saved_timesteps = self.model.num_timesteps
        self._last_time = time.monotonic()
        if self.save_at_start:
            self.save()

    def _due(self) -> bool:
        steps = self.model.num_timesteps - (self.last_saved_timesteps or 0)
        by_steps = self.save_freq > 0 and steps >= self.save_freq
        by_time = self.save_seconds > 0 and time.monotonic() - self._last_time >= self.save_seconds
        return by_steps or by_time

    def _on_rollout_start(self) -> None:
        if self._due():
            self.save()

    def _on_step(self) -> bool:
        return True

    def save(self) -> None:
        """Save now: statistics, model, then the hooks."""
        timesteps = self.model.num_timesteps
        norm = unwrap_vec_normalize(self.model.get_env())
        if norm is not None and self.stats_path is not None:
            save_vecnormalize(norm, self.stats_path, num_timesteps=timesteps)
        save_model(self.model, self.model_path)
        for hook in self.on_save:
            hook()
        self.n_saves += 1
        self.last_saved_timesteps = timesteps
        self._last_time = time.monotonic()
        if self.verbose >= 2:
            print(f"saved {self.model_path} at {timesteps} timesteps")
