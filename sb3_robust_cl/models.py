"""Build the model of a run: SB3's constructor errors become one line naming the key."""

from __future__ import annotations

import warnings

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_robust_cl.config import RunConfig

__all__ = ["build_model"]


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def build_model(
    config: RunConfig,
    env: VecEnv | None,
    *,
    seed: int | None = None,
    tensorboard_log: str | None = None,
    quiet: bool = False,
) -> BaseAlgorithm:
    """``config.algo``'s model on ``env`` from the entry's hyperparameters; an error of SB3's
    constructor (an ``assert`` on ``batch_size``, a bad ``policy_kwargs``, ...) becomes one
    ``ValueError`` line naming the algorithm and game.

    :param quiet: hide SB3's warnings (e.g. a batch size that does not divide this env's rollout).
    """
    try:
        with warnings.catch_warnings():
            if quiet:
                warnings.simplefilter("ignore")
            return config.algo_class(
                config.policy,
                env,
                seed=seed,
                verbose=0,
                device="cpu",
                tensorboard_log=tensorboard_log,
                **config.algo_kwargs,
            )
    except (AssertionError, ValueError, TypeError, KeyError, RuntimeError) as error:
        raise ValueError(
            f"{config.algo} cannot be built from the entry for {config.env}: "
            f"{type(error).__name__}: {_first_line(error)}"
        ) from None
