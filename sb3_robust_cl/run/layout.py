"""A run's folder: where each file of a run lives and what it is called (rl-zoo's layout,
plus the curriculum's folder). Every command finds a run's files through here.

::

    <log_folder>/<algo>/<env>_<N>/
        <env>.zip                the final (or latest saved) model
        best_model.zip           the best evaluation's model (``best_model_vecnormalize.npz``)
        rl_model_<steps>_steps.zip  numbered checkpoints of ``train --save-freq`` (rl-zoo's
                                 names, each with ``_vecnormalize.npz`` when normalising)
        evaluations.npz/.csv     evaluation history (EvalCallback's npz layout, plus successes)
        monitor.csv              training episodes, as SB3's Monitor writes them (train: unless --no-monitor-csv)
        <env>/config.yml         the entry as used (hyperparameters after overrides)
        <env>/args.yml           the command's arguments
        <env>/vecnormalize.npz   VecNormalize statistics of <env>.zip, with ``normalize``
        command.txt              the command line
        curriculum/              mastered_<levels>.zip (+ ``_vecnormalize.npz``),
                                 latest_model.zip, curriculum_state.json
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.persist import legacy_vecnormalize_path, vecnormalize_path
from sb3_robust_cl.config.yaml_files import load_yaml_file

__all__ = [
    "ARGS_FILE",
    "COMMAND_FILE",
    "CONFIG_FILE",
    "BEST_MODEL_FILE",
    "CHECKPOINT_PREFIX",
    "CURRICULUM_DIR",
    "MONITOR_FILE",
    "STATISTICS_FILE",
    "checkpoint_name",
    "checkpoints",
    "find_run",
    "next_run_dir",
    "select_model",
    "statistics_path",
]

CONFIG_FILE = "config.yml"
ARGS_FILE = "args.yml"
STATISTICS_FILE = "vecnormalize.npz"
COMMAND_FILE = "command.txt"
CURRICULUM_DIR = "curriculum"
BEST_MODEL_FILE = "best_model.zip"
#: the training episodes, as SB3's ``Monitor`` writes them (rl-zoo's ``plot_train`` reads it)
MONITOR_FILE = "monitor.csv"
#: SB3's ``CheckpointCallback`` naming, which rl-zoo's ``--save-freq`` uses
CHECKPOINT_PREFIX = "rl_model"
_CHECKPOINT = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def checkpoint_name(num_timesteps: int) -> str:
    """``rl_model_<steps>_steps.zip``: the numbered checkpoint at ``num_timesteps``."""
    return f"{CHECKPOINT_PREFIX}_{int(num_timesteps)}_steps.zip"


def checkpoints(run_dir: str | Path) -> dict[int, Path]:
    """The numbered checkpoints of a run folder, by their agent-steps, in order."""
    found = {}
    for path in Path(run_dir).glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        if (match := _CHECKPOINT.match(path.name)) and path.is_file():
            found[int(match.group(1))] = path
    return dict(sorted(found.items()))


def next_run_dir(log_folder: str | Path, algo: str, env: str) -> Path:
    """``log_folder/algo/env_N`` with N one more than the highest existing (rl-zoo's rule)."""
    root = Path(log_folder) / algo
    pattern = re.compile(rf"^{re.escape(env)}_(\d+)$")
    ids = [int(m.group(1)) for p in root.glob(f"{env}_*") if (m := pattern.match(p.name))]
    return root / f"{env}_{max(ids, default=0) + 1}"


def find_run(model: str | Path) -> tuple[Path, Path, dict[str, Any]]:
    """``(model_zip, run_dir, saved_config)`` for a model ``.zip`` or a run folder."""
    path = Path(model)
    if path.is_dir():
        run_dir = path
        configs = list(run_dir.glob(f"*/{CONFIG_FILE}"))
        if len(configs) != 1:
            raise ValueError(
                f"{str(path)!r} is not a run folder: expected one <env>/config.yml inside"
            )
        zip_path = run_dir / f"{configs[0].parent.name}.zip"
    elif path.suffix == ".zip" and path.is_file():
        zip_path = path
        run_dir = path.parent
        configs = list(run_dir.glob(f"*/{CONFIG_FILE}"))
        if len(configs) != 1 and run_dir.name == CURRICULUM_DIR:  # a curriculum checkpoint
            run_dir = run_dir.parent
            configs = list(run_dir.glob(f"*/{CONFIG_FILE}"))
        if len(configs) != 1:
            raise ValueError(
                f"no <env>/config.yml beside {str(path)!r}: evaluate a model inside its run folder"
            )
    else:
        raise ValueError(f"model {str(path)!r} not found: pass a saved .zip or a run folder")
    if not zip_path.is_file():
        raise ValueError(f"no model {zip_path.name} in {str(run_dir)!r}")
    if not configs[0].is_file():
        raise ValueError(f"{str(configs[0])!r} is not a file: not a run's config")
    saved = load_yaml_file(configs[0], "run config") or {}
    if not isinstance(saved, dict) or "algo" not in saved or "env" not in saved:
        raise ValueError(f"{str(configs[0])!r} is not a run's config (no algo and env in it)")
    return zip_path, run_dir, saved


def statistics_path(model_path: Path, run_dir: Path, env_id: str) -> Path:
    """The VecNormalize statistics that go with ``model_path``: a checkpoint's own (saved
    beside it, ``<name>_vecnormalize.npz``), else the run's ``<env>/vecnormalize.npz``. Either
    may exist only as the ``.pkl`` of older versions (see :func:`load_statistics`)."""
    own = vecnormalize_path(model_path)
    if own.exists() or legacy_vecnormalize_path(own).exists():
        return own
    return run_dir / env_id / STATISTICS_FILE


def select_model(
    model: str | Path,
    *,
    load_best: bool = False,
    load_checkpoint: int | None = None,
    load_last_checkpoint: bool = False,
) -> Path:
    """rl-zoo's choice of a run's model (``enjoy --load-best / --load-checkpoint N /
    --load-last-checkpoint``): ``best_model.zip``, ``rl_model_<N>_steps.zip`` or the newest
    numbered checkpoint of the run folder ``model``; without a choice, ``model`` itself.

    :raises ValueError: a choice for a ``.zip`` (it names its model already), or the chosen
        file is not in the folder (the message lists the checkpoints there are).
    """
    path = Path(model)
    flag = (
        "--load-best"
        if load_best
        else f"--load-checkpoint {load_checkpoint}"
        if load_checkpoint is not None
        else "--load-last-checkpoint"
        if load_last_checkpoint
        else None
    )
    if flag is None:
        return path
    if not path.is_dir():
        what = "is a file" if path.exists() else "not found"
        raise ValueError(f"{flag} picks a model of a run folder, and {str(path)!r} {what}")
    saved = checkpoints(path)
    there = (
        f"its checkpoints: {', '.join(map(str, saved))} agent-steps"
        if saved
        else "it has no numbered checkpoints (train with --save-freq N to keep them)"
    )
    if load_best:
        chosen = path / BEST_MODEL_FILE
        if not chosen.is_file():
            raise ValueError(
                f"--load-best: no {BEST_MODEL_FILE} in {str(path)!r} (evaluations write it; a "
                "curriculum run or --eval-freq -1 writes none)"
            )
        return chosen
    if load_checkpoint is not None:
        if load_checkpoint not in saved:
            raise ValueError(
                f"--load-checkpoint {load_checkpoint}: no {checkpoint_name(load_checkpoint)} in "
                f"{str(path)!r}; {there}"
            )
        return saved[load_checkpoint]
    if not saved:
        raise ValueError(f"--load-last-checkpoint: {str(path)!r}: {there}")
    return saved[max(saved)]
