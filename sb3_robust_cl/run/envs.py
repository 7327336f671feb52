"""The envs of a run: its training env and the evaluation twin with the same chain."""

from __future__ import annotations

import copy
from collections.abc import Mapping

from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_robust_cl.config.zoo import RunConfig
from sb3_robust_cl.envs.build import make_vec_env
from sb3_robust_cl.noise.levels import parse_noise
from sb3_robust_cl.noise.registry import KINDS

__all__ = ["build_env"]


def build_env(
    config: RunConfig,
    *,
    seed: int | None,
    evaluation: bool = False,
    n_envs: int | None = None,
    noise: Mapping[str, float] | None = None,
) -> VecEnv:
    """The training env of ``config`` (or its evaluation twin: no reward noise, no
    reward normalisation, frozen VecNormalize statistics)."""
    # the config's levels were checked when it was built: they travel on as a Levels
    levels = parse_noise(config.noise if noise is None else noise)
    if evaluation:
        levels = copy.copy(levels)
        # the same chain as training (SB3's sync_envs_normalization walks both in step),
        # with the kinds that do not act at evaluation (reward) held at 0
        levels.update({k: 0.0 for k, kind in KINDS.items() if not kind.acts_at_evaluation})
    venv = make_vec_env(
        config.env,
        n_envs or config.n_envs,
        seed=seed,
        noise=levels,
        noise_agents=config.noise_agents,
        truncate=config.truncate,
        central_state=config.critic == "central",
        **config.env_kwargs,
    )
    for wrapper_class, kwargs in config.vec_env_wrappers:
        try:
            venv = wrapper_class(venv, **kwargs)
        except (TypeError, ValueError, AssertionError) as error:
            raise ValueError(
                f"vec_env_wrapper {wrapper_class.__name__}{kwargs}: {type(error).__name__}: {error}"
            ) from None
    if config.normalize:
        kwargs = dict(config.normalize_kwargs)
        if evaluation:
            kwargs.update(training=False, norm_reward=False)
        venv = VecNormalize(venv, **kwargs)
    return venv
