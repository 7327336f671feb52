"""rl-zoo's hyperparameter search (``train -optimize``), with Optuna, for a game at fixed noise
levels.

Each trial samples PPO's hyperparameters (rl_zoo3's PPO search space, adapted to shared-policy
multi-agent games: ``n_envs`` counted in game copies, the minibatch *count* instead of a batch
size so that every batch divides the rollout, gamma and GAE lambda from short lists), trains
``n_timesteps`` agent-steps, reports the success rate of ``n_evaluations`` intermediate
evaluations to the pruner, and returns the final evaluation's success over game episodes plus
a tie-break of ``1e-6`` x the true return (so equal success prefers the higher return). The
study lives in ``storage`` (e.g. ``sqlite:///study.db``) and resumes from it: trials already
there are kept, ``n_trials`` more are run, with the sampler seeded by ``seed`` plus the number
of trials already stored (a resumed study draws new values, not trial 0's again).

Written to ``output/<study>/``, as rl-zoo's ``-optimize`` does: ``best.yml`` (the game's whole
entry with the best trial's values: its ``n_timesteps`` and curriculum block kept, so
``-conf best.yml`` trains what the entry trained), ``trials.csv`` (every trial: state, value,
success, return, sampled values), ``optimization_history.png`` and, with two or more finished
trials, ``param_importances.png`` (Optuna's matplotlib plots), and each finished trial's model
``trials/trial_<n>.zip`` (with its ``VecNormalize`` statistics beside it).
"""

from __future__ import annotations

import io
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from sb3_cl_callbacks.persist import atomic_write_bytes
from sb3_robust_cl.config.zoo import build_config
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.episodes import evaluate_games
from sb3_robust_cl.run.models import build_model
from sb3_robust_cl.run.results import atomic_write_text

__all__ = ["PRUNERS", "SAMPLERS", "STORAGE_SCHEMES", "optimize", "sample_ppo_params"]

#: the database URL schemes of SQLAlchemy's own dialects that Optuna's RDB storage takes
STORAGE_SCHEMES = ("sqlite", "postgresql", "mysql", "oracle", "mssql")

SAMPLERS = ("tpe", "random")
PRUNERS = ("median", "none")
NET_ARCHS = {"small": [64, 64], "medium": [128, 128], "big": [256, 256]}


def sample_ppo_params(trial: Any) -> dict[str, Any]:
    """Zoo-entry hyperparameters for one trial (rl_zoo3's PPO names and meanings)."""
    n_envs = trial.suggest_categorical("n_envs", [16, 32, 64, 128])
    n_steps = trial.suggest_categorical("n_steps", [32, 64, 128])
    n_minibatches = trial.suggest_categorical("n_minibatches", [1, 2, 4, 8])
    lr = trial.suggest_float("learning_rate", 1e-4, 2e-3, log=True)
    schedule = trial.suggest_categorical("lr_schedule", ["constant", "linear"])
    return {
        "n_envs": n_envs,
        "n_steps": n_steps,
        "n_minibatches": n_minibatches,  # turned into batch_size by the caller
        "n_epochs": trial.suggest_categorical("n_epochs", [4, 5, 10]),
        "learning_rate": f"lin_{lr:.3g}" if schedule == "linear" else float(f"{lr:.3g}"),
        "ent_coef": float(f"{trial.suggest_float('ent_coef', 1e-4, 0.05, log=True):.3g}"),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.97, 0.99]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "policy_kwargs": f"dict(net_arch={NET_ARCHS[trial.suggest_categorical('net_arch', list(NET_ARCHS))]})",
        "normalize": trial.suggest_categorical("normalize", [True, False]),
    }


def _entry_for(base: Mapping[str, Any], sampled: Mapping[str, Any], n_agents: int) -> dict:
    entry = {**base, **{k: v for k, v in sampled.items() if k != "n_minibatches"}}
    rollout = sampled["n_envs"] * n_agents * sampled["n_steps"]
    entry["batch_size"] = rollout // sampled["n_minibatches"]
    return entry


class _Pruning(BaseCallback):
    """Evaluate every ``every`` agent-steps, report to the trial, stop if it is pruned."""

    def __init__(self, trial: Any, eval_env: Any, every: int, episodes: int) -> None:
        super().__init__()
        self.trial, self.eval_env, self.every, self.episodes = trial, eval_env, every, episodes
        self.next = every
        self.pruned = False

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.every
        stats = evaluate_games(
            self.model, self.eval_env, self.episodes, train_env=self.training_env
        )
        self.trial.report(stats.success_rate, self.num_timesteps)
        if self.trial.should_prune():
            self.pruned = True
            return False
        return True


