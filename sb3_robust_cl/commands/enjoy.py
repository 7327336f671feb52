"""``sb3-robust-cl enjoy``: watch a trained policy play, under noise, as a GIF or MP4.

Plays deterministic episodes of a saved model (a run folder or a ``.zip`` inside one, as
``evaluate`` takes) on one game copy and draws every step of the true world with matplotlib:
agents coloured by role (blue good, red adversary), landmarks grey, the goal green, and the
caption (game, noise levels, step, whether the goal is met now and for how many steps, the
episode's success at its end). Under observation noise each agent's *belief* is drawn too: the
landmarks where its noisy observation puts them, mapped back to the world from the agent's
true position (hollow markers in the agent's colour, joined to the true landmark). With
``compare`` two policies play side by side on the same seeds and the same noise draws (the
noise wrappers are seeded alike and draw the same number of samples each step).

Without an output file it prints each episode's success and true return.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

from sb3_robust_cl.commands.arguments import CliError, parse_noise_levels, refuse_training_only
from sb3_robust_cl.noise.registry import evaluable
from sb3_robust_cl.run.saved import SavedRun, open_run

__all__ = ["Episode", "Policy", "load_policy", "play", "render_frames", "write_video"]


#: A policy to watch: a saved run opened for use (kept under the name ``enjoy`` used).
Policy = SavedRun


def load_policy(model: str | Path, *, trust_pickle: bool = False) -> SavedRun:
    """The policy of a run folder or a model ``.zip`` inside one, loaded without unpickling
    anything (:func:`sb3_robust_cl.run.models.load_model`) unless ``trust_pickle``."""
    return open_run(model, trust_pickle=trust_pickle)


@dataclass
class Episode:
    """One played episode: the true state and the beliefs at every step, and its outcome."""

    states: list[Any] = field(default_factory=list)  # WorldState of the one copy, per step
    beliefs: list[np.ndarray | None] = field(default_factory=list)  # (agents, landmarks, 2)
    met: list[bool] = field(default_factory=list)  # goal met after each step
    success: bool = False
    true_return: float = 0.0


def _unnormalised(venv: Any, obs: np.ndarray) -> np.ndarray:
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
    policy: Policy,
    noise: Mapping[str, float],
    n_episodes: int,
    seed: int,
) -> list[Episode]:
    """Play ``n_episodes`` deterministic episodes on one copy at fixed noise levels."""
    venv = policy.make_env(noise, seed)
    unwrapped = venv.unwrapped
    if not hasattr(unwrapped, "engine"):
        raise ValueError("enjoy draws the batched engine's games: use backend 'batched'")
    goal_met = unwrapped._goal_met
    show_beliefs = float(noise.get("obs", 0.0)) > 0
    episodes: list[Episode] = []
    obs = venv.reset()
    episode = Episode()
    while len(episodes) < n_episodes:
        state = unwrapped.world_state()
        episode.states.append(state)
        episode.beliefs.append(
            _beliefs(venv, _unnormalised(venv, obs), state) if show_beliefs else None
        )
        actions, _ = policy.model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        if dones[0]:
            episode.met.append(bool(infos[0].get("success_final", False)))
            episode.success = bool(infos[0].get("is_success", False))
            episode.true_return = float(infos[0]["episode"]["r"]) if "episode" in infos[0] else 0.0
            episodes.append(episode)
            episode = Episode()
        else:
            episode.met.append(bool(goal_met(unwrapped.world_state())[0]))
    venv.close()
    return episodes


_ROLE_COLOURS = {True: "#d62728", False: "#1f77b4"}  # adversary red, good agent blue


def _draw(ax: Any, state: Any, beliefs: np.ndarray | None, title: str) -> None:
    from matplotlib.patches import Circle

    ax.clear()
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for j, (pos, size) in enumerate(zip(state.landmark_pos[0], state.landmark_size)):
        colour = "#2ca02c" if j == state.goal[0] else "#7f7f7f"
        ax.add_patch(Circle(pos, size, color=colour, zorder=1))
    for i, (pos, size) in enumerate(zip(state.agent_pos[0], state.agent_size)):
        colour = _ROLE_COLOURS[bool(state.is_adversary[i])]
        ax.add_patch(Circle(pos, size, color=colour, alpha=0.55, zorder=2))
        if beliefs is not None:
            for j, believed in enumerate(beliefs[i]):
                true = state.landmark_pos[0, j]
                ax.plot([true[0], believed[0]], [true[1], believed[1]], color=colour, lw=0.6)
                ax.plot(*believed, marker="o", mfc="none", mec=colour, ms=5, zorder=3)
    ax.set_title(title, fontsize=8)


def render_frames(
    runs: Sequence[tuple[str, list[Episode]]],
    game: str,
    noise: Mapping[str, float],
    *,
    hold_steps: int = 10,
    every: int = 1,
    dpi: int = 80,
) -> list[np.ndarray]:
    """One RGB frame per ``every`` steps (and each episode's last): the policies' panels side
    by side, each with its caption."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = ", ".join(f"{k} {v:g}" for k, v in evaluable(noise).items()) or "no noise"
    fig, axes = plt.subplots(1, len(runs), figsize=(3.6 * len(runs), 3.9), squeeze=False, dpi=dpi)
    frames: list[np.ndarray] = []
    n_episodes = min(len(episodes) for _, episodes in runs)
    for e in range(n_episodes):
        length = min(len(episodes[e].states) for _, episodes in runs)
        for t in range(length):
            if t % every and t != length - 1:
                continue
            for ax, (name, episodes) in zip(axes[0], runs):
                episode = episodes[e]
                held = 0
                for met in episode.met[: t + 1]:
                    held = held + 1 if met else 0
                caption = f"{name}\n{game}, {levels}\nepisode {e + 1}, step {t + 1}, "
                caption += f"held {held}/{hold_steps}" if held else "goal not met"
                if t == length - 1:
                    caption += f" | {'SUCCESS' if episode.success else 'failure'}"
                _draw(ax, episode.states[t], episode.beliefs[t], caption)
            fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return frames


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: int) -> Path:
    """A GIF or MP4 (by the suffix) of ``frames``, written atomically."""
    import imageio.v2 as imageio

    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    if path.suffix.lower() == ".mp4":
        try:
            writer = imageio.get_writer(tmp, fps=fps, macro_block_size=1)
        except (ImportError, ValueError) as error:
            raise ValueError(
                f"writing MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg): {error}"
            ) from None
        with writer:
            for frame in frames:
                writer.append_data(frame)
    else:
        imageio.mimsave(tmp, list(frames), duration=1000 / fps, loop=0)
    tmp.replace(path)
    return path


