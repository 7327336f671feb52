"""rl-zoo-style YAML hyperparameter files: one entry per game id, rl-zoo's vocabulary.

An entry means what it means in rl-baselines3-zoo (``rl_zoo3/exp_manager.py``): ``n_envs``
(here: game copies; each copy adds one sub-env per agent), ``n_timesteps`` (agent-steps, as SB3
counts them), ``policy``, ``policy_kwargs`` (a dict, or the string rl-zoo writes, parsed
without ``eval``), ``normalize`` (bool, dict or string of VecNormalize kwargs; ``gamma`` is
copied in as rl-zoo does), ``env_kwargs``, ``vec_env_wrapper`` and ``callback`` (dotted names,
optionally with kwargs), ``lin_<x>`` schedules for ``learning_rate``/``clip_range``/
``clip_range_vf`` (``progress_remaining * x``; numbers become constant schedules, negatives
are left alone), and the algorithm's own hyperparameters. Two blocks are ours: ``noise``
(level per kind, ``truncate``, ``agents``) and ``curriculum`` (see ``docs/config.md``).
"""

from __future__ import annotations

import inspect
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from sb3_robust_cl.config.checks import (
    ALGOS,
    MAX_AGENTS,
    MAX_BUFFER,
    MAX_COPIES,
    MAX_CYCLES,
    MAX_SUB_ENVS,
    MAX_TIMESTEPS,
    check_count,
    check_real,
    numeric,
    suggest,
    why,
)
from sb3_robust_cl.config.code import resolve_class
from sb3_robust_cl.config.literal import literal
from sb3_robust_cl.config.yaml_files import load_yaml_file
from sb3_robust_cl.envs.build import BACKENDS, make_vec_env
from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.envs.games.success import SUCCESS_RULES
from sb3_robust_cl.noise.levels import parse_noise
from sb3_robust_cl.noise.registry import NOISE_KINDS
from sb3_robust_cl.noise.sampling import check_truncate

__all__ = [
    "ALGOS",
    "MAX_AGENTS",
    "MAX_COPIES",
    "MAX_TIMESTEPS",
    "RunConfig",
    "ConstantSchedule",
    "LinearSchedule",
    "check_count",
    "check_real",
    "default_config_path",
    "load_config",
    "read_entry",
    "merge_overrides",
    "parse_hyperparam_value",
]

ZOO_KEYS = (
    "n_envs",
    "n_timesteps",
    "policy",
    "policy_kwargs",
    "normalize",
    "env_kwargs",
    "vec_env_wrapper",
    "callback",
    "frame_stack",
    "env_wrapper",
    "monitor_kwargs",
)
OUR_KEYS = ("noise", "curriculum", "critic")
#: what the value network sees: the agent's own observation, or the global state (MAPPO's
#: centralized critic: ``sb3_robust_cl.policies.CentralCriticPolicy``)
CRITICS = ("local", "central")
#: Blocks whose overrides merge into the entry's instead of replacing them.
MERGED_KEYS = ("env_kwargs", "noise", "curriculum")
NOISE_KEYS = (*NOISE_KINDS, "truncate", "agents")
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")
ENV_KWARGS = tuple(
    p
    for p in inspect.signature(make_vec_env).parameters
    if p
    not in (
        "game",
        "n_envs",
        "seed",
        "noise",
        "noise_agents",
        "noise_kinds",
        "truncate",
        "monitor",
        "game_kwargs",
        "central_state",  # set by the entry's `critic: central`, with the policy to read it
    )
)


def _algos() -> dict[str, type]:
    import stable_baselines3 as sb3

    return {
        "a2c": sb3.A2C,
        "ppo": sb3.PPO,
        "dqn": sb3.DQN,
        "sac": sb3.SAC,
        "td3": sb3.TD3,
        "ddpg": sb3.DDPG,
    }


class LinearSchedule:
    """rl-zoo's ``SimpleLinearSchedule``: ``progress_remaining * initial_value``."""

    def __init__(self, initial_value: float | str) -> None:
        self.initial_value = float(initial_value)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial_value

    def __repr__(self) -> str:
        return f"lin_{self.initial_value}"


