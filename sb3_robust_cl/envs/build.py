"""Build the shared-policy SB3 VecEnv of a game, with noise wrappers on top.

Two backends give the same ``VecEnv`` contract (``sb3_robust_cl.envs.games``):

- ``batched`` (the default for the three MPE games): one
  :class:`~sb3_robust_cl.envs.games.engine.BatchedMPE` steps every copy at once, bit-identical
  to mpe2, as a :class:`~sb3_robust_cl.envs.games.batched_vec_env.BatchedMPEVecEnv`;
- ``pettingzoo`` (mpe2 itself, and any PettingZoo ``ParallelEnv`` a user brings), one line
  each (STYLE.md): the game (mpe2's continuous interface, no clipping wrapper, as a
  :class:`~sb3_robust_cl.envs.games.parallel_mpe.DirectParallelMPE`) ->
  :class:`~sb3_robust_cl.envs.games.success.EpisodeSuccess` ->
  :class:`~sb3_robust_cl.envs.games.indicator.PadWithIndicator` (games with two roles, or
  ``agent_ids``) -> SuperSuit ``pettingzoo_env_to_vec_env_v1`` -> ``concat_vec_envs_v1`` ->
  :class:`~sb3_robust_cl.envs.games.pettingzoo_vec_env.MultiAgentVecEnv`.

Then ``VecMonitor`` (noise-free episode returns) -> one noise wrapper per kind, in the
registry's stack order (:mod:`sb3_robust_cl.noise.registry`).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import supersuit as ss
from gymnasium import spaces
from pettingzoo import AECEnv
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from sb3_robust_cl.config.checks import MAX_AGENTS, MAX_COPIES, MAX_CYCLES, MAX_SUB_ENVS, why
from sb3_robust_cl.envs.central_state import VecCentralState
from sb3_robust_cl.envs.games.batched_vec_env import BatchedMPEVecEnv
from sb3_robust_cl.envs.games.indicator import (
    ObservationLayout,
    PadWithIndicator,
    observation_layout,
)
from sb3_robust_cl.envs.games.parallel_mpe import DirectParallelMPE
from sb3_robust_cl.envs.games.pettingzoo_vec_env import MultiAgentVecEnv
from sb3_robust_cl.envs.games.render import WorldRenderer
from sb3_robust_cl.envs.games.shared_vec_env import SharedPolicyVecEnv
from sb3_robust_cl.envs.games.specs import GameSpec, get_game, is_adversary
from sb3_robust_cl.envs.games.success import EpisodeSuccess, TrueReward, check_success_rule
from sb3_robust_cl.noise.levels import parse_noise
from sb3_robust_cl.noise.registry import NOISE_KINDS, get_kind, stack_order

__all__ = ["BACKENDS", "make_vec_env", "noise_agent_mask"]

BACKENDS = ("batched", "pettingzoo")


def _mpe_game(
    spec: GameSpec,
    max_cycles: int,
    success_rule: str,
    hold_steps: int,
    game_kwargs: Mapping[str, Any],
) -> Any:
    raw = spec.raw_env_fn()(max_cycles=max_cycles, continuous_actions=True, **game_kwargs)
    game = DirectParallelMPE(raw)  # one world step per step: aec_to_parallel's result, faster
    return EpisodeSuccess(game, spec.goal_met, success_rule=success_rule, hold_steps=hold_steps)


def _constant_columns(spec: GameSpec, game_kwargs: Mapping[str, Any]) -> list[list[int]]:
    """The game's constant observation columns, as its engine knows them (same layout)."""
    engine_cls = spec.engine
    known = {k: v for k, v in game_kwargs.items() if k in engine_cls.supported_kwargs}
    return engine_cls(1, 1, **known).constant_columns


def _indicator(agent_ids: bool, own_dims: Sequence[int]) -> str:
    if agent_ids:
        return "agent"
    return "role" if len(set(own_dims)) > 1 else "none"


