"""Build the shared-policy SB3 VecEnv of an MPE game, with noise wrappers on top.

The chain, one line each (STYLE.md): mpe2 game (continuous interface, no clipping wrapper)
as a :class:`~sb3_robust_cl.parallel_mpe.DirectParallelMPE` -> :class:`~sb3_robust_cl.success.EpisodeSuccess` -> :class:`~sb3_robust_cl.indicator.PadWithIndicator`
(games with two roles, or ``agent_ids``) -> SuperSuit ``pettingzoo_env_to_vec_env_v1`` ->
``concat_vec_envs_v1`` -> :class:`~sb3_robust_cl.vec_env.MultiAgentVecEnv` -> ``VecMonitor``
(noise-free episode returns) -> action, observation and reward noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import supersuit as ss
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from sb3_robust_cl.games import GameSpec, get_game
from sb3_robust_cl.indicator import PadWithIndicator
from sb3_robust_cl.parallel_mpe import DirectParallelMPE
from sb3_robust_cl.success import EpisodeSuccess, check_success_rule
from sb3_robust_cl.vec_env import MultiAgentVecEnv
from sb3_robust_cl.wrappers import NOISE_KINDS, NOISE_WRAPPERS

__all__ = ["make_vec_env", "noise_agent_mask", "parse_noise"]

# Stacking order, innermost first: action noise acts on what the game executes, observation
# noise on what the policy sees, reward noise on what the learner is paid.
_STACK_ORDER = ("action", "obs", "reward")


def parse_noise(noise: Mapping[str, float] | None) -> dict[str, float]:
    """Validate a ``{kind: std}`` mapping; unknown kinds or bad levels raise ``ValueError``."""
    levels = {kind: 0.0 for kind in NOISE_KINDS}
    for kind, std in (noise or {}).items():
        if kind not in NOISE_KINDS:
            raise ValueError(f"unknown noise kind {kind!r}: use one of {', '.join(NOISE_KINDS)}")
        try:
            value = float(std)
        except (TypeError, ValueError):
            raise ValueError(
                f"noise level for {kind!r} must be a number >= 0, got {std!r}"
            ) from None
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"noise level for {kind!r} must be a finite number >= 0, got {std!r}")
        levels[kind] = value
    return levels


def _build_game(
    spec: GameSpec,
    max_cycles: int,
    success_rule: str,
    hold_steps: int,
    game_kwargs: Mapping[str, Any],
) -> Any:
    raw = spec.raw_env_fn()(max_cycles=max_cycles, continuous_actions=True, **game_kwargs)
    game = DirectParallelMPE(raw)  # one world step per step: aec_to_parallel's result, faster
    return EpisodeSuccess(game, spec.goal_met, success_rule=success_rule, hold_steps=hold_steps)


def noise_agent_mask(
    spec: GameSpec, agent_names: Sequence[str], noise_agents: str | Sequence[str] = "default"
) -> np.ndarray:
    """Bool mask over ``agent_names``: which agents the noise perturbs.

    ``"default"`` is the paper's setting (all agents in cooperative navigation, the good
    agents only in keep-away and physical deception); ``"all"``, ``"good"``,
    ``"adversary"``, or a list of agent names.
    """
    names = list(agent_names)
    if isinstance(noise_agents, str):
        choice = spec.default_noise_agents if noise_agents == "default" else noise_agents
        if choice == "all":
            return np.ones(len(names), dtype=bool)
        if choice == "good":
            return np.array([not spec.is_adversary(n) for n in names])
        if choice == "adversary":
            return np.array([spec.is_adversary(n) for n in names])
        noise_agents = [noise_agents]
    unknown = sorted(set(noise_agents) - set(names))
    if unknown:
        raise ValueError(
            f"unknown agent name(s) {unknown} in `noise_agents` for {spec.id}: use 'default', "
            f"'all', 'good', 'adversary' or names from {sorted(set(names))}"
        )
    return np.isin(np.asarray(names), list(noise_agents))


def make_vec_env(
    game: str,
    n_envs: int = 8,
    *,
    seed: int | None = None,
    noise: Mapping[str, float] | None = None,
    noise_agents: str | Sequence[str] = "default",
    noise_kinds: Sequence[str] = NOISE_KINDS,
    truncate: float = 2.0,
    max_cycles: int = 100,
    continuous_actions: bool = False,
    success_rule: str = "held",
    hold_steps: int = 10,
    agent_ids: bool = False,
    monitor: bool = True,
    **game_kwargs: Any,
) -> VecEnv:
    """The MPE game ``game`` as one SB3 VecEnv: every agent of every copy is a sub-env.

    :param game: an id of :data:`sb3_robust_cl.GAMES` or a paper alias
        (``"cooperative_navigation"``, ``"keep_away"``, ``"physical_deception"``).
    :param n_envs: game copies; the VecEnv has ``n_envs * n_agents`` sub-envs.
    :param seed: seeds the game copies and each noise wrapper's own stream.
    :param noise: ``{"obs": mu, "action": nu, "reward": epsilon}``; a wrapper of each kind is
        stacked even at level 0, so a curriculum can raise it later.
    :param noise_agents: who is perturbed: see :func:`noise_agent_mask`.
    :param noise_kinds: the kinds to stack wrappers for (an evaluation env leaves out
        ``"reward"``, which plays no part at evaluation); a level for a kind left out is an error.
    :param truncate: truncation of the noise, in sigmas.
    :param max_cycles: episode length (the paper's 100; mpe2's default is 25).
    :param continuous_actions: the policy acts with ``Box(0, 1, (5,))`` instead of
        ``Discrete(5)``.
    :param success_rule: what ``info["is_success"]`` reports: ``"held"`` (goal met for
        ``hold_steps`` consecutive steps), ``"any"`` (the paper's: met at some step) or
        ``"final"`` (met at the last step). All three are in ``info`` as ``success_<rule>``.
    :param hold_steps: steps the ``"held"`` rule asks for.
    :param agent_ids: append a one-hot agent index to every observation (breaks the symmetry
        of identical agents under one shared policy); without it, games with two roles get a
        one-hot role indicator. Noise never touches these columns.
    :param monitor: wrap a ``VecMonitor`` under the noise (episode returns stay noise-free).
    :param game_kwargs: passed to the mpe2 game (e.g. ``N=3``, ``local_ratio=0.5``).
    """
    spec = get_game(game)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"`n_envs` must be an integer >= 1, got {n_envs!r}")
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
        raise ValueError(f"`max_cycles` must be an integer >= 1, got {max_cycles!r}")
    check_success_rule(success_rule, hold_steps)
    levels = parse_noise(noise)
    for kind in noise_kinds:
        if kind not in NOISE_KINDS:
            raise ValueError(
                f"unknown noise kind {kind!r} in `noise_kinds`: use {', '.join(NOISE_KINDS)}"
            )
    for kind, level in levels.items():
        if level and kind not in noise_kinds:
            raise ValueError(
                f"noise {kind}={level} was given, but {kind!r} is not in `noise_kinds`"
            )
    for key in ("continuous_actions", "render_mode"):
        if key in game_kwargs:
            raise ValueError(f"`{key}` is set by make_vec_env itself; remove it from game_kwargs")

    par = _build_game(spec, max_cycles, success_rule, hold_steps, game_kwargs)
    agent_names = list(par.possible_agents)
    own_dims = [par.observation_space(a).shape[0] for a in agent_names]
    if agent_ids or len(set(own_dims)) > 1:
        par = PadWithIndicator(par, by="agent" if agent_ids else "role")
    vec = ss.pettingzoo_env_to_vec_env_v1(par)
    concat = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=0, base_class="gymnasium")

    obs_dim = concat.observation_space.shape[0]
    features = np.zeros((len(agent_names), obs_dim), dtype=bool)
    for row, dim in enumerate(own_dims):
        features[row, :dim] = True
    venv: VecEnv = MultiAgentVecEnv(
        concat,
        agent_names,
        np.tile(features, (n_envs, 1)),
        continuous_actions=continuous_actions,
        game=spec.id,
    )
    if monitor:
        venv = VecMonitor(venv)

    mask = np.tile(noise_agent_mask(spec, agent_names, noise_agents), n_envs)
    for kind in (k for k in _STACK_ORDER if k in noise_kinds):
        venv = NOISE_WRAPPERS[kind](venv, levels[kind], truncate=truncate, mask=mask)
    venv.seed(seed)
    return venv
