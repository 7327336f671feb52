"""The frames ``enjoy`` writes: the true world of each played episode drawn with matplotlib
(agents by role, landmarks, the goal, the agents' noisy beliefs, a legend and a caption), one
panel per policy, and the GIF or MP4 they make."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_robust_cl.noise.registry import evaluable
from sb3_robust_cl.run.playback import Episode

__all__ = ["frame_caption", "render_frames", "write_video"]

_ROLE_COLOURS = {True: "#d62728", False: "#1f77b4"}  # adversary red, good agent blue
_GOAL, _LANDMARK = "#2ca02c", "#7f7f7f"
_FONT = 10


def _legend(fig: Any, state: Any, with_beliefs: bool) -> None:
    from matplotlib.lines import Line2D

    def disc(colour: str, label: str) -> Line2D:
        return Line2D([], [], ls="", marker="o", ms=10, mfc=colour, mec=colour, label=label)

    handles = [disc(_ROLE_COLOURS[False], "good agent")]
    if bool(np.any(state.is_adversary)):
        handles.append(disc(_ROLE_COLOURS[True], "adversary"))
    goal = state.goal[0]
    if goal is not None and int(goal) >= 0:
        handles.append(disc(_GOAL, "goal landmark"))
    handles.append(disc(_LANDMARK, "landmark"))
    if with_beliefs:
        handles.append(
            Line2D(
                [],
                [],
                ls="-",
                lw=0.8,
                color="k",
                marker="o",
                mfc="none",
                ms=6,
                label="a landmark as its noisy observation shows it",
            )
        )
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=min(len(handles), 2 if len(fig.axes) == 1 else 3),
        fontsize=_FONT - 1,
        frameon=False,
    )


def _draw(ax: Any, state: Any, beliefs: np.ndarray | None, title: str) -> None:
    from matplotlib.patches import Circle

    ax.clear()
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for j, (pos, size) in enumerate(zip(state.landmark_pos[0], state.landmark_size)):
        colour = _GOAL if j == state.goal[0] else _LANDMARK
        ax.add_patch(Circle(pos, size, color=colour, zorder=1))
    for i, (pos, size) in enumerate(zip(state.agent_pos[0], state.agent_size)):
        colour = _ROLE_COLOURS[bool(state.is_adversary[i])]
        ax.add_patch(Circle(pos, size, color=colour, alpha=0.55, zorder=2))
        # an agent the noise leaves alone believes the truth: nothing to draw over the landmarks
        if beliefs is not None and not np.allclose(beliefs[i], state.landmark_pos[0], atol=1e-6):
            for j, believed in enumerate(beliefs[i]):
                true = state.landmark_pos[0, j]
                ax.plot([true[0], believed[0]], [true[1], believed[1]], color=colour, lw=0.8)
                ax.plot(*believed, marker="o", mfc="none", mec=colour, ms=6, zorder=3)
    ax.set_title(title, fontsize=_FONT)


def frame_caption(
    title: str, setting: str, episode: Episode, index: int, t: int, hold_steps: int
) -> str:
    """A panel's caption at step ``t`` of episode ``index``: whether the goal is met now and for
    how many steps, and on the episode's last frame its outcome instead."""
    caption = f"{title}\n{setting}\nepisode {index + 1}, step {t + 1}: "
    if t == len(episode.states) - 1:  # the outcome, not the last step's goal state
        return caption + f"episode {'SUCCESS' if episode.success else 'failure'}"
    held = 0
    for met in episode.met[: t + 1]:
        held = held + 1 if met else 0
    if not held:
        return caption + "goal not met"
    if held <= hold_steps:
        return caption + f"goal held {held}/{hold_steps}"
    return caption + f"goal held {held} steps (>= {hold_steps})"


def render_frames(
    runs: Sequence[tuple[str, list[Episode]]],
    game: str,
    noise: Mapping[str, float],
    *,
    hold_steps: int = 10,
    every: int = 1,
    dpi: int = 100,
) -> list[np.ndarray]:
    """One RGB frame per ``every`` steps (and each episode's last): the policies' panels side
    by side, each titled ``name`` (its method above its folder) with its caption, and one
    legend below them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = ", ".join(f"{k} {v:g}" for k, v in evaluable(noise).items()) or "no noise"
    fig, axes = plt.subplots(1, len(runs), figsize=(5.0 * len(runs), 5.9), squeeze=False, dpi=dpi)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.82, bottom=0.2, wspace=0.05)
    first = runs[0][1][0]
    _legend(fig, first.states[0], any(b is not None for b in first.beliefs))
    frames: list[np.ndarray] = []
    n_episodes = min(len(episodes) for _, episodes in runs)
    for e in range(n_episodes):
        length = min(len(episodes[e].states) for _, episodes in runs)
        for t in range(length):
            if t % every and t != length - 1:
                continue
            for ax, (name, episodes) in zip(axes[0], runs):
                episode = episodes[e]
                caption = frame_caption(name, f"{game}, {levels}", episode, e, t, hold_steps)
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