def _batched_vec_env(
    spec: GameSpec,
    n_envs: int,
    max_cycles: int,
    continuous_actions: bool,
    success_rule: str,
    hold_steps: int,
    agent_ids: bool,
    game_kwargs: Mapping[str, Any],
) -> SharedPolicyVecEnv:
    engine_cls = spec.engine
    unsupported = sorted(set(game_kwargs) - set(engine_cls.supported_kwargs))
    if unsupported:
        allowed = ", ".join(engine_cls.supported_kwargs) or "none"
        raise ValueError(
            f"game kwarg(s) {unsupported} are not supported by the batched engine of "
            f"{spec.id} (it takes: {allowed}); use backend='pettingzoo' for mpe2's full set"
        )
    engine = engine_cls(n_envs, max_cycles, **game_kwargs)
    layout = ObservationLayout(
        engine.agent_names,
        engine.own_dims,
        _indicator(agent_ids, engine.own_dims),
        engine.constant_columns,
    )
    return BatchedMPEVecEnv(
        engine,
        layout,
        spec.goal_met,
        success_rule=success_rule,
        hold_steps=hold_steps,
        continuous_actions=continuous_actions,
        renderer=WorldRenderer(spec.raw_env_fn(), game_kwargs),
    )


def _pettingzoo_vec_env(
    par: Any,
    n_envs: int,
    *,
    agent_ids: bool,
    continuous_actions: bool,
    game_id: str,
    mpe: bool,
    renderer: WorldRenderer | None,
    constant_columns: list[list[int]] | None = None,
) -> SharedPolicyVecEnv:
    agent_names = list(par.possible_agents)
    own_dims = [par.observation_space(a).shape[0] for a in agent_names]
    by = _indicator(agent_ids, own_dims)
    layout = observation_layout(par, by, constant_columns)
    if by != "none":
        par = PadWithIndicator(par, by=by)
    vec = ss.pettingzoo_env_to_vec_env_v1(par)
    concat = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=0, base_class="gymnasium")
    return MultiAgentVecEnv(
        concat,
        agent_names,
        layout.feature_mask,
        action_space=None if mpe else concat.action_space,
        continuous_actions=continuous_actions,
        game=game_id,
        renderer=renderer,
    )


def noise_agent_mask(
    spec: GameSpec | None,
    agent_names: Sequence[str],
    noise_agents: str | Sequence[str] = "default",
) -> np.ndarray:
    """Bool mask over ``agent_names``: which agents the noise perturbs.

    ``"default"`` is the paper's setting (all agents in cooperative navigation, the good
    agents only in keep-away and physical deception; all agents of a user's own game);
    ``"all"``, ``"good"``, ``"adversary"`` (agents named ``adversary_*``), or a list of
    agent names.
    """
    names = list(agent_names)
    if isinstance(noise_agents, str):
        default = spec.default_noise_agents if spec is not None else "all"
        choice = default if noise_agents == "default" else noise_agents
        if choice == "all":
            return np.ones(len(names), dtype=bool)
        if choice == "good":
            return np.array([not is_adversary(n) for n in names])
        if choice == "adversary":
            adversaries = np.array([is_adversary(n) for n in names])
            if not adversaries.any():
                raise ValueError(
                    f"`noise_agents` is 'adversary', but this game has no adversary_* agents "
                    f"(its agents: {sorted(set(names))}): the noise would reach no one"
                )
            return adversaries
        noise_agents = [noise_agents]
    if not isinstance(noise_agents, (list, tuple, np.ndarray)) or not all(
        isinstance(name, str) for name in noise_agents
    ):
        raise ValueError(
            f"`noise_agents` must be 'default', 'all', 'good', 'adversary' or a list of agent "
            f"names, got {noise_agents!r}"
        )
    unknown = sorted(set(noise_agents) - set(names))
    if unknown:
        game = spec.id if spec is not None else "this game"
        raise ValueError(
            f"unknown agent name(s) {unknown} in `noise_agents` for {game}: use 'default', "
            f"'all', 'good', 'adversary' or names from {sorted(set(names))}"
        )
    return np.isin(np.asarray(names), list(noise_agents))


