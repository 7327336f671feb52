"""``sb3-robust-cl train``: one run from a zoo entry, in rl-zoo's layout.

Reads top to bottom like the experiment it runs: resolve the config, make the run folder,
build the training and evaluation envs, build the model, attach callbacks, learn, save.

Run folder ``<log_folder>/<algo>/<env>_<N>/``::

    <env>.zip                final (or interrupted) model
    best_model.zip           best evaluation success (not under a curriculum), with
                             best_model_vecnormalize.pkl when ``normalize`` is on
    evaluations.npz/.csv     evaluation history (EvalCallback's npz layout, plus successes)
    <env>/config.yml         the entry as used (hyperparameters after overrides)
    <env>/args.yml           the command's arguments
    <env>/vecnormalize.pkl   VecNormalize statistics, when ``normalize`` is on
    command.txt              the command line
    curriculum/              checkpoints per mastered level set (each with its
                             <name>_vecnormalize.pkl when ``normalize`` is on), latest_model.zip
                             and curriculum_state.json
"""

from __future__ import annotations

import os
import re
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_cl_callbacks import LookaheadCurriculumCallback, vecnormalize_path
from sb3_robust_cl.config import RunConfig, suggest
from sb3_robust_cl.envs import make_vec_env
from sb3_robust_cl.evaluate import evaluate_games
from sb3_robust_cl.metrics import GameEvalCallback, NoiseLoggerCallback, RunInfoCallback

__all__ = ["CURRICULUM_STEPS", "TrainResult", "build_env", "next_run_dir", "train"]

#: Default curriculum steps per kind *(code)*: 1.0 for reward, 0.05 for obs, 0.1 for action.
CURRICULUM_STEPS = {"reward": 1.0, "obs": 0.05, "action": 0.1}
CURRICULUM_KEYS = (
    "kinds",
    "threshold",
    "skip_ahead",
    "eval_freq",
    "n_eval_episodes",
    "probe_episodes",
    "patience",
    "stage0_patience",
    "confirm_episodes",
    "train_on",
    "video_steps",
    "deterministic",
)


@dataclass
class TrainResult:
    """Where a run went and what it reached."""

    run_dir: Path
    model_path: Path
    model: BaseAlgorithm
    interrupted: bool = False
    mastered: dict[str, float | None] | None = None
    mastered_model_path: Path | None = None  # the checkpoint that mastered the final levels
    final_eval: dict[str, Any] = field(default_factory=dict)
    tensorboard_dir: Path | None = None


def next_run_dir(log_folder: str | Path, algo: str, env: str) -> Path:
    """``log_folder/algo/env_N`` with N one more than the highest existing (rl-zoo's rule)."""
    root = Path(log_folder) / algo
    pattern = re.compile(rf"^{re.escape(env)}_(\d+)$")
    ids = [int(m.group(1)) for p in root.glob(f"{env}_*") if (m := pattern.match(p.name))]
    return root / f"{env}_{max(ids, default=0) + 1}"


def build_env(
    config: RunConfig,
    *,
    seed: int | None,
    evaluation: bool = False,
    n_envs: int | None = None,
    noise: Mapping[str, float] | None = None,
) -> VecEnv:
    """The training env of ``config`` (or its evaluation twin: no reward noise, no
    reward normalisation, frozen VecNormalize statistics)."""
    levels = dict(config.noise if noise is None else noise)
    if evaluation:
        # the same chain as training (SB3's sync_envs_normalization walks both in step),
        # with the reward wrapper held at 0: reward noise plays no part at evaluation
        levels["reward"] = 0.0
    venv = make_vec_env(
        config.env,
        n_envs or config.n_envs,
        seed=seed,
        noise=levels,
        noise_agents=config.noise_agents,
        truncate=config.truncate,
        **config.env_kwargs,
    )
    for wrapper_class, kwargs in config.vec_env_wrappers:
        venv = wrapper_class(venv, **kwargs)
    if config.normalize:
        kwargs = dict(config.normalize_kwargs)
        if evaluation:
            kwargs.update(training=False, norm_reward=False)
        venv = VecNormalize(venv, **kwargs)
    return venv


