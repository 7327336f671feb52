"""Play a saved policy's episodes on one game copy at fixed noise levels, keeping every
step's true world and each agent's *belief* (the landmarks where its noisy observation puts
them, in world coordinates): what ``enjoy`` draws (:mod:`sb3_robust_cl.report.frames`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_robust_cl.noise.levels import describe_levels
from sb3_robust_cl.run.episodes import good_agent_rows

if TYPE_CHECKING:
    from sb3_robust_cl.run.saved import SavedRun

__all__ = ["Episode", "load_policy", "method_label", "play"]


def load_policy(model: str | Path, *, trust_pickle: bool = False) -> SavedRun:
    """The policy of a run folder or a model ``.zip`` inside one, loaded without unpickling
    anything (:func:`sb3_robust_cl.run.models.load_model`) unless ``trust_pickle``."""
    from sb3_robust_cl.run.saved import open_run

    return open_run(model, trust_pickle=trust_pickle)


@dataclass
class Episode:
    """One played episode: the true state and the beliefs at every step, and its outcome."""

    states: list[Any] = field(default_factory=list)  # WorldState of the one copy, per step
    beliefs: list[np.ndarray | None] = field(default_factory=list)  # (agents, landmarks, 2)
    met: list[bool] = field(default_factory=list)  # goal met after each step
    success: bool = False
    true_return: float = 0.0  # the mean noise-free return of the good agents


def _unnormalised(venv: Any, obs: np.ndarray) -> np.ndarray:
    from stable_baselines3.common.vec_env import VecNormalize

    return venv.get_original_obs() if isinstance(venv, VecNormalize) else obs


def _beliefs(venv: Any, raw_obs: np.ndarray, state: Any) -> np.ndarray:
    """Where each agent's (noisy) observation puts the landmarks, in world coordinates."""
    engine = venv.unwrapped.engine
    n_lm = engine.n_landmarks
    out = np.empty((engine.n_agents, n_lm, 2))
    for i, offset in enumerate(engine.landmark_offset):
        relative = raw_obs[i, offset : offset + 2 * n_lm].reshape(n_lm, 2)
        out[i] = state.agent_pos[0, i] + relative
    return out


def play(
    policy: SavedRun,
    noise: Mapping[str, float],
    n_episodes: int,
    seed: int,
    *,
    deterministic: bool = True,
) -> list[Episode]:
    """Play ``n_episodes`` episodes on one copy at fixed noise levels, with the policy's
    deterministic actions (or, without ``deterministic``, sampled ones)."""
    venv = policy.make_env(noise, seed)
    unwrapped = venv.unwrapped
    if not hasattr(unwrapped, "engine"):
        raise ValueError("enjoy draws the batched engine's games: use backend 'batched'")
    goal_met = unwrapped._goal_met
    show_beliefs = float(noise.get("obs", 0.0)) > 0
    good = np.flatnonzero(good_agent_rows(venv))  # the side whose outcome is reported
    episodes: list[Episode] = []
    obs = venv.reset()
    episode = Episode()
    while len(episodes) < n_episodes:
        state = unwrapped.world_state()
        episode.states.append(state)
        episode.beliefs.append(
            _beliefs(venv, _unnormalised(venv, obs), state) if show_beliefs else None
        )
        actions, _ = policy.model.predict(obs, deterministic=deterministic)
        obs, _, dones, infos = venv.step(actions)
        if dones[0]:  # the copy's agents end together; its good agents report, as evaluate's
            info = infos[good[0]]
            episode.met.append(bool(info.get("success_final", False)))
            episode.success = bool(info.get("is_success", False))
            returns = [infos[i]["episode"]["r"] for i in good if "episode" in infos[i]]
            episode.true_return = float(np.mean(returns)) if returns else 0.0
            episodes.append(episode)
            episode = Episode()
        else:
            episode.met.append(bool(goal_met(unwrapped.world_state())[0]))
    venv.close()
    return episodes


def method_label(policy: SavedRun) -> str:
    """How ``policy`` was trained, for its panel's title: a curriculum, fixed noise levels
    (a range for domain randomisation), or no noise."""
    from sb3_robust_cl.run.layout import CURRICULUM_DIR

    if (policy.run_dir / CURRICULUM_DIR).is_dir():
        return "curriculum"
    levels = describe_levels(policy.config.noise)
    return f"trained at {levels}" if levels else "trained without noise"
