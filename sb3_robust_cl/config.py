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

import difflib
import importlib
import inspect
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sb3_robust_cl.envs import make_vec_env, parse_noise
from sb3_robust_cl.games import get_game
from sb3_robust_cl.noise import check_truncate
from sb3_robust_cl.safe_eval import literal

__all__ = [
    "ALGOS",
    "RunConfig",
    "ConstantSchedule",
    "LinearSchedule",
    "default_config_path",
    "load_config",
    "parse_hyperparam_value",
    "resolve_dotted",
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
OUR_KEYS = ("noise", "curriculum")
NOISE_KEYS = ("obs", "action", "reward", "truncate", "agents")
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


ALGOS = ("a2c", "ppo", "dqn", "sac", "td3", "ddpg")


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


def suggest(name: str, choices: Any) -> str:
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.5)
    return f"did you mean {close[0]!r}? " if close else ""


def parse_hyperparam_value(text: str) -> Any:
    """A ``--hyperparams key:value`` value: a Python literal (rl-zoo evaluates it; we parse it
    safely), or the text itself when it is a bare word such as ``lin_3e-4``."""
    try:
        return literal(text)
    except ValueError:
        if text and all(c.isalnum() or c in "_.-+" for c in text):
            return text
        raise


def resolve_dotted(name: str) -> Any:
    """Import ``pkg.module.Name`` (or ``pkg.module:Name``)."""
    module_name, sep, attr = name.replace(":", ".").rpartition(".")
    if not sep or not module_name:
        raise ValueError(f"{name!r} is not a dotted name like 'package.module.Name'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"cannot import {module_name!r} for {name!r}: {error}") from None
    if not hasattr(module, attr):
        raise ValueError(
            f"{module_name!r} has no {attr!r} ({suggest(attr, dir(module))}from {name!r})"
        )
    return getattr(module, attr)


def _dotted_with_kwargs(value: Any, key: str) -> list[tuple[Any, dict[str, Any]]]:
    """rl-zoo's format for ``vec_env_wrapper``/``callback``: a name, a ``{name: kwargs}``, or a list."""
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
            kwargs = dict(kwargs or {})
        elif isinstance(entry, str):
            name, kwargs = entry, {}
        else:
            raise ValueError(
                f"`{key}` entries must be dotted names or {{name: kwargs}}, got {entry!r}"
            )
        out.append((resolve_dotted(name), kwargs))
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
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def algo_class(self) -> type:
        return _algos()[self.algo]


def default_config_path(algo: str) -> Path:
    """The shipped ``zoo_configs/<algo>.yml``: inside the installed package
    (``sb3_robust_cl/zoo_configs``), or at the top of the source tree for an editable install."""
    package = Path(__file__).resolve().parent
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
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ValueError(f"{what} {str(path)!r} is not valid YAML{where}") from None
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
    levels = parse_noise({k: block[k] for k in ("obs", "action", "reward") if k in block})
    truncate = check_truncate(block.get("truncate", 2.0))  # at the door, before a run folder
    return levels, truncate, block.get("agents", "default")


def _schedules(kwargs: dict[str, Any]) -> None:
    for key in SCHEDULE_KEYS:
        if key not in kwargs:
            continue
        value = kwargs[key]
        if isinstance(value, str):
            prefix, _, number = value.partition("_")
            if prefix != "lin":
                raise ValueError(
                    f"`{key}: {value}` is not a schedule: write lin_<initial value>, e.g. lin_3e-4"
                )
            try:
                kwargs[key] = LinearSchedule(number)
            except ValueError:
                raise ValueError(f"`{key}: {value}`: {number!r} is not a number") from None
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            if value >= 0:
                kwargs[key] = ConstantSchedule(value)
        else:
            raise ValueError(f"invalid value for `{key}`: {value!r}")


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
    params = dict(entry)
    params.update(hyperparams or {})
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
    policy_kwargs = params.get("policy_kwargs") or {}
    if isinstance(policy_kwargs, str):
        policy_kwargs = literal(policy_kwargs)
    if not isinstance(policy_kwargs, dict):
        raise ValueError(
            f"`policy_kwargs` must be a dict or a 'dict(...)' string, got {policy_kwargs!r}"
        )
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    _schedules(kwargs)

    normalize = params.get("normalize", False)
    normalize_kwargs: dict[str, Any] = {}
    if isinstance(normalize, str):
        normalize_kwargs, normalize = literal(normalize), True
    elif isinstance(normalize, Mapping):
        normalize_kwargs, normalize = dict(normalize), True
    if normalize and "gamma" in params:
        normalize_kwargs["gamma"] = params["gamma"]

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
    levels, truncate, agents = _noise_block(params.get("noise"))
    n_envs = params.get("n_envs", 8)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"`n_envs` must be an integer >= 1, got {n_envs!r}")
    return RunConfig(
        algo=algo,
        env=game,
        n_envs=n_envs,
        n_timesteps=int(float(params.get("n_timesteps", 1_000_000))),
        policy=params.get("policy", "MlpPolicy"),
        algo_kwargs=kwargs,
        env_kwargs=merged_env_kwargs,
        normalize=bool(normalize),
        normalize_kwargs=normalize_kwargs,
        vec_env_wrappers=_dotted_with_kwargs(params.get("vec_env_wrapper"), "vec_env_wrapper"),
        callbacks=_dotted_with_kwargs(params.get("callback"), "callback"),
        noise=levels,
        truncate=truncate,
        noise_agents=agents,
        curriculum=params.get("curriculum"),
        raw={**params, "env_kwargs": merged_env_kwargs} if merged_env_kwargs else dict(params),
    )


def load_config(
    algo: str,
    env: str,
    path: str | Path | None = None,
    *,
    hyperparams: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> RunConfig:
    """The entry for game ``env`` (id or alias) in ``path`` (default ``zoo_configs/<algo>.yml``)."""
    algo_key = str(algo).lower()
    if algo_key not in ALGOS:
        raise ValueError(
            f"unknown algorithm {algo!r}: {suggest(algo_key, ALGOS)}use one of {', '.join(ALGOS)}"
        )
    data = read_yaml(path or default_config_path(algo_key))
    game = get_game(env).id
    entries = {get_game(key).id if _is_game(key) else key: value for key, value in data.items()}
    if game not in entries:
        raise ValueError(
            f"no entry for {game} in {str(path or default_config_path(algo_key))!r}: it has {', '.join(map(str, data))}"
        )
    entry = entries[game]
    if not isinstance(entry, Mapping):
        raise ValueError(
            f"the entry for {game} must be a mapping of hyperparameters, got {entry!r}"
        )
    return build_config(algo_key, game, entry, hyperparams=hyperparams, env_kwargs=env_kwargs)


def _is_game(name: Any) -> bool:
    try:
        get_game(str(name))
    except ValueError:
        return False
    return True