def curriculum_settings(
    config: RunConfig, kinds: Sequence[str] | None, skip_ahead: bool | None
) -> dict[str, Any] | None:
    """The entry's curriculum settings for ``kinds`` (CLI ``--curriculum``), or None without
    kinds: the YAML block only supplies settings, so a baseline run never runs a curriculum."""
    block = dict(config.curriculum or {})
    for key in block:
        if key not in CURRICULUM_KEYS:
            raise ValueError(
                f"unknown key {key!r} in `curriculum`: {suggest(key, CURRICULUM_KEYS)}"
                f"use {', '.join(CURRICULUM_KEYS)}"
            )
    if not kinds:
        return None
    spec = dict(block.get("kinds") or {})
    chosen = list(kinds)
    for kind in chosen:
        if kind not in CURRICULUM_STEPS:
            raise ValueError(f"unknown curriculum kind {kind!r}: use {', '.join(CURRICULUM_STEPS)}")
    block["kinds"] = {k: dict(spec.get(k) or {"step": CURRICULUM_STEPS[k]}) for k in chosen}
    if skip_ahead is not None:
        block["skip_ahead"] = skip_ahead
    return block


def _dump_yaml(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


def train(
    config: RunConfig,
    *,
    log_folder: str | Path = "logs",
    tensorboard_log: str | Path | None = None,
    seed: int | None = None,
    eval_freq: int = 25_000,
    eval_episodes: int = 100,
    final_eval_episodes: int = 0,
    progress: bool = False,
    curriculum_kinds: Sequence[str] | None = None,
    skip_ahead: bool | None = None,
    resume: str | Path | None = None,
    init_model: str | Path | None = None,
    args: Mapping[str, Any] | None = None,
    verbose: int = 1,
) -> TrainResult:
    """Train ``config.algo`` on ``config.env``; see the module doc for what is written where.

    :param eval_freq: agent-steps between evaluations (divided by the sub-env count, as rl-zoo
        does); 0 or less turns evaluation off.
    :param final_eval_episodes: game episodes of a last evaluation after training (0: none).
    :param curriculum_kinds: run the lookahead curriculum over these kinds.
    :param resume: a run folder to continue (same folder, same curriculum state).
    :param init_model: a model zip of this project's own (e.g. a shared noise-free model) whose
        weights the new model starts from, with the VecNormalize statistics saved beside it;
        the optimiser, schedules and budget are this run's own.
    """
    import torch

    torch.set_num_threads(1)  # measured no slower here, and leaves the other core free
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**31))
    run_dir = Path(resume) if resume else next_run_dir(log_folder, config.algo, config.env)
    params_dir = run_dir / config.env
    model_path = run_dir / f"{config.env}.zip"
    run_dir.mkdir(parents=True, exist_ok=True)
    curriculum = curriculum_settings(config, curriculum_kinds, skip_ahead)
    if not resume:
        _dump_yaml(
            params_dir / "config.yml",
            _plain({"algo": config.algo, "env": config.env, **config.raw}),
        )
        _dump_yaml(params_dir / "args.yml", _plain({**(args or {}), "seed": seed}))
        (run_dir / "command.txt").write_text(" ".join(shlex.quote(a) for a in sys.argv) + "\n")

    env = build_env(config, seed=seed)
    eval_env = build_env(config, seed=seed + 10_000, evaluation=True)
    algo_class = config.algo_class
    tb_dir = Path(tensorboard_log) / config.env if tensorboard_log else None
    if resume:
        model, env = _load_for_resume(run_dir, config, env, algo_class)
        model.tensorboard_log = str(tb_dir) if tb_dir else None
        env.seed(seed + model.num_timesteps)  # fresh streams, not a replay of the run's start
        eval_env.seed(seed + 10_000 + model.num_timesteps)
    else:
        model = algo_class(
            config.policy,
            env,
            seed=seed,
            verbose=0,
            device="cpu",
            tensorboard_log=str(tb_dir) if tb_dir else None,
            **config.algo_kwargs,
        )
        if init_model is not None:
            _start_from(model, env, Path(init_model), config.env)

    n_sub_envs = env.num_envs
    callbacks: list[BaseCallback] = [NoiseLoggerCallback()]
    if tb_dir is not None:
        callbacks.append(
            RunInfoCallback(_plain({"algo": config.algo, "env": config.env, **config.raw}))
        )
    evaluator = None
    if eval_freq > 0:
        evaluator = GameEvalCallback(
            eval_env,
            eval_freq=max(eval_freq // n_sub_envs, 1),
            n_eval_episodes=eval_episodes,
            log_path=run_dir,
            save_best=curriculum is None,
            verbose=verbose,
        )
        callbacks.append(evaluator)
    curriculum_callback = None
    if curriculum is not None:
        curriculum_callback = LookaheadCurriculumCallback(
            eval_env,
            curriculum["kinds"],
            threshold=float(curriculum.get("threshold", 0.9)),
            eval_freq=max(int(curriculum.get("eval_freq", eval_freq or 25_000)) // n_sub_envs, 1),
            n_eval_episodes=int(curriculum.get("n_eval_episodes", eval_episodes)),
            skip_ahead=bool(curriculum.get("skip_ahead", False)),
            probe_episodes=int(curriculum.get("probe_episodes", eval_episodes)),
            patience=int(curriculum.get("patience", 10)),
            stage0_patience=(
                None
                if curriculum.get("stage0_patience") is None
                else int(curriculum["stage0_patience"])
            ),
            confirm_episodes=(
                None
                if curriculum.get("confirm_episodes") is None
                else int(curriculum["confirm_episodes"])
            ),
            train_on=bool(curriculum.get("train_on", False)),
            video_steps=int(curriculum.get("video_steps", 0)),
            deterministic=bool(curriculum.get("deterministic", True)),
            save_path=run_dir / "curriculum",
            evaluate_fn=lambda m, venv, n, det: (
                evaluate_games(m, venv, n, deterministic=det, train_env=m.get_env()).success_rate
            ),
            resume=bool(resume),
            verbose=verbose,
        )
        callbacks.append(curriculum_callback)
    callbacks.extend(cls(**kwargs) for cls, kwargs in config.callbacks)

    remaining = config.n_timesteps - (model.num_timesteps if resume else 0)
    interrupted = False
    try:
        model.learn(
            max(remaining, 0),
            callback=callbacks,
            progress_bar=progress,
            tb_log_name=config.algo.upper(),
            reset_num_timesteps=not resume,
        )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        model.save(model_path)
        if isinstance(model.get_env(), VecNormalize):
            model.get_env().save(str(params_dir / "vecnormalize.pkl"))
    result = TrainResult(
        run_dir,
        model_path,
        model,
        interrupted=interrupted,
        tensorboard_dir=tb_dir,
        mastered=curriculum_callback.mastered if curriculum_callback else None,
    )
    if curriculum_callback is not None and curriculum_callback.last_model_path:
        result.mastered_model_path = Path(curriculum_callback.last_model_path)
    if final_eval_episodes > 0 and not interrupted:
        result.final_eval = evaluate_games(
            model, eval_env, final_eval_episodes, train_env=model.get_env()
        ).summary()
    env.close()
    eval_env.close()
    return result


def vecnormalize_stats_path(model_path: Path, run_dir: Path, env_id: str) -> Path:
    """The VecNormalize statistics that go with ``model_path``: a curriculum checkpoint's own
    (saved beside it), else the run's ``<env>/vecnormalize.pkl``."""
    own = vecnormalize_path(model_path)
    return own if own.exists() else run_dir / env_id / "vecnormalize.pkl"


def _start_from(model: BaseAlgorithm, env: VecEnv, init_model: Path, env_id: str) -> None:
    """Put ``init_model``'s weights in ``model`` and its VecNormalize statistics in ``env``."""
    if not init_model.is_file():
        raise ValueError(f"no model to start from at {str(init_model)!r}")
    model.set_parameters(str(init_model), exact_match=True, device="cpu")
    if isinstance(env, VecNormalize):
        stats = vecnormalize_stats_path(init_model, init_model.parent, env_id)
        if not stats.is_file():
            raise ValueError(
                f"{str(init_model)!r} has no VecNormalize statistics beside it ({stats.name}); "
                "a normalised run cannot start from it"
            )
        saved = VecNormalize.load(str(stats), env.venv)
        env.obs_rms, env.ret_rms = saved.obs_rms, saved.ret_rms


def _load_for_resume(
    run_dir: Path, config: RunConfig, env: VecEnv, algo_class: type
) -> tuple[Any, VecEnv]:
    """The newest model of an interrupted run: the one saved on Ctrl-C, or the curriculum's
    latest checkpoint when the process was killed."""
    candidates = [run_dir / f"{config.env}.zip", run_dir / "curriculum" / "latest_model.zip"]
    existing = [p for p in candidates if p.exists()]
    if not existing:
        raise ValueError(
            f"nothing to resume in {str(run_dir)!r}: no {candidates[0].name} or curriculum/latest_model.zip"
        )
    newest = max(existing, key=os.path.getmtime)
    stats = vecnormalize_stats_path(newest, run_dir, config.env)
    if config.normalize and stats.exists():
        env = VecNormalize.load(str(stats), env.venv if isinstance(env, VecNormalize) else env)
    model = algo_class.load(newest, env=env, device="cpu")
    return model, env
