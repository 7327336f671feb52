"""One run of a sweep, as a Ray worker (or the driver's own process) executes it: its config
from the sweep's overrides, training from the seed's shared model, the final evaluations at
the sweep's levels, and the row the results store keeps.

Every method returns the model its ``selection`` names (``final``: the model when the budget
is spent). A curriculum's last confirmed model (the one that last held its levels) is also
evaluated at the same levels, once, under the role ``mastered_confirmed_model``, so the
report can state what selecting it would change. Each final evaluation records the run's own
success rule (``success_mean``) and both the any-step and held rules from the same episodes.

On a cluster ``root`` is the worker's own scratch folder (``sb3_robust_cl.run.sweep_driver``
ships it to the driver); a run then continues from a save shipped back earlier
(``resume_files``: the run folder's files, ``train --resume`` semantics) when its last worker
was lost.
"""

from __future__ import annotations

import json
import math
import shutil
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sb3_cl_callbacks import LATEST_MODEL_FILE, STATE_FILE
from sb3_robust_cl.config.sweep_file import RunSpec
from sb3_robust_cl.config.zoo import merge_overrides
from sb3_robust_cl.noise.levels import format_level
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable
from sb3_robust_cl.run.layout import CURRICULUM_DIR
from sb3_robust_cl.run.results import ResultsStore, atomic_write_text
from sb3_robust_cl.run.shipping import relocate, unpack_folder
from sb3_robust_cl.run.versions import current_versions

__all__ = [
    "CONFIRMED_ROLE",
    "FINAL_EVAL_SEED",
    "GRID_DIR",
    "GRID_METHODS",
    "GRID_ROLE",
    "base_row",
    "build_run_config",
    "execute_run",
    "grid_episodes",
    "one_line",
    "row_evaluations",
]


#: Final evaluations are seeded ``FINAL_EVAL_SEED + seed``: disjoint from every training seed
#: (``seed``) and curriculum-evaluation seed (``seed + 10_000``) of a sweep's runs.
FINAL_EVAL_SEED = 1_000_000
#: Role of a curriculum's evaluation of its last confirmed model at its mastered levels (its
#: returned model is the final one; this one is there to measure the effect of selection).
CONFIRMED_ROLE = "mastered_confirmed_model"
#: Methods whose final model is also evaluated on a grid of levels (``eval_levels``), in
#: the run folder's ``GRID_DIR``, under the role ``GRID_ROLE``.
GRID_METHODS = ("curriculum", "randomisation")
GRID_DIR = "eval_grid"
GRID_ROLE = "grid"
#: What a row keeps of each evaluation, besides its levels and role.
EVALUATION_KEYS = (
    "success_mean",
    "success_std",
    "success_any_mean",
    "success_any_std",
    "success_held_mean",
    "success_held_std",
    "return_mean",
    "episodes",
)


# --------------------------------------------------------------------------- one run
def build_run_config(run: RunSpec) -> Any:
    """The :class:`~sb3_robust_cl.config.zoo.RunConfig` of ``run``: its zoo entry (read once),
    the sweep's overrides, the budget, and the fixed noise levels or the curriculum block.

    The overrides go in as hyperparameters (not ``env_kwargs=``), so the run folder's
    ``config.yml`` holds them and ``evaluate`` rebuilds the same env from it.
    """
    from sb3_robust_cl.config.zoo import build_config, read_entry

    entry = read_entry(run.algo, run.game, run.conf_file)
    hyper = dict(run.hyperparams)
    hyper["n_timesteps"] = run.budget
    hyper["env_kwargs"] = dict(run.env_kwargs)
    noise = {}
    for kind in NOISE_KINDS:
        level = run.levels.get(kind, 0.0)
        noise[kind] = [float(x) for x in level] if isinstance(level, list) else float(level)
    hyper["noise"] = noise
    if run.method == "curriculum":
        block = dict(run.curriculum or {})
        merged = merge_overrides(
            {"curriculum": dict(entry.get("curriculum") or {})},
            {"curriculum": {**block, "threshold": run.threshold}},
        )["curriculum"]
        merged["kinds"] = {k: merged["kinds"][k] for k in block["kinds"]}  # this run's kinds
        if run.skip_ahead is not None:
            merged["skip_ahead"] = run.skip_ahead
        # `selection: final`: training on ends with the model as trained, as every method's does
        merged["restore_at_end"] = run.selection != "final"
        eval_freq = int(merged.get("eval_freq", 25_000))
        for budget_key, patience_key in (
            ("level_budget", "patience"),
            ("stage0_budget", "stage0_patience"),
        ):
            steps = merged.pop(budget_key, None)
            if steps is not None:
                merged[patience_key] = max(1, math.ceil(steps / eval_freq))
        hyper["curriculum"] = merged
    return build_config(run.algo, run.game, merge_overrides(entry, hyper))