def run(args: argparse.Namespace) -> int:
    out = args.gif or args.mp4
    for flag, value, suffix in (("--gif", args.gif, ".gif"), ("--mp4", args.mp4, ".mp4")):
        if value is not None and Path(value).suffix.lower() != suffix:
            raise CliError(f"{flag} {value!r}: name a {suffix} file (it writes that format)")
    if out is not None and not Path(out).parent.is_dir():
        raise CliError(f"no folder {str(Path(out).parent)!r} for {out!r}: create it first")
    if out is not None and Path(out).is_dir():
        raise CliError(f"{out!r} is a folder: name the file to write")
    noise = {k: v[0] for k, v in parse_noise_levels(args.noise, many=False).items()}
    refuse_training_only(noise, "enjoy")
    policies = [load_policy(args.model, trust_pickle=args.trust_pickle)]
    if args.compare:
        policies.append(load_policy(args.compare, trust_pickle=args.trust_pickle))
    runs = [(p.name, play(p, noise, args.n_episodes, args.seed)) for p in policies]
    for name, episodes in runs:
        for e, episode in enumerate(episodes, 1):
            outcome = "success" if episode.success else "failure"
            print(f"{name} episode {e}: {outcome}, true return {episode.true_return:.2f}")
    if out is not None:
        config = policies[0].config
        frames = render_frames(
            runs,
            config.env,
            noise,
            hold_steps=int(config.env_kwargs.get("hold_steps", 10)),
            every=args.every,
        )
        print(f"written: {write_video(frames, out, args.fps)} ({len(frames)} frames)")
    return 0
