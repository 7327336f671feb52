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

Without an output file it prints each episode's success and true return. The playing is
:mod:`sb3_robust_cl.run.playback`, the drawing :mod:`sb3_robust_cl.report.frames`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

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

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run"]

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
    from sb3_robust_cl.report.frames import render_frames, write_video
    from sb3_robust_cl.run.layout import select_model
    from sb3_robust_cl.run.playback import load_policy, method_label, play

    model = select_model(
        args.model,
        load_best=args.load_best,
        load_checkpoint=args.load_checkpoint,
        load_last_checkpoint=args.load_last_checkpoint,
    )
    policies = [load_policy(model, trust_pickle=args.trust_pickle)]
    if args.compare:
        policies.append(load_policy(args.compare, trust_pickle=args.trust_pickle))
        first, other = (_world(p.config) for p in policies)
        if first != other:
            raise CliError(
                f"--compare {args.compare!r} plays {other[0]} with {other[1]}, but the model plays "
                f"{first[0]} with {first[1]}: side by side needs the same game and game options"
            )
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


#: env kwargs that change what a policy sees or how episodes are judged, not the world drawn
_NOT_THE_WORLD = ("success_rule", "hold_steps", "agent_ids", "central_state", "continuous_actions")


def _world(config: Any) -> tuple[str, dict[str, Any]]:
    """The game and the options that shape its world (what two panels must share)."""
    kwargs = {k: v for k, v in config.env_kwargs.items() if k not in _NOT_THE_WORLD}
    return config.env, kwargs
