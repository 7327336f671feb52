"""``sb3-robust-cl enjoy``: watch a trained policy play, under noise, as a GIF or MP4.

Plays deterministic (or, with ``--stochastic``, sampled) episodes of a saved model (a run
folder or a ``.zip`` inside one, as ``evaluate`` takes; rl-zoo's ``--load-best``,
``--load-checkpoint N`` and ``--load-last-checkpoint`` pick another model of the folder) on
one game copy and draws every step of the true world with matplotlib:
agents coloured by role (blue good, red adversary), landmarks grey, the goal green, a legend,
each panel titled by how its policy was trained (curriculum, fixed noise levels, or
noise-free) above its folder, and the caption (game, noise levels, step, whether the goal is
met now and for how many steps; on an episode's last frame its outcome). Under observation
noise each perturbed agent's *belief* is drawn too: the landmarks where its noisy observation
puts them, mapped back to the world from the agent's true position (hollow markers in the
agent's colour, joined to the true landmark); an agent the noise leaves alone has none. With
``compare`` two policies play side by side on the same seeds and the same noise draws (the
noise wrappers are seeded alike and draw the same number of samples each step).

Without an output file it prints each episode's success and true return.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_robust_cl.commands.arguments import (
    PROG,
    CliError,
    add_action_choice,
    add_model_choice,
    add_trust_flags,
    add_verbose,
    parse_noise_levels,
    positive_int,
    refuse_training_only,
    seed,
)
from sb3_robust_cl.noise.levels import describe_levels
from sb3_robust_cl.noise.registry import evaluable

if TYPE_CHECKING:
    from sb3_robust_cl.run.saved import SavedRun

__all__ = [
    "EXAMPLE",
    "SUMMARY",
    "Episode",
    "add_arguments",
    "load_policy",
    "method_label",
    "play",
    "render_frames",
    "write_video",
]

SUMMARY = "watch a trained policy play under noise (GIF/MP4, or per-episode success)"
EXAMPLE = (
    f"{PROG} enjoy logs/ppo/simple_spread_v3_1 --noise obs=0.3 --gif obs03.gif "
    "--compare logs/ppo/simple_spread_v3_2"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``enjoy``'s flags (rl-zoo's ``enjoy`` names where it has the flag)."""
    parser.add_argument("model", metavar="MODEL_OR_RUN", help="a run folder or a .zip inside one")
    parser.add_argument("--noise", nargs="*", default=[], metavar="KIND=LEVEL", help="e.g. obs=0.3")
    parser.add_argument("--n-episodes", type=positive_int, default=3, help="episodes to play")
    parser.add_argument("--seed", type=seed, default=0, help="seed of the layouts and the noise")
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--gif", default=None, metavar="OUT.gif", help="write a GIF")
    output.add_argument(
        "--mp4", default=None, metavar="OUT.mp4", help="write an MP4 (imageio-ffmpeg)"
    )
    add_model_choice(parser, "play")
    add_action_choice(
        parser, stochastic_help="actions sampled from the policy (both policies, with --compare)"
    )
    parser.add_argument("--fps", type=positive_int, default=10, help="frames per second")
    parser.add_argument(
        "--every", type=positive_int, default=1, help="draw one step in EVERY (smaller files)"
    )
    parser.add_argument(
        "--compare",
        default=None,
        metavar="OTHER",
        help="a second policy (a run folder's <env>.zip, or a .zip), drawn side by side; the "
        "--load-* flags pick MODEL_OR_RUN's model only",
    )
    add_trust_flags(parser)
    add_verbose(parser)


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
    true_return: float = 0.0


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
_GOAL, _LANDMARK = "#2ca02c", "#7f7f7f"
_FONT = 10


def method_label(policy: SavedRun) -> str:
    """How ``policy`` was trained, for its panel's title: a curriculum, fixed noise levels
    (a range for domain randomisation), or no noise."""
    from sb3_robust_cl.run.layout import CURRICULUM_DIR

    if (policy.run_dir / CURRICULUM_DIR).is_dir():
        return "curriculum"
    levels = describe_levels(policy.config.noise)
    return f"trained at {levels}" if levels else "trained without noise"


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
    from sb3_robust_cl.run.layout import select_model

    model = select_model(
        args.model,
        load_best=args.load_best,
        load_checkpoint=args.load_checkpoint,
        load_last_checkpoint=args.load_last_checkpoint,
    )
    policies = [load_policy(model, trust_pickle=args.trust_pickle)]
    if args.compare:
        policies.append(load_policy(args.compare, trust_pickle=args.trust_pickle))
    runs = [
        (p.name, play(p, noise, args.n_episodes, args.seed, deterministic=args.deterministic))
        for p in policies
    ]
    titles = [f"{method_label(p)}\n({p.name})" for p in policies]
    for name, episodes in runs:
        for e, episode in enumerate(episodes, 1):
            outcome = "success" if episode.success else "failure"
            print(f"{name} episode {e}: {outcome}, true return {episode.true_return:.2f}")
    if out is not None:
        config = policies[0].config
        frames = render_frames(
            [(title, episodes) for title, (_, episodes) in zip(titles, runs)],
            config.env,
            noise,
            hold_steps=int(config.env_kwargs.get("hold_steps", 10)),
            every=args.every,
        )
        print(f"written: {write_video(frames, out, args.fps)} ({len(frames)} frames)")
    return 0