def _evaluations(
    model: Path,
    levels: Mapping[str, Sequence[float]],
    episodes: int,
    output: Path,
    role: str,
    seed: int,
) -> list[dict[str, Any]]:
    from sb3_robust_cl.run.evaluation import evaluate_run

    rows = evaluate_run(
        model,
        levels,
        n_episodes=episodes,
        seed=FINAL_EVAL_SEED + seed,
        n_envs=min(200, episodes),
        output=output,
        print_table=False,
    )
    return row_evaluations(rows, role)


def grid_episodes(run: RunSpec) -> int:
    """Episodes per level of ``run``'s evaluation grid: the final evaluation's count on one
    kind's levels, ``grid_episodes`` per cell of a grid over several kinds."""
    return run.eval_episodes if len(run.eval_levels) == 1 else run.grid_episodes


def row_evaluations(rows: Sequence[Mapping[str, Any]], role: str) -> list[dict[str, Any]]:
    """What a results row keeps of ``evaluate_run``'s rows: the role, every acting kind's
    level and :data:`EVALUATION_KEYS`."""
    evaluable_kinds = evaluable(dict.fromkeys(NOISE_KINDS))
    return [
        {
            "role": role,
            **{f"noise_{k}": float(row.get(f"noise_{k}", 0.0)) for k in evaluable_kinds},
            **{k: row[k] for k in EVALUATION_KEYS if k in row},
        }
        for row in rows
    ]


def _confirmed_model(run_dir: Path, result: Any) -> Path | None:
    """The curriculum's last confirmed checkpoint (the model that last held its levels), or
    ``None`` when nothing was mastered."""
    path = getattr(result, "mastered_model_path", None)
    if path is None:
        state = run_dir / CURRICULUM_DIR / STATE_FILE
        if state.is_file():
            path = json.loads(state.read_text()).get("last_model_path")
    return Path(path) if path and Path(path).is_file() else None


def _init_model(run: RunSpec, root: Path) -> Path | None:
    """The model ``run`` starts from: its pretrain run's, which must have finished."""
    if run.init_run is None:
        return None
    row = ResultsStore(root).read_row(run.init_run)
    if row is None or row.get("status") != "ok":
        raise RuntimeError(f"the shared noise-free model {run.init_run} has not finished")
    return root / row["model"]


def _confirmed_at(run_dir: Path) -> dict[str, dict[str, int]]:
    """Per kind, the agent-steps at which each level was first confirmed mastered."""
    state = run_dir / CURRICULUM_DIR / STATE_FILE
    if not state.is_file():
        return {}
    history = json.loads(state.read_text())["schedule"]["state"]["history"]
    out: dict[str, dict[str, int]] = {}
    for event in history:
        if event["event"] in ("mastered", "probe_passed"):
            for kind, level in event["levels"].items():
                out.setdefault(kind, {}).setdefault(format_level(level), int(event["timesteps"]))
    return out


def _saved_run_dir(run_root: Path) -> Path | None:
    """The run folder below ``run_root`` (``<algo>/<env>_1``) when it holds a saved model to
    resume from (``<env>.zip`` or ``curriculum/latest_model.zip``), else None."""
    for folder in sorted(run_root.glob("*/*_1")):
        env = folder.name[: -len("_1")]
        if (folder / f"{env}.zip").is_file() or (
            folder / CURRICULUM_DIR / LATEST_MODEL_FILE
        ).is_file():
            return folder
    return None