class ConstantSchedule:
    """rl-zoo's ``ConstantSchedule``: always ``value``."""

    def __init__(self, value: float) -> None:
        self.value = float(value)

    def __call__(self, progress_remaining: float) -> float:
        return self.value

    def __repr__(self) -> str:
        return f"{self.value}"


def parse_hyperparam_value(text: str) -> Any:
    """A ``--hyperparams key:value`` value: a Python literal (rl-zoo evaluates it; we parse it
    safely), YAML's ``true``/``false``/``null`` (the spelling of the zoo files), or the text
    itself when it is a bare word such as ``lin_3e-4``."""
    yaml_words = {"true": True, "false": False, "null": None}
    if text in yaml_words:
        return yaml_words[text]
    try:
        return literal(text)
    except ValueError:
        if text and all(c.isalnum() or c in "_.-+" for c in text):
            return text
        raise


def _dotted_with_kwargs(value: Any, key: str, kind: type) -> list[tuple[Any, dict[str, Any]]]:
    """rl-zoo's format for ``vec_env_wrapper``/``callback``: a name, a ``{name: kwargs}``, or a
    list; each name must be a ``kind`` class that the file may name (:mod:`config.code`)."""
    if value is None:
        return []
    entries = value if isinstance(value, list) else [value]
    out = []
    for entry in entries:
        if isinstance(entry, Mapping):
            if len(entry) != 1:
                raise ValueError(
                    f"`{key}` entry {dict(entry)!r} must have one name: check the indentation"
                )
            name, kwargs = next(iter(entry.items()))
            if kwargs is not None and not isinstance(kwargs, Mapping):
                raise ValueError(f"`{key}` {name!r}: its kwargs must be a mapping, got {kwargs!r}")
            kwargs = dict(kwargs or {})
        elif isinstance(entry, str):
            name, kwargs = entry, {}
        else:
            raise ValueError(
                f"`{key}` entries must be dotted names or {{name: kwargs}}, got {entry!r}"
            )
        out.append((resolve_class(name, key, kind), kwargs))
    return out


@dataclass
class RunConfig:
    """One entry of a zoo file, resolved: what ``train`` needs to build envs and the model."""

    algo: str
    env: str
    n_envs: int = 8
    n_timesteps: int = 1_000_000
    policy: str = "MlpPolicy"
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    normalize: bool = False
    normalize_kwargs: dict[str, Any] = field(default_factory=dict)
    vec_env_wrappers: list[tuple[Any, dict[str, Any]]] = field(default_factory=list)
    callbacks: list[tuple[Any, dict[str, Any]]] = field(default_factory=list)
    noise: dict[str, float] = field(default_factory=dict)
    truncate: float = 2.0
    noise_agents: Any = "default"
    curriculum: dict[str, Any] | None = None
    critic: str = "local"
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def algo_class(self) -> type:
        return _algos()[self.algo]


def _on_policy() -> type:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    return OnPolicyAlgorithm


def default_config_path(algo: str) -> Path:
    """The shipped ``zoo_configs/<algo>.yml``: inside the installed package
    (``sb3_robust_cl/zoo_configs``), or at the top of the source tree for an editable install."""
    package = Path(__file__).resolve().parents[1]  # sb3_robust_cl/
    installed = package / "zoo_configs" / f"{algo}.yml"
    return installed if installed.is_file() else package.parent / "zoo_configs" / f"{algo}.yml"


