"""Evaluate a policy by whole game episodes: success mean and std, and the true return.

One pass records the run's own rule (``info["is_success"]``: ``success_mean``) and, beside it,
each rule of :data:`RECORDED_RULES` from the same episodes (``success_any_mean``,
``success_held_mean``, ...: the paper's any-step rule next to the default held one).

Many game copies run at once and the policy is called once per step on all their agents, so
evaluation costs little more than stepping the games (``benchmarks/eval_speed.py``).
Reward noise never acts here: evaluation envs are built without it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecNormalize, sync_envs_normalization

from sb3_cl_callbacks.evaluation import group_rows, run_episodes
from sb3_cl_callbacks.vec_chain import nearest_attr
from sb3_robust_cl.envs.games.specs import is_adversary

__all__ = ["RECORDED_RULES", "EpisodeStats", "evaluate_games", "good_agent_rows"]

#: Success rules every evaluation records beside the run's own (``info["success_<rule>"]``,
#: :mod:`sb3_robust_cl.envs.games.success`): the paper's any-step rule and the default.
RECORDED_RULES = ("any", "held")


@dataclass
class EpisodeStats:
    """Per-game-episode results of one evaluation."""

    success: np.ndarray  # bool, one per game episode
    true_return: np.ndarray  # noise-free return of the good agents, averaged over them
    length: np.ndarray
    #: per rule of :data:`RECORDED_RULES` the game's info carried, one bool per episode
    by_rule: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_episodes(self) -> int:
        return len(self.success)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success)) if len(self.success) else float("nan")

    def summary(self) -> dict[str, Any]:
        """Success mean +- std over episodes (the paper's "0.94 +- 0.2") and the true return;
        ``success_<rule>_mean``/``_std`` for each recorded rule, from the same episodes."""
        by_rule = {}
        for rule, verdicts in self.by_rule.items():
            by_rule[f"success_{rule}_mean"] = _mean(verdicts)
            by_rule[f"success_{rule}_std"] = float(np.std(verdicts)) if len(verdicts) else math.nan
        return {
            "success_mean": self.success_rate,
            "success_std": float(np.std(self.success)) if len(self.success) else float("nan"),
            **by_rule,
            "return_mean": float(np.mean(self.true_return))
            if len(self.true_return)
            else float("nan"),
            "return_std": float(np.std(self.true_return))
            if len(self.true_return)
            else float("nan"),
            "episodes": self.n_episodes,
        }


def _mean(values: np.ndarray) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def good_agent_rows(venv: VecEnv) -> np.ndarray:
    """Bool mask of the sub-envs that play the good side (every agent in cooperative games)."""
    names = nearest_attr(venv, "agent_names")
    if names is None:
        return np.ones(venv.num_envs, dtype=bool)
    return np.array([not is_adversary(n) for n in names])


def evaluate_games(
    model: Any,
    venv: VecEnv,
    n_episodes: int,
    *,
    deterministic: bool = True,
    train_env: VecEnv | None = None,
) -> EpisodeStats:
    """Run ``model`` on ``venv`` until ``n_episodes`` game episodes have ended (the callbacks'
    one loop, ``sb3_cl_callbacks.evaluation.run_episodes``, a group per game copy).

    Each copy contributes about ``n_episodes / n_copies`` episodes. A copy's verdict is read
    from its first good agent's ``info["is_success"]`` (and each rule of
    :data:`RECORDED_RULES` from ``info["success_<rule>"]``, when the game's info has it); its
    return is the mean ``VecMonitor`` return of its good agents.

    :param train_env: with ``VecNormalize``, its statistics are copied to ``venv`` first
        (SB3's ``sync_envs_normalization``).
    """
    if n_episodes < 1:
        raise ValueError(f"`n_episodes` must be >= 1, got {n_episodes}")
    if train_env is not None and isinstance(venv, VecNormalize):
        sync_envs_normalization(train_env, venv)
    players = group_rows(venv, among=good_agent_rows(venv))  # per copy, its good agents
    success, returns, lengths = [], [], []
    by_rule: dict[str, list[bool]] = {rule: [] for rule in RECORDED_RULES}

    reported = []  # whether each episode's info said is_success at all

    def record(copy: int, reporter: int, infos: Any) -> None:
        info = infos[reporter]
        reported.append("is_success" in info)
        success.append(bool(info.get("is_success", False)))
        for rule, verdicts in by_rule.items():
            verdicts.append(info.get(f"success_{rule}"))
        episode_returns = [infos[r]["episode"]["r"] for r in players[copy] if "episode" in infos[r]]
        returns.append(float(np.mean(episode_returns)) if episode_returns else float("nan"))
        lengths.append(int(info["episode"]["l"]) if "episode" in info else -1)

    reporters = np.array([rows[0] for rows in players])
    run_episodes(model, venv, n_episodes, record, deterministic=deterministic, reporters=reporters)
    if not any(reported):
        warnings.warn(
            "no episode's last info had `is_success`, so every success counts as 0: a game of "
            "your own must set info['is_success'] when its episode ends (SB3's convention)",
            stacklevel=2,
        )
    recorded = {  # a rule counts only when every episode's info carried it
        rule: np.array(verdicts, dtype=bool)
        for rule, verdicts in by_rule.items()
        if verdicts and all(v is not None for v in verdicts)
    }
    return EpisodeStats(np.array(success), np.array(returns), np.array(lengths), recorded)