def _train_and_evaluate(
    run: RunSpec,
    run_root: Path,
    root: Path,
    resume: Path | None = None,
    saves: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    from sb3_robust_cl.run.training import train

    config = build_run_config(run)
    curriculum = run.method == "curriculum"
    result = train(
        config,
        log_folder=run_root,
        tensorboard_log=run_root / "tb",
        seed=run.seed,
        eval_freq=0,
        curriculum_kinds=list(run.kinds) if curriculum else None,
        skip_ahead=run.skip_ahead if curriculum else None,
        init_model=None if resume is not None else _init_model(run, root),
        resume=resume,
        args={"sweep_run": run.to_dict()},
        verbose=0,
        **dict(saves or {}),
    )
    if result.interrupted:
        raise RuntimeError("training was interrupted")
    run_dir = Path(result.run_dir)
    mastered = None
    confirmed_at: dict[str, dict[str, int]] = {}
    model = Path(result.model_path)  # `selection: final`, for every method
    confirmed = None
    if curriculum:
        mastered = {k: result.mastered.get(k) for k in run.kinds} if result.mastered else {}
        point = {k: float(mastered.get(k) or 0.0) for k in evaluable(dict.fromkeys(run.kinds))}
        role = "mastered"
        confirmed_at = _confirmed_at(run_dir)
        confirmed = _confirmed_model(run_dir, result)
    elif run.method == "randomisation":
        point = {k: float(v[1]) for k, v in evaluable(run.levels).items()}
        role = "randomised"
    else:
        point = evaluable(run.levels)
        role = "fixed"
    evals = _evaluations(
        model,
        {k: [v] for k, v in point.items()},
        run.eval_episodes,
        run_dir / "eval",
        role,
        run.seed,
    )
    if confirmed is not None:  # the other selection, at the same levels and episodes
        evals += _evaluations(
            confirmed,
            {k: [v] for k, v in point.items()},
            run.eval_episodes,
            run_dir / "eval_confirmed",
            CONFIRMED_ROLE,
            run.seed,
        )
    if run.method in GRID_METHODS and run.eval_levels:
        evals += _evaluations(
            model, run.eval_levels, grid_episodes(run), run_dir / GRID_DIR, GRID_ROLE, run.seed
        )
    main = evals[0]
    tb = run_root / "tb"
    return {
        "mastered": mastered,
        "confirmed_at": confirmed_at,
        "timesteps": int(result.model.num_timesteps),
        "success_mean": main["success_mean"],
        "success_std": main["success_std"],
        "return_mean": main["return_mean"],
        "converged": bool(main["success_mean"] > run.threshold),
        "success_rule": str(config.env_kwargs.get("success_rule", "held")),
        "evaluations": evals,
        "run_dir": str(run_dir.relative_to(root)),
        "model": str(model.relative_to(root)),
        "tensorboard_dir": str(tb.relative_to(root)) if tb.is_dir() else "",
    }


def base_row(run: RunSpec) -> dict[str, Any]:
    """The row of ``run`` before it ran: its grid coordinates."""
    return {
        "run_id": run.run_id,
        "game": run.game,
        "method": run.method,
        "kinds": "+".join(run.kinds),
        "levels": dict(run.levels) if run.method != "curriculum" else None,
        "mastered": None,
        "confirmed_at": {},
        "init_run": run.init_run,
        "skip_ahead": run.skip_ahead,
        "seed": run.seed,
        "budget": run.budget,
        "timesteps": 0,
        "wall_seconds": 0.0,
        "threshold": run.threshold,
        "selection": run.selection,
        "success_mean": None,
        "success_std": None,
        "return_mean": None,
        "converged": None,
        "evaluations": [],
        "status": "failed",
        "error": "",
        "run_dir": "",
        "tensorboard_dir": "",
        "spec": run.to_dict(),
    }


def one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}"[:500]


def execute_run(
    run: RunSpec,
    root: str | Path,
    *,
    resume_files: Mapping[str, bytes] | None = None,
    resume_origin: str = "",
    saves: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Train and evaluate one run into ``root/runs/<run_id>/`` and store its row.

    Never raises for a failing run: the row says ``status: failed`` and holds the error (the
    traceback goes to ``runs/<run_id>/error.txt``). Leftovers of an earlier attempt (a killed
    or failed one) are removed first, so the run folder is always ``runs/<run_id>/<algo>/<env>_1``.

    :param resume_files: the files of this run's folder as last saved (a
        :func:`sb3_robust_cl.run.shipping.pack_folder` bundle of ``runs/<run_id>/``, written in
        ``resume_origin``): the run continues from its newest saved model, as ``train
        --resume`` does (the row's ``resumed_at`` says from which agent-step); without a saved
        model in them it starts again from zero.
    :param saves: ``save_freq``/``save_minutes`` for :func:`~sb3_robust_cl.run.training.train`
        (how often the run saves, and so how much a lost worker loses).
    """
    root = Path(root)
    run_root = root / "runs" / run.run_id
    if run_root.exists():
        shutil.rmtree(run_root)
    run_root.mkdir(parents=True)
    start = time.perf_counter()
    row = base_row(run)
    resume = None
    if resume_files:
        unpack_folder(relocate(resume_files, resume_origin, str(run_root)), run_root)
        resume = _saved_run_dir(run_root)
        if resume is None:  # nothing saved yet: from zero
            shutil.rmtree(run_root)
            run_root.mkdir(parents=True)
        else:
            from sb3_robust_cl.run.models import saved_timesteps

            env = resume.name[: -len("_1")]
            models = [resume / f"{env}.zip", resume / CURRICULUM_DIR / LATEST_MODEL_FILE]
            row["resumed_at"] = max(saved_timesteps(m) for m in models if m.is_file())
    try:
        row.update(_train_and_evaluate(run, run_root, root, resume, saves))
        row["status"] = "ok"
    except Exception as error:
        row["status"], row["error"] = "failed", one_line(error)
        atomic_write_text(run_root / "error.txt", traceback.format_exc())
    row["wall_seconds"] = round(time.perf_counter() - start, 2)
    row["versions"] = current_versions()  # what made it (a worker's, on a cluster)
    ResultsStore(root).write_row(row)
    return row
