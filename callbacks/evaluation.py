"""Whole-episode evaluation, the one loop every evaluation of the project runs: the curriculum
callback's default success rate here, and the run library's game statistics (true returns,
every success rule) on top of it.

Episodes are counted by *group*: the sub-envs that end an episode together. In a plain SB3
VecEnv every sub-env is its own group; in a multi-agent VecEnv whose sub-envs are the agents of
game copies (a ``copy_index`` attribute on the chain, as ``sb3_robust_cl.make_vec_env`` builds),
a group is one game copy, so one game episode counts once, not once per agent.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from .vec_chain import nearest_attr

__all__ = ["EpisodeHook", "evaluate_success_rate", "group_rows", "run_episodes"]

#: ``hook(group, reporter, infos)``: one counted episode of ``group``, whose sub-env
#: ``reporter`` speaks for it; ``infos`` are the whole step's.
EpisodeHook = Callable[[int, int, Sequence[dict[str, Any]]], None]


def group_rows(env: VecEnv, among: np.ndarray | None = None) -> list[np.ndarray]:
    """Per group (a game copy when the chain has ``copy_index``, else each sub-env), its
    sub-envs' indices, in order; with ``among`` (a bool mask over the sub-envs), only those."""
    groups = np.asarray(nearest_attr(env, "copy_index", np.arange(env.num_envs)))
    keep = np.ones(len(groups), dtype=bool) if among is None else np.asarray(among, dtype=bool)
    return [np.flatnonzero((groups == g) & keep) for g in range(int(groups.max()) + 1)]


def run_episodes(
    model: BaseAlgorithm,
    env: VecEnv,
    n_episodes: int,
    on_episode: EpisodeHook,
    *,
    deterministic: bool = True,
    reporters: np.ndarray | None = None,
) -> None:
    """Step ``model`` on ``env`` from a reset until ``n_episodes`` whole episodes have ended,
    calling ``on_episode`` once for each.

    Episodes are spread evenly over the groups (fixed targets, as in SB3's
    ``evaluate_policy``, so short episodes are not over-represented); a group's episode ends
    when its reporter's does.

    :param reporters: per group, the sub-env whose ``done`` and ``info`` speak for it (default:
        each group's first sub-env).
    """
    if n_episodes < 1:
        raise ValueError(f"`n_episodes` must be >= 1, got {n_episodes!r}")
    if reporters is None:
        reporters = np.array([rows[0] for rows in group_rows(env)])
    n_groups = len(reporters)
    targets = np.array([(n_episodes + g) // n_groups for g in range(n_groups)])
    counts = np.zeros(n_groups, dtype=int)
    observations = env.reset()
    states, starts = None, np.ones(env.num_envs, dtype=bool)
    while (counts < targets).any():
        actions, states = model.predict(
            observations, state=states, episode_start=starts, deterministic=deterministic
        )
        observations, _, dones, infos = env.step(actions)
        starts = dones
        for group in np.flatnonzero(dones[reporters]):
            if counts[group] < targets[group]:
                counts[group] += 1
                on_episode(int(group), int(reporters[group]), infos)


def evaluate_success_rate(
    model: BaseAlgorithm, env: VecEnv, n_episodes: int, deterministic: bool = True
) -> float:
    """Fraction of ``n_episodes`` whole episodes whose last ``info`` has a true ``is_success``
    (:func:`run_episodes`: a game episode of a multi-agent VecEnv counts once).

    :param model: the policy to evaluate, through ``model.predict``.
    :param env: the evaluation VecEnv; its auto-reset is relied on.
    :param n_episodes: number of episodes to count.
    :param deterministic: passed to ``model.predict``.
    :return: success rate in [0, 1].
    :raises ValueError: when the episodes end without ``info["is_success"]``.
    """
    verdicts: list[bool] = []

    def count(group: int, reporter: int, infos: Sequence[dict[str, Any]]) -> None:
        if "is_success" not in infos[reporter]:
            raise ValueError(
                "an evaluation episode ended without info['is_success']; add it in the env "
                "(e.g. a small wrapper) or pass evaluate_fn to the callback"
            )
        verdicts.append(bool(infos[reporter]["is_success"]))

    run_episodes(model, env, n_episodes, count, deterministic=deterministic)
    return float(np.mean(verdicts))
