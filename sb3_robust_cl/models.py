"""Build the model of a run, and find and load the VecNormalize statistics of a saved model.

Statistics are ``.npz`` files of plain arrays (``sb3_cl_callbacks.persist``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_cl_callbacks.persist import load_vecnormalize, read_zip_data, vecnormalize_path
from sb3_robust_cl.config import RunConfig

__all__ = ["build_model", "load_statistics", "saved_timesteps", "statistics_path"]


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


def saved_timesteps(path: str | Path) -> int:
    """``num_timesteps`` of a saved model, read from its JSON (nothing unpickled)."""
    value = read_zip_data(path).get("num_timesteps", 0)
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else 0


def statistics_path(model_path: Path, run_dir: Path, env_id: str) -> Path:
    """The VecNormalize statistics that go with ``model_path``: a checkpoint's own (saved
    beside it, ``<name>_vecnormalize.npz``), else the run's ``<env>/vecnormalize.npz``."""
    own = vecnormalize_path(model_path)
    return own if own.exists() else run_dir / env_id / "vecnormalize.npz"


def load_statistics(norm: VecNormalize, path: Path) -> bool:
    """Put the statistics of ``path`` (``.npz``) into ``norm``; whether there were any."""
    if not path.is_file():
        return False
    load_vecnormalize(path, norm)
    return True
