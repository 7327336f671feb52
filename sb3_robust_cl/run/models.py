"""Build the model of a run, and load saved models and statistics without running their code.

Stable-Baselines3's ``BaseAlgorithm.load`` unpickles (with cloudpickle) every field of a zip's
``data`` marked ``:serialized:``: spaces, schedules, the policy class, buffers, ... and
``VecNormalize.load`` unpickles a whole wrapper. A crafted file runs any code it likes. Here a
run's own models are loaded like this instead:

- every serialized field is passed to SB3 as a ``custom_objects`` entry, rebuilt from the
  run's ``config.yml`` (the value a model built from that config has), so nothing in
  ``data`` is unpickled;
- every ``.pth`` member (the weights) is read with ``torch.load(weights_only=True)`` first;
- ``VecNormalize`` statistics come from ``.npz`` files of plain arrays (``allow_pickle=False``).

A zip with a serialized field that the run's config does not rebuild (a model from elsewhere)
is refused with one line naming ``--trust-pickle``; with it, the file is loaded the SB3 way.
``docs/config.md`` ("Loading models safely") says what that means for you.
"""

from __future__ import annotations

import copy
import json
import sys
import warnings
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_cl_callbacks.persist import (
    check_weights_only,
    legacy_vecnormalize_path,
    load_vecnormalize,
    read_zip_data,
)
from sb3_robust_cl.config.checks import MAX_BUFFER, MAX_SUB_ENVS
from sb3_robust_cl.config.zoo import RunConfig
from sb3_robust_cl.fast_update import speed_up
from sb3_robust_cl.policies import CentralCriticPolicy, central_critic_kwargs

__all__ = [
    "TRUST_PICKLE",
    "build_model",
    "load_model",
    "load_statistics",
    "saved_timesteps",
    "serialized_fields",
]

#: The flag that lets a command unpickle what it loads.
TRUST_PICKLE = "--trust-pickle"
_SPACES = ("observation_space", "action_space")


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def build_model(
    config: RunConfig,
    env: VecEnv | None,
    *,
    seed: int | None = None,
    tensorboard_log: str | None = None,
    quiet: bool = False,
    fast_update: bool = True,
) -> BaseAlgorithm:
    """``config.algo``'s model on ``env`` from the entry's hyperparameters; an error of SB3's
    constructor (an ``assert`` on ``batch_size``, a bad ``policy_kwargs``, ...) becomes one
    ``ValueError`` line naming the algorithm and game.

    :param quiet: hide SB3's warnings (e.g. a batch size that does not divide this env's rollout).
    :param fast_update: fuse the policy's Linear+Tanh pairs (:func:`~sb3_robust_cl.fast_update.
        speed_up`: the same function and parameters, a faster update).
    """
    policy: Any = config.policy
    kwargs = dict(config.algo_kwargs)
    if config.critic == "central":  # the actor on the agent's own columns, the critic on all
        policy = CentralCriticPolicy
        kwargs["policy_kwargs"] = central_critic_kwargs(env, **kwargs.get("policy_kwargs", {}))
    try:
        with warnings.catch_warnings():
            if quiet:
                warnings.simplefilter("ignore")
            model = config.algo_class(
                policy,
                env,
                seed=seed,
                verbose=0,
                device="cpu",
                tensorboard_log=tensorboard_log,
                **kwargs,
            )
    except (AssertionError, ValueError, TypeError, KeyError, RuntimeError) as error:
        raise ValueError(
            f"{config.algo} cannot be built from the entry for {config.env}: "
            f"{type(error).__name__}: {_first_line(error)}"
        ) from None
    if fast_update:
        speed_up(model)
    return model


def serialized_fields(data: dict[str, Any]) -> list[str]:
    """The fields of an SB3 zip's ``data`` that SB3 would unpickle."""
    return [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]


def saved_timesteps(path: str | Path) -> int:
    """``num_timesteps`` of a saved model, read from its JSON (nothing unpickled)."""
    value = read_zip_data(path).get("num_timesteps", 0)
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else 0


def _check_space(path: Path, key: str, saved: dict[str, Any], space: Any) -> None:
    """Compare the readable parts SB3 keeps beside a serialized space with ``space``."""
    checks = [(":type:", str(type(space))), ("_shape", str(list(space.shape or ())))]
    if hasattr(space, "n"):
        checks.append(("n", str(space.n)))
    for field, rebuilt in checks:
        if field in saved and str(saved[field]) != rebuilt:
            raise ValueError(
                f"{path.name} was trained with {key} {field.strip(':_')} {saved[field]}, but the "
                f"run's config builds {rebuilt}: evaluate it with the env_kwargs it was trained with"
            )


#: plain fields of a zip that size what loading allocates; they must be the config's own
_SIZES = ("n_steps", "batch_size", "buffer_size")