def optimize(
    algo: str,
    game: str,
    base_entry: Mapping[str, Any],
    *,
    n_trials: int,
    n_timesteps: int,
    n_jobs: int = 1,
    sampler: str = "tpe",
    pruner: str = "median",
    storage: str | None = None,
    study_name: str | None = None,
    n_startup_trials: int = 5,
    n_evaluations: int = 4,
    eval_episodes: int = 100,
    seed: int = 0,
    output: str | Path = "logs/optimize",
    verbose: int = 1,
) -> tuple[Any, Path]:
    """Run (or continue) the study; returns it and the path of the best entry's YAML."""
    import optuna

    for name, value, minimum in (
        ("--n-trials", n_trials, 1),
        ("--n-jobs", n_jobs, 1),
        ("--n-startup-trials", n_startup_trials, 0),
        ("--n-evaluations", n_evaluations, 1),
        ("--eval-episodes", eval_episodes, 1),
        ("-n", n_timesteps, 1),
    ):
        if value < minimum:
            raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}: use one of {', '.join(SAMPLERS)}")
    if pruner not in PRUNERS:
        raise ValueError(f"unknown pruner {pruner!r}: use one of {', '.join(PRUNERS)}")
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def make_sampler(sampler_seed: int) -> Any:
        if sampler == "tpe":
            return optuna.samplers.TPESampler(n_startup_trials=n_startup_trials, seed=sampler_seed)
        return optuna.samplers.RandomSampler(seed=sampler_seed)

    pruner_obj = (
        optuna.pruners.MedianPruner(n_startup_trials=n_startup_trials, n_warmup_steps=0)
        if pruner == "median"
        else optuna.pruners.NopPruner()
    )
    name = study_name or f"{game}_{algo}"
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        sampler=make_sampler(seed),
        pruner=pruner_obj,
        direction="maximize",
        load_if_exists=True,
    )
    if study.trials:  # resumed: the same seed must not draw trial 0's values again
        study.sampler = make_sampler(seed + len(study.trials))
    out = Path(output) / name
    base = {k: v for k, v in base_entry.items() if k not in ("curriculum",)}
    n_agents = build_env(build_config(algo, game, base), seed=0, n_envs=1).num_envs
    every = max(n_timesteps // n_evaluations, 1)

    def objective(trial: Any) -> float:
        import torch

        torch.set_num_threads(1)
        entry = _entry_for(base, sample_ppo_params(trial), n_agents)
        entry["n_timesteps"] = n_timesteps
        config = build_config(algo, game, entry)
        env = build_env(config, seed=seed + trial.number)
        eval_env = build_env(
            config, seed=1_000_000 + seed + trial.number, evaluation=True, n_envs=100
        )
        model = build_model(config, env, seed=seed + trial.number)
        pruning = _Pruning(trial, eval_env, every, eval_episodes)
        model.learn(n_timesteps, callback=pruning)
        if pruning.pruned:
            raise optuna.TrialPruned()
        stats = evaluate_games(model, eval_env, eval_episodes, train_env=env)  # syncs statistics
        _save_trial_model(model, env, out / "trials" / f"trial_{trial.number}.zip")
        ret = float(np.nanmean(stats.true_return)) if len(stats.true_return) else 0.0
        trial.set_user_attr("success", stats.success_rate)
        trial.set_user_attr("true_return", ret)
        trial.set_user_attr("entry", entry)
        env.close()
        eval_env.close()
        if verbose:
            print(
                f"trial {trial.number}: success {stats.success_rate:.3f}, true return {ret:.2f}",
                flush=True,
            )
        return stats.success_rate + 1e-6 * (ret if math.isfinite(ret) else -1e6)

    study.optimize(objective, n_trials=n_trials, n_jobs=n_jobs)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise ValueError(f"no trial of study {name!r} finished (all pruned or failed)")
    best = study.best_trial
    # the whole entry with the trial's values: its budget and curriculum block as they were
    entry = {
        **base_entry,
        **{k: v for k, v in best.user_attrs["entry"].items() if k != "n_timesteps"},
    }
    out.mkdir(parents=True, exist_ok=True)
    path = out / "best.yml"
    header = (
        f"# best of {len(complete)} finished trials of study {name!r}: trial {best.number}, "
        f"success {best.user_attrs['success']:.3f}, true return "
        f"{best.user_attrs['true_return']:.2f} after {n_timesteps:,} agent-steps "
        f"(trials train -n; n_timesteps below is the entry's)\n"
    )
    atomic_write_text(path, header + yaml.safe_dump({game: entry}, sort_keys=False))
    _write_trials_report(study, out)
    if verbose:
        print(path.read_text(), end="")
        print(f"written: {path}, {out / 'trials.csv'} and the plots beside them")
    return study, path


def _save_trial_model(model: Any, env: Any, path: Path) -> None:
    """A finished trial's model (and its ``VecNormalize`` statistics), written atomically."""
    from sb3_cl_callbacks import vecnormalize_path
    from sb3_cl_callbacks.persist import save_model, save_vecnormalize

    path.parent.mkdir(parents=True, exist_ok=True)
    save_model(model, path)
    if isinstance(env, VecNormalize):
        save_vecnormalize(env, vecnormalize_path(path))


def _write_trials_report(study: Any, out: Path) -> None:
    """``trials.csv`` and Optuna's optimisation-history and importance plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna

    frame = study.trials_dataframe(attrs=("number", "state", "value", "duration", "params"))
    for key in ("success", "true_return"):
        frame[key] = [t.user_attrs.get(key) for t in study.trials]
    atomic_write_text(out / "trials.csv", frame.to_csv(index=False))
    plots = {"optimization_history.png": optuna.visualization.matplotlib.plot_optimization_history}
    finished = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if len(finished) >= 2:
        plots["param_importances.png"] = optuna.visualization.matplotlib.plot_param_importances
    for filename, plot in plots.items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                axes = plot(study)
        except (ValueError, RuntimeError) as error:  # e.g. every value equal: no importances
            print(f"note: {filename} not drawn: {error}")
            continue
        figure = axes.figure
        figure.set_size_inches(8, 5)
        figure.tight_layout()
        image = io.BytesIO()
        figure.savefig(image, dpi=100, format="png")
        plt.close(figure)
        atomic_write_bytes(out / filename, image.getvalue())