def read_yaml_mapping(
    path: str | Path, what: str, *, missing: str = "", shape: str = "a mapping"
) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping; a missing file, bad YAML or another shape is
    a one-line ``ValueError`` naming the file (``what``: "config file", "sweep file")."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} not found{missing}")
    data = load_yaml_file(path, what)
    if not isinstance(data, dict):
        raise ValueError(f"{what} {str(path)!r} must be {shape}, got {type(data).__name__}")
    return data


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a zoo file; a missing or malformed file is a ``ValueError`` naming it."""
    return read_yaml_mapping(
        path,
        "config file",
        missing=": pass an existing file with -conf",
        shape="a mapping of env ids to entries",
    )


#: Ranges of hyperparameters and env kwargs by name: ``(low, high, low_open, reason)``.
RANGES: dict[str, tuple[Any, Any, bool, str]] = {
    "n_steps": (1, 10**6, False, ""),
    "batch_size": (1, MAX_BUFFER, False, ""),
    "n_epochs": (1, 10_000, False, ""),
    "gamma": (0.0, 1.0, False, ""),
    "gae_lambda": (0.0, 1.0, False, ""),
    "ent_coef": (0.0, None, False, ""),
    "vf_coef": (0.0, None, False, ""),
    "max_grad_norm": (0.0, None, True, ""),
    "target_kl": (0.0, None, True, ""),
    "buffer_size": (1, MAX_BUFFER, False, "buffer"),
    "learning_starts": (0, None, False, ""),
    "tau": (0.0, 1.0, False, ""),
    "gradient_steps": (-1, None, False, ""),
    "target_update_interval": (1, None, False, ""),
    "exploration_fraction": (0.0, 1.0, False, ""),
    "exploration_initial_eps": (0.0, 1.0, False, ""),
    "exploration_final_eps": (0.0, 1.0, False, ""),
    "sde_sample_freq": (-1, None, False, ""),
    "stats_window_size": (1, None, False, ""),
    "rms_prop_eps": (0.0, None, True, ""),
    "policy_delay": (1, None, False, ""),
    "target_policy_noise": (0.0, None, False, ""),
    "target_noise_clip": (0.0, None, False, ""),
    # env kwargs
    "max_cycles": (1, MAX_CYCLES, False, "cycles"),
    "hold_steps": (1, MAX_CYCLES, False, "cycles"),
    "local_ratio": (0.0, 1.0, False, ""),
    "num_agent_neighbors": (0, None, False, ""),
    "num_landmark_neighbors": (0, None, False, ""),
}
#: Algorithm arguments a run sets itself, and where instead.
ALGO_RESERVED = {
    "seed": "--seed",
    "verbose": "--verbose",
    "tensorboard_log": "-tb/--tensorboard-log",
    "device": "nothing (runs use the CPU)",
    "_init_setup_model": "nothing",
}
NORMALIZE_KEYS = {
    "norm_obs": bool,
    "norm_reward": bool,
    "clip_obs": float,
    "clip_reward": float,
    "gamma": float,
    "epsilon": float,
}
_SIMPLE = {"int": int, "float": float, "bool": bool, "str": str, "None": type(None)}


def _simple_types(annotation: Any) -> tuple[type, ...] | None:
    """The plain types of an annotation (``int``, ``float | None``, ``'int | None'``), or
    ``None`` when it names anything else (a schedule, a class, a tuple): SB3 judges those."""
    if isinstance(annotation, str):
        parts = [part.strip() for part in annotation.split("|")]
        return tuple(_SIMPLE[p] for p in parts) if all(p in _SIMPLE for p in parts) else None
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        args = typing.get_args(annotation)
    else:
        args = (annotation,)
    return args if all(a in _SIMPLE.values() for a in args) else None


def _typed(value: Any, allowed: tuple[type, ...], where: str) -> Any:
    """``value`` as one of the plain types ``allowed`` (an integral float or numeric text
    becomes an int where an int is wanted, numeric text a float), or a one-line error."""
    names = " or ".join(sorted("None" if t is type(None) else t.__name__ for t in allowed))
    if value is None and type(None) in allowed:
        return None
    if bool in allowed and not {int, float, str} & set(allowed):
        if isinstance(value, bool):
            return value
        raise ValueError(f"`{where}` must be true or false, got {value!r}")
    if isinstance(value, bool):
        if bool in allowed:
            return value
        raise ValueError(f"`{where}` must be {names}, got {value!r}")
    if isinstance(value, str) and str in allowed:
        return value
    number = numeric(value)
    if int in allowed and float not in allowed:
        if isinstance(number, float) and math.isfinite(number) and number == int(number):
            return int(number)
        if isinstance(number, int):
            return number
        raise ValueError(f"`{where}` must be an integer, got {value!r}")
    if float in allowed:
        if number is None:
            raise ValueError(f"`{where}` must be a number, got {value!r}")
        if not math.isfinite(number):
            raise ValueError(f"`{where}` must be a finite number, got {value!r}")
        return number
    raise ValueError(f"`{where}` must be {names}, got {value!r}")


def _check_range(key: str, value: Any, where: str) -> None:
    if key not in RANGES or isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    low, high, low_open, reason = RANGES[key]
    if isinstance(low, int) and isinstance(value, int):
        check_count(value, where, low=low, high=high, reason=reason)
    else:
        check_real(value, where, low=low, high=high, low_open=low_open, reason=reason)


def _check_finite(value: Any, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"`{where}` must be a finite number, got {value!r}")
    if isinstance(value, Mapping):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for item in value:
            _check_finite(item, where)


def _check_algo_kwargs(algo_class: type, kwargs: dict[str, Any]) -> None:
    """Types (from the constructor's annotations), finiteness and ranges, in place."""
    parameters = inspect.signature(algo_class.__init__).parameters
    for key in list(kwargs):
        if key in ALGO_RESERVED:
            raise ValueError(f"`{key}` is set by the command: use {ALGO_RESERVED[key]}")
        if key in SCHEDULE_KEYS or key == "policy_kwargs":
            continue
        allowed = _simple_types(parameters[key].annotation) if key in parameters else None
        if allowed is not None:
            kwargs[key] = _typed(kwargs[key], allowed, key)
        _check_finite(kwargs[key], key)
        _check_range(key, kwargs[key], key)


def _check_layers(value: Any, where: str) -> None:
    if not isinstance(value, list) or any(
        isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100_000 for n in value
    ):
        raise ValueError(
            f"`{where}` must be a list of layer sizes (integers 1..100000) like [64, 64], "
            f"got {value!r}"
        )


def _check_policy_kwargs(policy_kwargs: dict[str, Any]) -> None:
    net_arch = policy_kwargs.get("net_arch")
    if isinstance(net_arch, Mapping):
        for key, layers in net_arch.items():
            _check_layers(layers, f"policy_kwargs.net_arch.{key}")
    elif net_arch is not None:
        _check_layers(net_arch, "policy_kwargs.net_arch")
    activation = policy_kwargs.get("activation_fn")
    if activation is not None:
        import torch.nn as nn

        if not (isinstance(activation, type) and issubclass(activation, nn.Module)):
            raise ValueError(
                f"`policy_kwargs.activation_fn` must be a torch module class such as nn.ReLU, "
                f"got {activation!r}"
            )
    _check_finite(policy_kwargs, "policy_kwargs")


def _check_normalize(kwargs: dict[str, Any]) -> None:
    for key, value in kwargs.items():
        if key not in NORMALIZE_KEYS:
            raise ValueError(
                f"unknown key {key!r} in `normalize`: {suggest(key, NORMALIZE_KEYS)}"
                f"use {', '.join(NORMALIZE_KEYS)}"
            )
        if NORMALIZE_KEYS[key] is bool:
            kwargs[key] = _typed(value, (bool,), f"normalize.{key}")
        elif key == "gamma":
            kwargs[key] = check_real(value, f"normalize.{key}", low=0.0, high=1.0)
        else:
            kwargs[key] = check_real(value, f"normalize.{key}", low=0.0, low_open=True)


def n_agents(game: str, env_kwargs: Mapping[str, Any]) -> int:
    """Agents per copy of ``game`` with these env kwargs (from its batched engine; cheap)."""
    engine = get_game(game).engine
    kwargs = {k: env_kwargs[k] for k in ("N",) if k in env_kwargs and k in engine.supported_kwargs}
    return len(engine(1, 1, **kwargs).agent_names)


def _check_env_kwargs(game: str, env_kwargs: dict[str, Any], n_envs: int) -> None:
    """Types (from ``make_vec_env``'s and the game's annotations) and ranges, in place."""
    signatures = [
        inspect.signature(make_vec_env).parameters,
        inspect.signature(get_game(game).raw_env_fn()).parameters,
    ]
    for key in list(env_kwargs):
        annotation = next((p[key].annotation for p in signatures if key in p), None)
        allowed = _simple_types(annotation) if annotation is not None else None
        if allowed is not None:
            env_kwargs[key] = _typed(env_kwargs[key], allowed, f"env_kwargs.{key}")
        _check_finite(env_kwargs[key], f"env_kwargs.{key}")
        _check_range(key, env_kwargs[key], f"env_kwargs.{key}")
    if env_kwargs.get("backend", "batched") not in BACKENDS:
        raise ValueError(
            f"`env_kwargs.backend` must be one of {', '.join(BACKENDS)}, got {env_kwargs['backend']!r}"
        )
    rule = env_kwargs.get("success_rule", "held")
    if rule not in SUCCESS_RULES:
        raise ValueError(f"`env_kwargs.success_rule` must be one of {SUCCESS_RULES}, got {rule!r}")
    if "N" in env_kwargs:
        top = MAX_AGENTS.get(game)
        reason = "spread" if game == "simple_spread_v3" else "agents"
        check_count(env_kwargs["N"], "env_kwargs.N", low=1, high=top, reason=reason)
    agents = n_agents(game, env_kwargs)
    if n_envs * agents > MAX_SUB_ENVS:
        raise ValueError(
            f"`n_envs` {n_envs} x {agents} agents = {n_envs * agents} sub-envs, more than "
            f"{MAX_SUB_ENVS}{why('sub_envs')}"
        )


def _noise_block(block: Any) -> tuple[dict[str, float], float, Any]:
    if block is None:
        return {}, 2.0, "default"
    if not isinstance(block, Mapping):
        raise ValueError(
            f"`noise` must be a mapping like {{obs: 0.5, truncate: 2.0}}, got {block!r}"
        )
    for key in block:
        if key not in NOISE_KEYS:
            raise ValueError(
                f"unknown key {key!r} in `noise`: {suggest(key, NOISE_KEYS)}use {', '.join(NOISE_KEYS)}"
            )
    levels = parse_noise({k: block[k] for k in NOISE_KINDS if k in block})
    truncate = check_truncate(block.get("truncate", 2.0))  # at the door, before a run folder
    return levels, truncate, block.get("agents", "default")


def _schedules(kwargs: dict[str, Any]) -> None:
    for key in SCHEDULE_KEYS:
        if key not in kwargs:
            continue
        value = kwargs[key]
        positive = True  # a rate, a clip range, an exploration std: each must be > 0
        if isinstance(value, str) and numeric(value) is not None:
            value = numeric(value)  # PyYAML reads 3e-4 (no dot) as text
        if isinstance(value, str):
            prefix, _, number = value.partition("_")
            if prefix != "lin":
                raise ValueError(
                    f"`{key}: {value}` is not a schedule: write lin_<initial value>, e.g. lin_3e-4"
                )
            try:
                float(number)
            except ValueError:
                raise ValueError(f"`{key}: {value}`: {number!r} is not a number") from None
            initial = check_real(number, key, low=0.0, low_open=positive)
            kwargs[key] = LinearSchedule(initial)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            check_real(value, key, low=0.0, low_open=positive)
            kwargs[key] = ConstantSchedule(value)
        elif value is None and key != "learning_rate":
            continue
        else:
            raise ValueError(f"invalid value for `{key}`: {value!r}")


def merge_overrides(entry: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``entry`` with ``overrides`` on top, the one merge of a run's settings: an
    ``env_kwargs:``, ``noise:`` or ``curriculum:`` override merges into the entry's block
    (``curriculum.kinds`` kind by kind) instead of replacing it, so ``--noise obs=0.3``
    keeps the entry's ``truncate``."""
    params = dict(entry)
    for key, value in overrides.items():
        base = params.get(key)
        if key in MERGED_KEYS and isinstance(base, Mapping) and isinstance(value, Mapping):
            merged = {**base, **value}
            if isinstance(base.get("kinds"), Mapping) and isinstance(value.get("kinds"), Mapping):
                merged["kinds"] = _merge_kinds(base["kinds"], value["kinds"])
            params[key] = merged
        else:
            params[key] = value
    return params


def _merge_kinds(base: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for kind, spec in new.items():
        old = base.get(kind)
        both = isinstance(old, Mapping) and isinstance(spec, Mapping)
        out[kind] = {**old, **spec} if both else spec
    return out


def build_config(
    algo: str,
    env: str,
    entry: Mapping[str, Any],
    *,
    hyperparams: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> RunConfig:
    """Resolve one zoo entry (plus CLI overrides) for ``algo`` on game ``env``."""
    algo = algo.lower()
    if algo not in ALGOS:
        raise ValueError(
            f"unknown algorithm {algo!r}: {suggest(algo, ALGOS)}use one of {', '.join(ALGOS)}"
        )
    game = get_game(env).id
    params = merge_overrides(entry, hyperparams or {})
    algo_class = _algos()[algo]
    algo_params = set(inspect.signature(algo_class.__init__).parameters) - {
        "self",
        "env",
        "policy",
        "policy_kwargs",
    }
    allowed = set(ZOO_KEYS) | set(OUR_KEYS) | algo_params
    for key in params:
        if key not in allowed:
            raise ValueError(
                f"unknown key {key!r} in the {algo} entry for {game}: {suggest(key, allowed)}"
                f"keys are rl-zoo's ({', '.join(ZOO_KEYS)}), noise, curriculum, or {algo_class.__name__}'s"
            )
    for key in ("frame_stack", "env_wrapper", "monitor_kwargs"):
        if params.get(key) is not None:
            raise ValueError(
                f"`{key}` does not apply to multi-agent MPE envs; use vec_env_wrapper instead"
            )

    kwargs = {k: params[k] for k in params if k in algo_params}
    _check_algo_kwargs(algo_class, kwargs)
    policy = params.get("policy", "MlpPolicy")
    aliases = getattr(algo_class, "policy_aliases", {})
    if not isinstance(policy, str) or policy not in aliases:
        raise ValueError(
            f"`policy` must be one of {', '.join(aliases)} for {algo}, got {policy!r}"
            f"{': ' + suggest(policy, aliases).rstrip() if isinstance(policy, str) else ''}"
        )
    policy_kwargs = params.get("policy_kwargs") or {}
    if isinstance(policy_kwargs, str):
        policy_kwargs = literal(policy_kwargs)
    if not isinstance(policy_kwargs, dict):
        raise ValueError(
            f"`policy_kwargs` must be a dict or a 'dict(...)' string, got {policy_kwargs!r}"
        )
    _check_policy_kwargs(policy_kwargs)
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    _schedules(kwargs)

    normalize = params.get("normalize", False)
    normalize_kwargs: dict[str, Any] = {}
    if isinstance(normalize, str):
        normalize_kwargs, normalize = literal(normalize), True
        if not isinstance(normalize_kwargs, dict):
            raise ValueError(f"`normalize` must be true, false or a dict, got {normalize!r}")
    elif isinstance(normalize, Mapping):
        normalize_kwargs, normalize = dict(normalize), True
    elif not isinstance(normalize, bool):
        raise ValueError(f"`normalize` must be true, false or a dict, got {normalize!r}")
    if normalize and "gamma" in params:
        normalize_kwargs["gamma"] = kwargs.get("gamma", params["gamma"])
    _check_normalize(normalize_kwargs)

    if not isinstance(params.get("env_kwargs") or {}, Mapping):
        raise ValueError(f"`env_kwargs` must be a mapping, got {params['env_kwargs']!r}")
    merged_env_kwargs = dict(params.get("env_kwargs") or {})
    merged_env_kwargs.update(env_kwargs or {})
    game_params = set(inspect.signature(get_game(game).raw_env_fn()).parameters) - {
        "render_mode",
        "continuous_actions",
    }
    for key in merged_env_kwargs:
        if key not in set(ENV_KWARGS) | game_params:
            known = set(ENV_KWARGS) | game_params
            raise ValueError(
                f"unknown env_kwargs key {key!r} for {game}: {suggest(key, known)}use one of {', '.join(sorted(known))}"
            )
    critic = params.get("critic", "local")
    if critic not in CRITICS:
        raise ValueError(f"`critic` must be one of {', '.join(CRITICS)}, got {critic!r}")
    if critic == "central" and (algo not in ("ppo", "a2c") or policy != "MlpPolicy"):
        raise ValueError(
            f"`critic: central` needs an actor-critic (ppo or a2c) with policy MlpPolicy, got "
            f"{algo} with {policy}"
        )
    levels, truncate, agents = _noise_block(params.get("noise"))
    n_envs = params.get("n_envs", 8)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1 or n_envs > MAX_COPIES:
        raise ValueError(
            f"`n_envs` must be an integer in [1, {MAX_COPIES}], got {n_envs!r}{why('copies')}"
        )
    _check_env_kwargs(game, merged_env_kwargs, n_envs)
    n_timesteps = check_count(
        params.get("n_timesteps", 1_000_000),
        "n_timesteps",
        high=MAX_TIMESTEPS,
        reason="timesteps",
    )
    if "n_steps" in kwargs and issubclass(algo_class, _on_policy()):
        samples = kwargs["n_steps"] * n_envs * n_agents(game, merged_env_kwargs)
        if samples > MAX_BUFFER:
            raise ValueError(
                f"`n_steps` {kwargs['n_steps']} x {n_envs} copies x agents = {samples} samples "
                f"per rollout, more than {MAX_BUFFER}{why('buffer')}"
            )
    return RunConfig(
        algo=algo,
        env=game,
        n_envs=n_envs,
        n_timesteps=n_timesteps,
        policy=policy,
        algo_kwargs=kwargs,
        env_kwargs=merged_env_kwargs,
        normalize=bool(normalize),
        normalize_kwargs=normalize_kwargs,
        vec_env_wrappers=_dotted_with_kwargs(
            params.get("vec_env_wrapper"), "vec_env_wrapper", VecEnvWrapper
        ),
        callbacks=_dotted_with_kwargs(params.get("callback"), "callback", BaseCallback),
        noise=levels,
        truncate=truncate,
        noise_agents=agents,
        curriculum=params.get("curriculum"),
        critic=critic,
        raw={**params, "env_kwargs": merged_env_kwargs} if merged_env_kwargs else dict(params),
    )


def read_entry(algo: str, env: str, path: str | Path | None = None) -> dict[str, Any]:
    """The entry for game ``env`` (id or alias) in ``path`` (default ``zoo_configs/<algo>.yml``),
    as written: the one read of a zoo file."""
    algo_key = str(algo).lower()
    if algo_key not in ALGOS:
        raise ValueError(
            f"unknown algorithm {algo!r}: {suggest(algo_key, ALGOS)}use one of {', '.join(ALGOS)}"
        )
    where = str(path or default_config_path(algo_key))
    data = read_yaml(where)
    game = get_game(env).id
    entries = {get_game(key).id if _is_game(key) else key: value for key, value in data.items()}
    if game not in entries:
        raise ValueError(f"no entry for {game} in {where!r}: it has {', '.join(map(str, data))}")
    entry = entries[game]
    if not isinstance(entry, Mapping):
        raise ValueError(
            f"the entry for {game} must be a mapping of hyperparameters, got {entry!r}"
        )
    return dict(entry)


def load_config(
    algo: str,
    env: str,
    path: str | Path | None = None,
    *,
    hyperparams: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> RunConfig:
    """The resolved entry for game ``env`` in ``path``, with the overrides merged in."""
    entry = read_entry(algo, env, path)
    return build_config(
        str(algo).lower(), env, entry, hyperparams=hyperparams, env_kwargs=env_kwargs
    )


def _is_game(name: Any) -> bool:
    try:
        get_game(str(name))
    except ValueError:
        return False
    return True