def make_vec_env(
    game: str | Callable[[], Any],
    n_envs: int = 8,
    *,
    backend: str = "batched",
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
    central_state: bool = False,
    monitor: bool = True,
    **game_kwargs: Any,
) -> VecEnv:
    """A game as one SB3 VecEnv: every agent of every copy is a sub-env.

    :param game: an id of :data:`sb3_robust_cl.GAMES` or a paper alias
        (``"cooperative_navigation"``, ``"keep_away"``, ``"physical_deception"``); or a
        zero-argument callable returning any PettingZoo ``ParallelEnv`` (e.g.
        ``lambda: simple_tag_v3.parallel_env(max_cycles=50)``), which always runs on the
        ``pettingzoo`` backend, with its own action space, time limit and kwargs.
    :param n_envs: game copies; the VecEnv has ``n_envs * n_agents`` sub-envs.
    :param backend: ``"batched"`` (the default: all copies stepped at once as arrays,
        bit-identical to mpe2) or ``"pettingzoo"`` (mpe2 itself through SuperSuit).
    :param seed: seeds the game copies and each noise wrapper's own stream.
    :param noise: ``{"obs": mu, "action": nu, "reward": epsilon, ...}`` (the kinds of
        :data:`sb3_robust_cl.noise.registry.KINDS`); a wrapper of each kind is stacked even at
        level 0, so a curriculum can raise it later. A level may be a range
        ``(low, high)``: domain randomisation, a level per copy drawn at each episode start.
    :param noise_agents: who is perturbed: see :func:`noise_agent_mask`.
    :param noise_kinds: the kinds to stack wrappers for (default: every kind of the registry;
        the plugin's evaluation envs keep them all, with the kinds that do not act at
        evaluation at 0, so SB3 can sync VecNormalize along both chains); a level for a kind
        left out is an error.
    :param truncate: truncation of the noise, in sigmas.
    :param max_cycles: episode length (the paper's 100; mpe2's default is 25). MPE games only
        (with a game factory, this and the other MPE-only options must keep their defaults).
    :param continuous_actions: the policy acts with ``Box(0, 1, (5,))`` instead of
        ``Discrete(5)``. MPE games only.
    :param success_rule: what ``info["is_success"]`` reports: ``"held"`` (goal met for
        ``hold_steps`` consecutive steps), ``"any"`` (the paper's: met at some step) or
        ``"final"`` (met at the last step). All three are in ``info`` as ``success_<rule>``.
        MPE games only: a user's game reports whatever its own infos say.
    :param hold_steps: steps the ``"held"`` rule asks for.
    :param agent_ids: append a one-hot agent index to every observation (breaks the symmetry
        of identical agents under one shared policy); without it, games with two roles get a
        one-hot role indicator. Noise never touches these columns.
    :param central_state: append each copy's global state (every agent's true observation and
        the agent's one-hot id) for a centralized critic
        (:class:`~sb3_robust_cl.envs.central_state.VecCentralState`,
        :class:`~sb3_robust_cl.policies.CentralCriticPolicy`, the policy to train it with: a
        plain one's actor would read the state too); observation noise never reaches it.
    :param monitor: wrap a ``VecMonitor`` under the noise (episode returns stay noise-free).
    :param game_kwargs: passed to the mpe2 game (e.g. ``N=3``, ``local_ratio=0.5``).
    :raises ValueError: for an unknown game or backend, ``n_envs`` < 1, bad levels, or game
        kwargs the batched engine does not have.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: use one of {', '.join(BACKENDS)}")
    n_envs = _integer(n_envs, "n_envs", 1, MAX_COPIES, why("copies"))
    max_cycles = _integer(max_cycles, "max_cycles", 1, MAX_CYCLES)
    if seed is not None:
        seed = _integer(seed, "seed", 0)
    for name, flag in (
        ("agent_ids", agent_ids),
        ("central_state", central_state),
        ("monitor", monitor),
        ("continuous_actions", continuous_actions),
    ):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"`{name}` must be true or false, got {flag!r}")
    if "N" in game_kwargs and not callable(game):
        n_agents, most = game_kwargs["N"], MAX_AGENTS.get(get_game(game).id)
        if isinstance(n_agents, bool) or not isinstance(n_agents, int) or n_agents < 1:
            raise ValueError(f"`N` must be an integer >= 1, got {n_agents!r}")
        if most is not None and n_agents > most:
            raise ValueError(f"`N` must be at most {most} for {get_game(game).id}, got {n_agents}")
    check_success_rule(success_rule, hold_steps)
    levels = parse_noise(noise)
    for kind in noise_kinds:
        get_kind(kind, "`noise_kinds`")
    for kind, level in levels.items():
        if level and kind not in noise_kinds:
            raise ValueError(
                f"noise {kind}={level} was given, but {kind!r} is not in `noise_kinds`"
            )
    for key in ("continuous_actions", "render_mode"):
        if key in game_kwargs:
            raise ValueError(f"`{key}` is set by make_vec_env itself; remove it from game_kwargs")

    spec: GameSpec | None = None
    if callable(game):
        if game_kwargs:
            raise ValueError(
                f"game kwargs {sorted(game_kwargs)} cannot be passed with a game factory: "
                "give them to the factory itself"
            )
        # options of the MPE games only: a user's game has its own time limit, actions and
        # success, so a changed value would be silently ignored
        mpe_only = {
            "max_cycles": (max_cycles, 100),
            "continuous_actions": (continuous_actions, False),
            "success_rule": (success_rule, "held"),
            "hold_steps": (hold_steps, 10),
        }
        changed = [f"{k}={v!r}" for k, (v, default) in mpe_only.items() if v != default]
        if changed:
            raise ValueError(
                f"{', '.join(changed)} act on the MPE games only, not on a game factory, which "
                "sets its own (e.g. lambda: game.parallel_env(max_cycles=50)): remove them"
            )
        venv: VecEnv = _pettingzoo_vec_env(
            _user_game(game),
            n_envs,
            agent_ids=agent_ids,
            continuous_actions=False,
            game_id=getattr(game, "__name__", "custom"),
            mpe=False,
            renderer=None,
        )
    else:
        spec = get_game(game)
        if backend == "batched":
            venv = _batched_vec_env(
                spec,
                n_envs,
                max_cycles,
                continuous_actions,
                success_rule,
                hold_steps,
                agent_ids,
                game_kwargs,
            )
        else:
            venv = _pettingzoo_vec_env(
                _mpe_game(spec, max_cycles, success_rule, hold_steps, game_kwargs),
                n_envs,
                agent_ids=agent_ids,
                continuous_actions=continuous_actions,
                game_id=spec.id,
                mpe=True,
                renderer=WorldRenderer(spec.raw_env_fn(), game_kwargs),
                constant_columns=_constant_columns(spec, game_kwargs),
            )
    if venv.num_envs > MAX_SUB_ENVS:
        raise ValueError(
            f"{n_envs} copies x {venv.n_agents} agents = {venv.num_envs} sub-envs, more than "
            f"{MAX_SUB_ENVS}{why('sub-envs')}"
        )
    agent_names = list(venv.agent_names[: venv.n_agents])
    if not venv.accepts_one_hot_actions and not isinstance(venv.action_space, spaces.Box):
        # a user's game with discrete actions of its own: there is nothing to perturb
        if levels["action"]:
            raise ValueError(
                f"action noise needs continuous (Box) actions or one of the MPE games; this "
                f"game's actions are {venv.action_space}: remove action={levels['action']}"
            )
        noise_kinds = [k for k in noise_kinds if k != "action"]
    obs_shape = venv.observation_space.shape
    if obs_shape is None or len(obs_shape) != 1:
        # a user's game with images or other non-flat observations: obs noise needs flat ones
        if levels["obs"]:
            raise ValueError(
                f"observation noise needs flat Box observations; this game's are "
                f"{venv.observation_space}: remove obs={levels['obs']}"
            )
        noise_kinds = [k for k in noise_kinds if k != "obs"]
    if monitor:
        venv = VecMonitor(venv)
    if central_state:
        venv = VecCentralState(venv)

    mask = np.tile(noise_agent_mask(spec, agent_names, noise_agents), n_envs)
    for kind in stack_order(noise_kinds):  # innermost first, as the registry orders them
        if kind.backends is not None and backend not in kind.backends and not callable(game):
            if levels[kind.name]:
                raise ValueError(
                    f"{kind.name} noise needs the {' or '.join(kind.backends)} backend, not "
                    f"{backend!r}: use backend='batched' or remove {kind.name}=..."
                )
            continue
        if kind.backends is not None and callable(game):
            if levels[kind.name]:
                raise ValueError(
                    f"{kind.name} noise needs one of the MPE games on the batched engine, not "
                    f"a game factory: remove {kind.name}=..."
                )
            continue
        venv = kind.wrapper(venv, levels[kind.name], truncate=truncate, mask=mask)
    venv.seed(seed)
    return venv


def _integer(value: Any, name: str, low: int, high: int | None = None, reason: str = "") -> int:
    """``value`` as an int (numpy's integers too), or a ``ValueError`` naming it and the range."""
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        number = int(value)
        if number >= low and (high is None or number <= high):
            return number
    wanted = f"in [{low}, {high}]" if high is not None else f">= {low}"
    none = " None or" if name == "seed" else ""
    raise ValueError(f"`{name}` must be{none} an integer {wanted}, got {value!r}{reason}")


def _user_game(env_fn: Callable[[], Any]) -> Any:
    par = env_fn()
    if isinstance(par, AECEnv) or not hasattr(par, "possible_agents") or not hasattr(par, "step"):
        raise ValueError(
            f"the game factory returned {type(par).__name__}, not a PettingZoo ParallelEnv; "
            "for an AEC game, convert it with pettingzoo.utils.conversions.aec_to_parallel"
        )
    return TrueReward(par)
