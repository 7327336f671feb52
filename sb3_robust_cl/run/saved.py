"""A saved run, opened for use: its config rebuilt from the run folder, its model loaded
without unpickling anything (:mod:`sb3_robust_cl.run.models`) unless ``trust_pickle``, and
evaluation envs with its frozen VecNormalize statistics. ``evaluate`` and ``enjoy`` (and a
sweep's final evaluations) open runs through here."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_cl_callbacks.persist import legacy_vecnormalize_path
from sb3_robust_cl.config.zoo import RunConfig, build_config
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.layout import find_run, statistics_path
from sb3_robust_cl.run.models import load_model, load_statistics
from sb3_robust_cl.run.versions import warn_on_drift

__all__ = ["SavedRun", "open_run"]


@dataclass
class SavedRun:
    """A model with the env it plays in: its run's config and statistics."""

    name: str
    model: Any
    config: RunConfig
    zip_path: Path
    run_dir: Path
    stats_path: Path | None
    trust_pickle: bool = False

    def make_env(self, noise: Mapping[str, Any], seed: int, n_envs: int = 1) -> VecEnv:
        """An evaluation env at ``noise`` (kinds left out at 0) with the run's statistics."""
        venv = build_env(self.config, seed=seed, evaluation=True, n_envs=n_envs, noise=noise)
        if isinstance(venv, VecNormalize):
            if self.stats_path is not None:
                load_statistics(venv, self.stats_path, trust_pickle=self.trust_pickle)
            venv.training, venv.norm_reward = False, False
        return venv


def open_run(
    model: str | Path,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    trust_pickle: bool = False,
) -> SavedRun:
    """The run of a run folder or of a model ``.zip`` inside one; ``env_kwargs`` override the
    saved ones (e.g. another ``success_rule``)."""
    zip_path, run_dir, saved = find_run(model)
    algo, env = saved.pop("algo"), saved.pop("env")
    warn_on_drift(run_dir, str(env), "the run")
    config = build_config(algo, env, saved, env_kwargs=dict(env_kwargs or {}))
    stats = statistics_path(zip_path, run_dir, env)
    venv = build_env(config, seed=0, evaluation=True, n_envs=1)  # the spaces it plays in
    try:
        loaded = load_model(config, zip_path, env=venv, trust_pickle=trust_pickle)
    finally:
        venv.close()
    # a sweep's run folder is runs/<run_id>/<algo>/<env>_1: the run id says which it is
    in_sweep = run_dir.parent.parent.parent.name == "runs"
    name = run_dir.parent.parent.name if in_sweep else f"{run_dir.name}/{zip_path.stem}"
    has_stats = stats.is_file() or legacy_vecnormalize_path(stats).is_file()
    return SavedRun(
        name=name,
        model=loaded,
        config=config,
        zip_path=zip_path,
        run_dir=run_dir,
        stats_path=stats if has_stats else None,
        trust_pickle=trust_pickle,
    )
