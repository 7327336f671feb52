"""The default success evaluation of the curriculum callback: whole episodes of a VecEnv,
spread over its sub-envs, counted by their last ``info["is_success"]``."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

__all__ = ["evaluate_success_rate"]


def evaluate_success_rate(
    model: BaseAlgorithm, env: VecEnv, n_episodes: int, deterministic: bool = True
) -> float:
    """Fraction of ``n_episodes`` whole episodes whose last ``info`` has a true ``is_success``.

    The env is reset first, so no episode is counted from the middle. Episodes are spread
    evenly over the sub-envs (as in SB3's ``evaluate_policy``) so that short episodes are not
    over-represented. Episode ends without an ``is_success`` key are not counted.

    :param model: the policy to evaluate, through ``model.predict``.
    :param env: the evaluation VecEnv; its auto-reset is relied on.
    :param n_episodes: number of episodes to count.
    :param deterministic: passed to ``model.predict``.
    :return: success rate in [0, 1].
    """
    if n_episodes < 1:
        raise ValueError(f"`n_episodes` must be >= 1, got {n_episodes!r}")
    n_envs = env.num_envs
    targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)], dtype=int)
    counts = np.zeros(n_envs, dtype=int)
    successes = 0
    ends_without_flag = 0
    observations = env.reset()
    states = None
    episode_starts = np.ones((n_envs,), dtype=bool)
    while (counts < targets).any():
        actions, states = model.predict(
            observations, state=states, episode_start=episode_starts, deterministic=deterministic
        )
        observations, _, dones, infos = env.step(actions)
        episode_starts = dones
        for i in np.flatnonzero(dones):
            if counts[i] >= targets[i]:
                continue
            if "is_success" not in infos[i]:
                ends_without_flag += 1
                if ends_without_flag >= max(n_episodes, 10) and counts.sum() == 0:
                    raise ValueError(
                        f"{ends_without_flag} evaluation episodes ended without "
                        "info['is_success']; add it in the env (e.g. a small wrapper) or pass "
                        "evaluate_fn to the callback"
                    )
                continue
            counts[i] += 1
            successes += bool(infos[i]["is_success"])
    return successes / int(targets.sum())