def _check_sizes(path: Path, data: dict[str, Any], own: dict[str, Any]) -> None:
    """The zip's JSON sizes the buffers SB3 allocates on load (``n_steps x n_envs``): a file
    edited to ``n_steps: 1e11`` would ask for terabytes, so each size must be the run config's
    and the buffer within :data:`MAX_BUFFER`."""
    for key in _SIZES:
        if key in data and key in own and data[key] != own[key]:
            raise ValueError(
                f"{path.name}: {key} {data[key]!r} differs from the run's config "
                f"({own[key]!r}): the file was edited, or is another run's"
            )
    saved_kwargs, own_kwargs = data.get("policy_kwargs"), own.get("policy_kwargs")
    if isinstance(saved_kwargs, dict) and ":serialized:" not in saved_kwargs:
        try:
            same = json.loads(json.dumps(own_kwargs)) == saved_kwargs
        except TypeError:  # the config's holds classes: the zip's would be serialized
            same = False
        if not same:
            raise ValueError(
                f"{path.name} was trained with policy_kwargs {saved_kwargs}, but the run's "
                f"config builds {own_kwargs}: the config was edited, or the zip is another run's"
            )
    n_envs, n_steps = data.get("n_envs", 1), data.get("n_steps", 1)
    if not all(
        isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (n_envs, n_steps)
    ):
        raise ValueError(
            f"{path.name}: n_envs {n_envs!r} and n_steps {n_steps!r} must be integers >= 1"
        )
    if n_envs * n_steps > MAX_BUFFER or n_envs > MAX_SUB_ENVS:
        raise ValueError(
            f"{path.name}: n_envs {n_envs} x n_steps {n_steps} is more than {MAX_BUFFER} "
            "samples: refused (the file asks for a buffer no run of this project has)"
        )


def _rebuilt_objects(
    config: RunConfig, env: VecEnv, path: Path, data: dict[str, Any]
) -> dict[str, Any]:
    import torch

    fields = serialized_fields(data)
    with torch.random.fork_rng(devices=[]):  # building it leaves the caller's random streams be
        fresh = build_model(config, env, quiet=True, fast_update=False)
    own = vars(fresh)
    unknown = [k for k in fields if k not in own]
    if unknown:
        raise ValueError(
            f"{path.name}: field(s) {', '.join(unknown)} can only be read by unpickling, which can "
            f"run any code, and this run's {config.algo} config does not rebuild them; pass "
            f"{TRUST_PICKLE} to load it anyway, only if you trust where the file came from"
        )
    for key in _SPACES:
        if key in fields:
            _check_space(path, key, data[key], own[key])
    _check_sizes(path, data, own)
    return {k: copy.copy(own[k]) if isinstance(own[k], dict) else own[k] for k in fields}


def load_model(
    config: RunConfig,
    path: str | Path,
    *,
    env: VecEnv,
    attach: bool = False,
    trust_pickle: bool = False,
) -> BaseAlgorithm:
    """Load the model zip ``path`` of the run whose config is ``config``, running no code.

    :param env: an env built from ``config`` (its spaces rebuild the model's); with
        ``attach`` the model is loaded onto it (to train on), else for prediction only.
    :param trust_pickle: load the SB3 way (unpickling ``data``); only for trusted files.
    :raises ValueError: one line, for an unreadable file, weights that are not only weights, a
        field only unpickling could read, or a model that does not fit the config.
    """
    path = Path(path)
    data = read_zip_data(path)
    if not trust_pickle:
        check_weights_only(path)
        custom = _rebuilt_objects(config, env, path, data)
    else:
        custom = None
        fields = serialized_fields(data)
        print(
            f"note: {TRUST_PICKLE}: unpickling {path.name} ({len(fields)} pickled field(s): "
            f"{', '.join(fields) or 'none'}) as SB3 does; this runs any code the file holds",
            file=sys.stderr,
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = config.algo_class.load(
                path, env=env if attach else None, device="cpu", custom_objects=custom
            )
    except (AssertionError, ValueError, TypeError, KeyError, RuntimeError) as error:
        raise ValueError(
            f"{path.name} does not load with its run's {config.algo} config: "
            f"{type(error).__name__}: {_first_line(error)}"
        ) from None
    speed_up(model)
    return model


def load_statistics(norm: VecNormalize, path: Path, *, trust_pickle: bool = False) -> bool:
    """Put the statistics of ``path`` (``.npz``) into ``norm``; the pickled ``.pkl`` of older
    versions is read only with ``trust_pickle``. Returns whether there were any."""
    if path.is_file():
        load_vecnormalize(path, norm)
        return True
    legacy = legacy_vecnormalize_path(path)
    if not legacy.is_file():
        return False
    if not trust_pickle:
        raise ValueError(
            f"{str(legacy)!r} holds VecNormalize statistics as a pickle (an older version wrote "
            f"it), and unpickling can run code; pass {TRUST_PICKLE} to read it if you trust it"
        )
    print(f"note: {TRUST_PICKLE}: unpickling the statistics {legacy.name}", file=sys.stderr)
    saved = VecNormalize.load(str(legacy), norm.venv)
    norm.obs_rms, norm.ret_rms = saved.obs_rms, saved.ret_rms
    return True
