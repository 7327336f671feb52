"""``sb3-robust-cl sweep``: a grid of baseline and curriculum runs, each a Ray task.

A sweep file (``zoo_configs/sweeps/*.yml``, format in ``docs/sweeps.md``) names games,
methods, seeds, budgets and evaluation settings. :func:`load_sweep` validates it and expands it
into :class:`RunSpec` s with ids that depend only on the grid (game, method, kinds, levels,
SkipAhead, seed), so running the same command again skips the runs already finished.
:func:`run_sweep` runs the rest on a local or remote Ray cluster; every run trains with
:func:`sb3_robust_cl.run.training.train` into ``DIR/runs/<run_id>/``, evaluates with
:func:`sb3_robust_cl.run.evaluation.evaluate_run`, and stores one row
(:mod:`sb3_robust_cl.run.results`).

Example::

    sweep = load_sweep("zoo_configs/sweeps/smoke.yml")
    print(len(sweep.runs), sweep.runs[0].run_id)
    run_sweep(sweep, "sweeps/smoke")
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import json
import math
import os
import shutil
import signal
import time
import traceback
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.persist import remove_stale_temp_files
from sb3_robust_cl.commands.arguments import check_folder
from sb3_robust_cl.config.checks import suggest
from sb3_robust_cl.config.zoo import merge_overrides, read_yaml_mapping
from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable, get_kind
from sb3_robust_cl.run.results import ROWS_DIR, ResultsStore, atomic_write_text

__all__ = [
    "KINDS",
    "METHODS",
    "RunSpec",
    "Sweep",
    "cleanup_local_ray",
    "execute_run",
    "load_sweep",
    "run_sweep",
]

KINDS = NOISE_KINDS
METHODS = ("baseline", "curriculum", "randomisation", "baseline_scratch")
#: Times Ray runs a task again after its worker died (killed, out of memory) *(code)*.
RUN_RETRIES = 2
#: File in a sweep folder naming the local Ray its driver started (see cleanup_local_ray).
RAY_SESSION_FILE = ".ray_session.json"
#: Final evaluations are seeded ``FINAL_EVAL_SEED + seed``: disjoint from every training seed
#: (``seed``) and curriculum-evaluation seed (``seed + 10_000``) of a sweep's runs.
FINAL_EVAL_SEED = 1_000_000
#: The paper's curriculum steps *(code)*.
SWEEP_KEYS = (
    "name",
    "algo",
    "conf_file",
    "games",
    "seeds",
    "budget",
    "threshold",
    "eval_episodes",
    "grid_episodes",
    "env_kwargs",
    "hyperparams",
    "methods",
    "pretrain",
)
GAME_KEYS = ("budget", "env_kwargs", "hyperparams")
BASELINE_KEYS = ("budget", "levels", "pairs")
RANDOMISATION_KEYS = ("budget", "levels")
PRETRAIN_KEYS = ("budget",)
CURRICULUM_KEYS = (
    "budget",
    "algorithm",
    "kinds",
    "targets",
    "ramp_steps",
    "warmup_steps",
    "steps",
    "limits",
    "skip_ahead",
    "eval_freq",
    "n_eval_episodes",
    "probe_episodes",
    "patience",
    "level_budget",
    "stage0_budget",
    "deterministic",
    "eval_levels",
    "confirm_episodes",
    "train_on",
)
#: Hyperparameters the sweep sets itself, per run.
RESERVED_HYPERPARAMS = {
    "n_timesteps": "`budget`",
    "noise": "`methods.baseline.levels`",
    "curriculum": "`methods.curriculum`",
    "env_kwargs": "the sweep's `env_kwargs`",
}


@dataclass
class RunSpec:
    """One run of a sweep: everything a worker needs, and its deterministic id."""

    run_id: str
    game: str
    method: str
    kinds: tuple[str, ...]
    seed: int
    budget: int
    # baseline: the fixed levels; randomisation: [low, high] ranges
    levels: dict[str, Any] = field(default_factory=dict)
    skip_ahead: bool | None = None  # curriculum only; None when every kind is reward
    algo: str = "ppo"
    conf_file: str | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    curriculum: dict[str, Any] | None = None
    eval_levels: dict[str, list[float]] = field(default_factory=dict)
    eval_episodes: int = 100
    grid_episodes: int = 100
    threshold: float = 0.9
    init_run: str | None = None  # the run (a shared noise-free model) this one starts from

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["kinds"] = list(self.kinds)
        return data


@dataclass
class Sweep:
    """A validated sweep file and its runs, in the order they are submitted."""

    name: str
    path: Path | None
    runs: list[RunSpec]
    text: str = ""

    def __len__(self) -> int:
        return len(self.runs)


# --------------------------------------------------------------------------- parsing
def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every problem is a one-line ``ValueError``."""
    path = Path(path)
    data = read_yaml_mapping(
        path, "sweep file", shape="a mapping with games, methods, seeds, budget"
    )
    text = path.read_text()
    try:
        sweep = parse_sweep(data, base_dir=path.parent, default_name=path.stem)
    except ValueError as error:
        raise ValueError(f"{path.name}: {error}") from None
    sweep.path, sweep.text = path, text
    return sweep


def _check_keys(block: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for key in block:
        if key not in allowed:
            raise ValueError(
                f"unknown key {key!r} in {where}: {suggest(key, allowed)}use {', '.join(allowed)}"
            )


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"`{where}` must be a mapping, got {value!r}")
    return dict(value)


def _kind(name: Any, where: str) -> str:
    if name not in KINDS:
        raise ValueError(
            f"unknown noise kind {name!r} in `{where}`: {suggest(name, KINDS)}use {', '.join(KINDS)}"
        )
    return str(name)


def _number(value: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"`{where}` must be a finite number, got {value!r}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"`{where}` must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _count(value: Any, where: str) -> int:
    """A positive integer; accepts YAML's ``!!float 3e6`` and ``3e6`` written as text."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"`{where}` must be a positive integer, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"`{where}` must be a positive integer, got {value!r}")
    if value != int(value) or value < 1:
        raise ValueError(f"`{where}` must be a positive integer, got {value!r}")
    return int(value)


def _level_list(value: Any, where: str) -> list[float]:
    """A non-empty list of distinct noise levels >= 0."""
    hint = "write a non-empty list of noise levels >= 0, e.g. [0.0, 0.1, 0.2]"
    if not isinstance(value, list) or not value:
        raise ValueError(f"`{where}` must be a list of levels: {hint}; got {value!r}")
    levels = []
    for item in value:
        if (
            isinstance(item, bool)
            or not isinstance(item, (int, float))
            or not math.isfinite(item)
            or item < 0
        ):
            raise ValueError(f"`{where}` has a bad level {item!r}: {hint}")
        levels.append(round(float(item), 10))
    if len(set(levels)) != len(levels):
        duplicate = next(x for x in levels if levels.count(x) > 1)
        raise ValueError(f"`{where}` lists level {duplicate:g} twice")
    return levels


def _levels_by_kind(value: Any, where: str) -> dict[str, list[float]]:
    block = _mapping(value, where)
    return {_kind(k, where): _level_list(v, f"{where}.{k}") for k, v in block.items()}


def _fmt(level: float) -> str:
    return format(float(level), "g")


def _bools(value: Any, where: str) -> list[bool]:
    items = value if isinstance(value, list) else [value]
    if not items or any(not isinstance(v, bool) for v in items):
        raise ValueError(f"`{where}` must be true, false or a list of them, got {value!r}")
    return list(dict.fromkeys(items))


def _curriculum_kinds(value: Any) -> list[tuple[str, ...]]:
    where = "methods.curriculum.kinds"
    if not isinstance(value, list) or not value:
        raise ValueError(
            f"`{where}` must be a non-empty list of kinds or kind lists, e.g. [obs, [obs, action]]"
        )
    out = []
    for item in value:
        group = item if isinstance(item, list) else [item]
        if not group:
            raise ValueError(f"`{where}` has an empty kind list")
        kinds = tuple(_kind(k, where) for k in group)
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"`{where}` repeats a kind in {list(kinds)}")
        if kinds not in out:
            out.append(kinds)
    return out


def parse_sweep(
    data: Mapping[str, Any], *, base_dir: str | Path = ".", default_name: str = "sweep"
) -> Sweep:
    """Validate the sweep mapping ``data`` and expand its grid into runs."""
    _check_keys(data, SWEEP_KEYS, "the sweep file")
    algo = str(data.get("algo", "ppo")).lower()
    conf_file = data.get("conf_file")
    if conf_file is not None:
        conf_path = Path(conf_file)
        conf_file = str(conf_path if conf_path.is_absolute() else Path(base_dir) / conf_path)
    threshold = _number(data.get("threshold", 0.9), "threshold", positive=True)
    if threshold > 1:
        raise ValueError(f"`threshold` is a success rate in (0, 1], got {threshold:g}")
    eval_episodes = _count(data.get("eval_episodes", 100), "eval_episodes")
    grid_episodes = _count(data.get("grid_episodes", eval_episodes), "grid_episodes")
    hyperparams = _mapping(data.get("hyperparams"), "hyperparams")
    env_kwargs = _mapping(data.get("env_kwargs"), "env_kwargs")
    _check_reserved(hyperparams, "hyperparams")

    games = _games(data.get("games"))
    seeds_value = data.get("seeds")
    if not isinstance(seeds_value, list) or not seeds_value:
        raise ValueError(f"`seeds` must be a non-empty list of integers, got {seeds_value!r}")
    if any(isinstance(s, bool) or not isinstance(s, int) for s in seeds_value):
        raise ValueError(f"`seeds` must be integers, got {seeds_value!r}")
    seeds = list(dict.fromkeys(seeds_value))
    methods = data.get("methods")
    if not isinstance(methods, Mapping) or not methods:
        raise ValueError(
            "`methods` is empty: give `baseline: {levels: {obs: [...]}}` and/or "
            "`curriculum: {kinds: [obs]}`"
        )
    for method in methods:
        if method not in METHODS:
            raise ValueError(
                f"unknown method {method!r}: {suggest(method, METHODS)}use {' or '.join(METHODS)}"
            )
    baseline = _mapping(methods.get("baseline"), "methods.baseline")
    scratch = _mapping(methods.get("baseline_scratch"), "methods.baseline_scratch")
    curriculum = _mapping(methods.get("curriculum"), "methods.curriculum")
    randomisation = _mapping(methods.get("randomisation"), "methods.randomisation")
    _check_keys(baseline, BASELINE_KEYS, "methods.baseline")
    _check_keys(scratch, BASELINE_KEYS, "methods.baseline_scratch")
    _check_keys(curriculum, CURRICULUM_KEYS, "methods.curriculum")
    _check_keys(randomisation, RANDOMISATION_KEYS, "methods.randomisation")
    for name, block in (("baseline", baseline), ("baseline_scratch", scratch)):
        if name in methods and not (block.get("levels") or block.get("pairs")):
            raise ValueError(f"`methods.{name}` has no levels: give levels: {{obs: [0.0, 0.1]}}")
    if "randomisation" in methods and not randomisation.get("levels"):
        raise ValueError(
            "`methods.randomisation` has no levels: give levels: {obs: [0.5]} "
            "(each run trains with levels drawn from [0, L])"
        )
    pretrain = _mapping(data.get("pretrain"), "pretrain")
    _check_keys(pretrain, PRETRAIN_KEYS, "pretrain")
    if data.get("pretrain") is not None and "budget" not in pretrain:
        raise ValueError("`pretrain` needs a budget: agent-steps of the shared noise-free model")
    if "curriculum" in methods and not curriculum.get("kinds"):
        raise ValueError("`methods.curriculum` has no kinds: give kinds: [obs, [obs, action]]")

    base_levels = _levels_by_kind(baseline.get("levels"), "methods.baseline.levels")
    pairs = _pairs(baseline.get("pairs"))
    scratch_levels = _levels_by_kind(scratch.get("levels"), "methods.baseline_scratch.levels")
    scratch_pairs = _pairs(scratch.get("pairs"))
    dr_levels = _levels_by_kind(randomisation.get("levels"), "methods.randomisation.levels")
    cl = _curriculum_block(curriculum, base_levels) if "curriculum" in methods else None

    common = dict(
        algo=algo,
        conf_file=conf_file,
        threshold=threshold,
        eval_episodes=eval_episodes,
        grid_episodes=grid_episodes,
    )
    runs: list[RunSpec] = []
    for seed in seeds:
        for game, game_block in games.items():
            hp = {**hyperparams, **game_block["hyperparams"]}
            kw = {**env_kwargs, **game_block["env_kwargs"]}

            def budget(method: Mapping[str, Any], name: str, game=game, block=game_block) -> int:
                value = method.get("budget", block.get("budget", data.get("budget")))
                if value is None:
                    raise ValueError(
                        f"no budget for {name} on {game}: set `budget` (agent-steps per run)"
                    )
                where = "budget" if "budget" not in method else f"methods.{name}.budget"
                return _count(value, where)

            init_run = None
            if pretrain:
                init_run = f"{game}-pretrain-seed{seed}"
                runs.append(
                    RunSpec(
                        run_id=init_run,
                        game=game,
                        method="pretrain",
                        kinds=(),
                        seed=seed,
                        budget=_count(pretrain["budget"], "pretrain.budget"),
                        hyperparams=hp,
                        env_kwargs=kw,
                        **common,
                    )
                )
            for method, block, levels_by_kind, level_pairs, start in (
                ("baseline", baseline, base_levels, pairs, init_run),
                ("baseline_scratch", scratch, scratch_levels, scratch_pairs, None),
            ):
                if method not in methods:
                    continue
                grid = [{k: v} for k, levels in levels_by_kind.items() for v in levels]
                for pair in level_pairs:
                    (k1, l1), (k2, l2) = pair.items()
                    grid += [{k1: a, k2: b} for a in l1 for b in l2]
                # Every kind at 0 is the same noise-free training: run it once (the report
                # shares it with every kind's table).
                noise_free = [g for g in grid if not any(g.values())]
                grid = [g for g in grid if any(g.values()) or g is noise_free[0]]
                for levels in grid:
                    tag = "-".join(f"{k}{_fmt(v)}" for k, v in levels.items())
                    runs.append(
                        RunSpec(
                            run_id=f"{game}-{method}-{tag}-seed{seed}",
                            game=game,
                            method=method,
                            kinds=tuple(levels),
                            seed=seed,
                            budget=budget(block, method),
                            levels=dict(levels),
                            hyperparams=hp,
                            env_kwargs=kw,
                            init_run=start,
                            **common,
                        )
                    )
            if "randomisation" in methods:
                for kind, tops in dr_levels.items():
                    for top in tops:
                        runs.append(
                            RunSpec(
                                run_id=f"{game}-randomisation-{kind}0-{_fmt(top)}-seed{seed}",
                                game=game,
                                method="randomisation",
                                kinds=(kind,),
                                seed=seed,
                                budget=budget(randomisation, "randomisation"),
                                levels={kind: [0.0, top]},
                                hyperparams=hp,
                                env_kwargs=kw,
                                eval_levels=(
                                    {kind: base_levels.get(kind) or [top]}
                                    if get_kind(kind).acts_at_evaluation
                                    else {}
                                ),
                                init_run=init_run,
                                **common,
                            )
                        )
            if cl is not None:
                for kinds in cl["kinds"]:
                    evaluable = [k for k in kinds if get_kind(k).acts_at_evaluation]
                    ramp = cl["block"].get("algorithm") == "ramp"
                    skips: list[bool | None] = (
                        list(cl["skip_ahead"]) if evaluable and not ramp else [None]
                    )
                    for skip in skips:
                        tag = ("ramp-" if ramp else "") + "+".join(kinds)
                        if skip is not None:
                            tag += "-skip" if skip else "-noskip"
                        block = {
                            **cl["block"],
                            "kinds": {k: cl["kind_specs"][k] for k in kinds},
                        }
                        runs.append(
                            RunSpec(
                                run_id=f"{game}-curriculum-{tag}-seed{seed}",
                                game=game,
                                method="curriculum",
                                kinds=kinds,
                                seed=seed,
                                budget=budget(curriculum, "curriculum"),
                                skip_ahead=skip,
                                hyperparams=hp,
                                env_kwargs=kw,
                                curriculum=block,
                                eval_levels={
                                    k: cl["eval_levels"][k]
                                    for k in evaluable
                                    if k in cl["eval_levels"]
                                },
                                init_run=init_run,
                                **common,
                            )
                        )
    if not runs:
        raise ValueError("the grid is empty: no runs to make")
    # the long from-scratch baselines last: the side-by-side methods of each seed finish first
    runs.sort(key=lambda run: run.method == "baseline_scratch")
    name = str(data.get("name") or default_name)
    return Sweep(name=name, path=None, runs=runs)


def _check_reserved(hyperparams: Mapping[str, Any], where: str) -> None:
    for key, instead in RESERVED_HYPERPARAMS.items():
        if key in hyperparams:
            raise ValueError(f"`{where}` must not set {key!r}: the sweep sets it from {instead}")


def _games(value: Any) -> dict[str, dict[str, Any]]:
    if isinstance(value, str):
        value = [value]
    if isinstance(value, list):
        value = {name: None for name in value}
    if not isinstance(value, Mapping) or not value:
        raise ValueError(
            f"`games` must be a non-empty list of game ids (or aliases), got {value!r}"
        )
    games: dict[str, dict[str, Any]] = {}
    for name, block in value.items():
        game = get_game(str(name)).id
        if game in games:
            raise ValueError(f"`games` lists {game} twice")
        block = _mapping(block, f"games.{name}")
        _check_keys(block, GAME_KEYS, f"games.{name}")
        hp = _mapping(block.get("hyperparams"), f"games.{name}.hyperparams")
        _check_reserved(hp, f"games.{name}.hyperparams")
        games[game] = {
            "hyperparams": hp,
            "env_kwargs": _mapping(block.get("env_kwargs"), f"games.{name}.env_kwargs"),
            **({"budget": block["budget"]} if "budget" in block else {}),
        }
    return games


def _pairs(value: Any) -> list[dict[str, list[float]]]:
    where = "methods.baseline.pairs"
    if value is None:
        return []
    if not isinstance(value, list):
        raise ValueError(f"`{where}` must be a list of {{kind: levels, kind: levels}} mappings")
    out = []
    for i, item in enumerate(value):
        levels = _levels_by_kind(item, f"{where}[{i}]")
        if len(levels) != 2:
            raise ValueError(
                f"`{where}[{i}]` must give levels for exactly two kinds, got {list(levels)}"
            )
        out.append(levels)
    return out


def kinds_named(kind_sets: Sequence[Sequence[str]]) -> list[str]:
    """Every kind named in a list of kind sets, once, in order."""
    return list(dict.fromkeys(k for kinds in kind_sets for k in kinds))


def _curriculum_block(block: Mapping[str, Any], base_levels: Mapping[str, list[float]]) -> dict:
    kinds = _curriculum_kinds(block.get("kinds"))
    steps = _mapping(block.get("steps"), "methods.curriculum.steps")
    limits = _mapping(block.get("limits"), "methods.curriculum.limits")
    kind_specs: dict[str, dict[str, float]] = {}
    for k in KINDS:
        spec = {"step": get_kind(k).step}
        if k in steps:
            spec["step"] = _number(steps[k], f"methods.curriculum.steps.{k}", positive=True)
        if limits.get(k) is not None:
            spec["limit"] = _number(limits[k], f"methods.curriculum.limits.{k}")
        kind_specs[k] = spec
    for k in (*steps, *limits):
        _kind(k, "methods.curriculum.steps/limits")
    skip = _bools(block.get("skip_ahead", True), "methods.curriculum.skip_ahead")
    out: dict[str, Any] = {}
    algorithm = block.get("algorithm", "lookahead")
    if algorithm not in ("lookahead", "ramp"):
        raise ValueError(
            f"`methods.curriculum.algorithm` must be lookahead or ramp, got {algorithm!r}"
        )
    targets = _mapping(block.get("targets"), "methods.curriculum.targets")
    if algorithm == "ramp":
        out["algorithm"] = "ramp"
        out["ramp_steps"] = _count(block.get("ramp_steps"), "methods.curriculum.ramp_steps")
        if "warmup_steps" in block:
            out["warmup_steps"] = _count(block["warmup_steps"], "methods.curriculum.warmup_steps")
        for k in kinds_named(kinds):
            if k not in targets:
                raise ValueError(
                    f"`methods.curriculum.targets.{k}` is needed by `algorithm: ramp`: the "
                    "level the ramp ends at"
                )
        for k, target in targets.items():
            _kind(k, "methods.curriculum.targets")
            kind_specs[k]["target"] = _number(target, f"methods.curriculum.targets.{k}")
    elif targets or "ramp_steps" in block or "warmup_steps" in block:
        raise ValueError(
            "`methods.curriculum.targets`, `ramp_steps` and `warmup_steps` belong to "
            "`algorithm: ramp`: remove them or set the algorithm"
        )
    for key in ("eval_freq", "n_eval_episodes", "probe_episodes", "patience"):
        if key in block:
            out[key] = _count(block[key], f"methods.curriculum.{key}")
    if "deterministic" in block:
        out["deterministic"] = _bools(block["deterministic"], "methods.curriculum.deterministic")[0]
    if "confirm_episodes" in block:
        out["confirm_episodes"] = _count(
            block["confirm_episodes"], "methods.curriculum.confirm_episodes"
        )
    # in a sweep the curriculum trains on at its levels once done: the same budget as the rest
    out["train_on"] = _bools(block.get("train_on", True), "methods.curriculum.train_on")[0]
    if "level_budget" in block:
        if "patience" in block:
            raise ValueError(
                "give `methods.curriculum.patience` or `level_budget`, not both "
                "(level_budget = patience * eval_freq agent-steps)"
            )
        out["level_budget"] = _count(block["level_budget"], "methods.curriculum.level_budget")
    if "stage0_budget" in block:
        out["stage0_budget"] = _count(block["stage0_budget"], "methods.curriculum.stage0_budget")
    eval_levels = {k: list(v) for k, v in evaluable(base_levels).items()}
    given = _levels_by_kind(block.get("eval_levels"), "methods.curriculum.eval_levels")
    for kind in set(given) - set(evaluable(given)):
        raise ValueError(
            f"`methods.curriculum.eval_levels` cannot hold {kind}: {kind} noise never acts at "
            "evaluation"
        )
    eval_levels.update(given)
    return {"kinds": kinds, "kind_specs": kind_specs, "skip_ahead": skip, "block": out} | {
        "eval_levels": eval_levels
    }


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
    for kind in KINDS:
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
    keys = ("success_mean", "success_std", "return_mean", "episodes")
    evaluable_kinds = evaluable(dict.fromkeys(NOISE_KINDS))
    return [
        {
            "role": role,
            **{f"noise_{k}": float(row.get(f"noise_{k}", 0.0)) for k in evaluable_kinds},
            **{k: row[k] for k in keys},
        }
        for row in rows
    ]


def _mastered_model(run_dir: Path, result: Any) -> Path:
    """The checkpoint that mastered the curriculum's levels (the final model if none)."""
    path = getattr(result, "mastered_model_path", None)
    if path is None:
        state = run_dir / "curriculum" / "curriculum_state.json"
        if state.is_file():
            path = json.loads(state.read_text()).get("last_model_path")
    if path and Path(path).is_file():
        return Path(path)
    return Path(result.model_path)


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
    state = run_dir / "curriculum" / "curriculum_state.json"
    if not state.is_file():
        return {}
    history = json.loads(state.read_text())["schedule"]["state"]["history"]
    out: dict[str, dict[str, int]] = {}
    for event in history:
        if event["event"] in ("mastered", "probe_passed"):
            for kind, level in event["levels"].items():
                out.setdefault(kind, {}).setdefault(_fmt(level), int(event["timesteps"]))
    return out


def _train_and_evaluate(run: RunSpec, run_root: Path, root: Path) -> dict[str, Any]:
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
        init_model=_init_model(run, root),
        args={"sweep_run": run.to_dict()},
        verbose=0,
    )
    if result.interrupted:
        raise RuntimeError("training was interrupted")
    run_dir = Path(result.run_dir)
    mastered = None
    confirmed_at: dict[str, dict[str, int]] = {}
    if curriculum:
        mastered = {k: result.mastered.get(k) for k in run.kinds} if result.mastered else {}
        # trained on at its levels once done: the final model is the one with the budget spent
        train_on = bool((run.curriculum or {}).get("train_on"))
        model = Path(result.model_path) if train_on else _mastered_model(run_dir, result)
        point = {k: float(mastered.get(k) or 0.0) for k in evaluable(dict.fromkeys(run.kinds))}
        role = "mastered"
        confirmed_at = _confirmed_at(run_dir)
    elif run.method == "randomisation":
        model = Path(result.model_path)
        point = {k: float(v[1]) for k, v in evaluable(run.levels).items()}
        role = "randomised"
    else:
        model = Path(result.model_path)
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
    if run.method in ("curriculum", "randomisation") and run.eval_levels:
        episodes = run.eval_episodes if len(run.eval_levels) == 1 else run.grid_episodes
        evals += _evaluations(
            model, run.eval_levels, episodes, run_dir / "eval_grid", "grid", run.seed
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


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}"[:500]


def execute_run(run: RunSpec, root: str | Path) -> dict[str, Any]:
    """Train and evaluate one run into ``root/runs/<run_id>/`` and store its row.

    Never raises for a failing run: the row says ``status: failed`` and holds the error (the
    traceback goes to ``runs/<run_id>/error.txt``). Leftovers of an earlier attempt (a killed
    or failed one) are removed first, so the run folder is always ``runs/<run_id>/<algo>/<env>_1``.
    """
    root = Path(root)
    run_root = root / "runs" / run.run_id
    if run_root.exists():
        shutil.rmtree(run_root)
    run_root.mkdir(parents=True)
    start = time.perf_counter()
    row = base_row(run)
    try:
        row.update(_train_and_evaluate(run, run_root, root))
        row["status"] = "ok"
    except Exception as error:
        row["status"], row["error"] = "failed", _one_line(error)
        atomic_write_text(run_root / "error.txt", traceback.format_exc())
    row["wall_seconds"] = round(time.perf_counter() - start, 2)
    ResultsStore(root).write_row(row)
    return row


def _execute_task(run: RunSpec, root: str) -> dict[str, Any]:
    return execute_run(run, root)


# --------------------------------------------------------------------------- the driver
@dataclass
class SweepSummary:
    """What a :func:`run_sweep` call did."""

    total: int
    skipped: int
    ok: int = 0
    failed: int = 0
    failed_ids: list[str] = field(default_factory=list)
    seconds: float = 0.0


def check_configs(sweep: Sweep, *, build: bool = True) -> None:
    """Resolve every run's configuration (its zoo entry, the sweep's overrides, its levels or
    curriculum block) and, with ``build``, build its envs, model and curriculum once (cheaply,
    without training: :func:`sb3_robust_cl.run.training.check_run`), before any Ray task. Runs that
    differ only in their fixed levels or seed share one build. A run that would fail on Ray
    fails here: a one-line ``ValueError`` naming it."""
    from sb3_robust_cl.run.training import check_run

    built = set()
    for run in sweep.runs:
        try:
            config = build_run_config(run)
            curriculum = run.method == "curriculum"
            key = json.dumps(
                [
                    run.algo,
                    run.game,
                    run.conf_file,
                    run.hyperparams,
                    run.env_kwargs,
                    list(run.kinds) if curriculum else None,
                    run.skip_ahead,
                    run.curriculum,
                ],
                sort_keys=True,
                default=str,
            )
            if build and key not in built:
                built.add(key)
                check_run(
                    config,
                    curriculum_kinds=list(run.kinds) if curriculum else None,
                    skip_ahead=run.skip_ahead if curriculum else None,
                    eval_freq=0,
                )
        except ValueError as error:
            raise ValueError(f"{run.run_id}: {' '.join(str(error).split())}") from None


@contextlib.contextmanager
def _sweep_lock(root: Path) -> Iterator[None]:
    """One driver per sweep folder (the lock goes away with the process, even on SIGKILL)."""
    import fcntl

    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".sweep.lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(
                f"another sweep is running on {str(root)!r}: wait for it, or use another -f folder"
            ) from None
        yield


def plan(sweep: Sweep, root: str | Path) -> list[tuple[RunSpec, str]]:
    """Each run with its state in ``root``: ``finished``, ``failed`` or ``todo``."""
    store = ResultsStore(root)
    out = []
    for run in sweep.runs:
        row = store.read_row(run.run_id)
        state = "todo" if row is None else "finished" if row.get("status") == "ok" else "failed"
        out.append((run, state))
    return out


def run_sweep(
    sweep: Sweep,
    root: str | Path,
    *,
    address: str | None = None,
    max_concurrent: int | None = None,
    console: Any = None,
) -> SweepSummary:
    """Run the unfinished runs of ``sweep`` as Ray tasks, storing rows in ``root``.

    With Ray already initialised (e.g. by a test) that instance is used; otherwise ``address``
    joins a running cluster (``ray start --head`` prints it) and no address starts a local Ray
    with this machine's CPUs. One CPU per run; at most ``max_concurrent`` runs in flight
    (default: the cluster's CPUs).
    """
    if max_concurrent is not None and max_concurrent < 1:
        raise ValueError(f"--max-concurrent must be >= 1, got {max_concurrent}")
    if console is None:
        from rich.console import Console

        console = Console(highlight=False, soft_wrap=True)
    root = Path(root).resolve()
    check_configs(sweep)
    started = time.perf_counter()
    with _sweep_lock(root):
        cleaned = cleanup_local_ray(root)  # what a killed driver of this folder left running
        if cleaned:
            console.print(f"stopped {cleaned} leftover Ray process(es) of a killed sweep driver")
        remove_stale_temp_files(root / ROWS_DIR, recursive=False)
        store = ResultsStore(root)
        if sweep.text:
            atomic_write_text(root / "sweep.yml", sweep.text)
        states = plan(sweep, root)
        todo = [run for run, state in states if state != "finished"]
        summary = SweepSummary(total=len(sweep.runs), skipped=len(sweep.runs) - len(todo))
        _warn_changed(store, [run for run, state in states if state == "finished"], console)
        console.print(
            f"sweep {sweep.name}: {summary.total} runs, {summary.skipped} finished already "
            f"(skipped), {len(todo)} to run -> {root}"
        )
        if todo:
            _run_on_ray(todo, root, store, summary, address, max_concurrent, console)
        store.rebuild_csv()
    summary.seconds = round(time.perf_counter() - started, 1)
    console.print(
        f"sweep {sweep.name}: {summary.ok} ok, {summary.failed} failed, {summary.skipped} "
        f"skipped in {summary.seconds:.0f} s; results: {store.csv_path}"
    )
    return summary


def _warn_changed(store: ResultsStore, finished: Sequence[RunSpec], console: Any) -> None:
    changed = []
    for run in finished:
        row = store.read_row(run.run_id) or {}
        if row.get("spec") not in (None, run.to_dict()):
            changed.append(run.run_id)
    if changed:
        console.print(
            f"warning: {len(changed)} finished run(s) were made with other settings (e.g. "
            f"{changed[0]}); they are kept. Delete rows/<run_id>.json to redo one."
        )


def _next_ready(queue: deque[RunSpec], store: ResultsStore) -> RunSpec | None:
    """Take the first queued run that can start: one whose shared model has finished (runs
    whose shared model failed stay queued; the caller records them when nothing else runs)."""
    for run in list(queue):
        row = None if run.init_run is None else store.read_row(run.init_run)
        if run.init_run is None or (row is not None and row.get("status") == "ok"):
            queue.remove(run)
            return run
    return None


def _run_on_ray(
    todo: Sequence[RunSpec],
    root: Path,
    store: ResultsStore,
    summary: SweepSummary,
    address: str | None,
    max_concurrent: int | None,
    console: Any,
) -> None:
    import ray

    own_ray = not ray.is_initialized()
    local = own_ray and not address
    if own_ray:
        _register_shutdown_at_exit(ray)
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            _record_local_ray(root)
    previous = _interrupt_on_sigterm()  # ray.init sets its own; ours ends in the finally below
    try:
        # a worker that dies (killed, out of memory) is retried; execute_run never raises
        task = ray.remote(num_cpus=1, max_retries=RUN_RETRIES)(_execute_task)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = max_concurrent or max(cpus, 1)
        queue = deque(todo)
        pending: dict[Any, tuple[RunSpec, float]] = {}
        done = 0
        while queue or pending:
            while len(pending) < limit:
                run = _next_ready(queue, store)
                if run is None:
                    break
                pending[task.remote(run, str(root))] = (run, time.perf_counter())
            if not pending:  # only runs whose shared model failed are left
                for run in queue:
                    row = {**base_row(run), "error": f"its shared model {run.init_run} failed"}
                    store.write_row(row)
                    summary.failed += 1
                    summary.failed_ids.append(run.run_id)
                break
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                run, t0 = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as error:  # the worker died (out of memory, killed, ...)
                    row = {
                        **base_row(run),
                        "error": _one_line(error),
                        "wall_seconds": round(time.perf_counter() - t0, 2),
                    }
                if store.read_row(run.run_id) != row:  # a worker on a node without root
                    store.write_row(row)
                done += 1
                if row["status"] == "ok":
                    summary.ok += 1
                else:
                    summary.failed += 1
                    summary.failed_ids.append(run.run_id)
                store.rebuild_csv()
                state = "ok" if row["status"] == "ok" else f"FAILED ({row['error']})"
                running = min(len(pending) + len(queue), limit)  # after the next submissions
                console.print(
                    f"[{done}/{len(todo)} done | {running} running | "
                    f"{summary.failed} failed] {run.run_id}: {state} in {row['wall_seconds']:.0f} s"
                )
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if own_ray:
            ray.shutdown()
        if local:
            (root / RAY_SESSION_FILE).unlink(missing_ok=True)


# --------------------------------------------------------------------------- local Ray
_AT_EXIT: list[bool] = []


def _register_shutdown_at_exit(ray: Any) -> None:
    """``ray.shutdown`` at interpreter exit too (once), for exits that skip ``finally``."""
    if not _AT_EXIT:
        atexit.register(ray.shutdown)
        _AT_EXIT.append(True)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _interrupt_on_sigterm() -> Any:
    """SIGTERM raises KeyboardInterrupt (as Ctrl-C), so the driver's ``finally`` shuts Ray down."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)


def _record_local_ray(root: Path) -> None:
    """Write ``root/.ray_session.json``: which local Ray this driver started (its session
    folder and the pids of its processes), for :func:`cleanup_local_ray` after a ``kill -9``."""
    try:
        import ray._private.worker as ray_worker

        node = ray_worker._global_node
        processes = {
            kind: [info.process.pid for info in infos] for kind, infos in node.all_processes.items()
        }
        info = {
            "driver_pid": os.getpid(),
            "session_dir": node.get_session_dir_path(),
            "raylet_pids": processes.get("raylet", []),
            "pids": sorted(pid for pids in processes.values() for pid in pids),
        }
    except Exception:  # Ray's internals moved: nothing to record, nothing to clean up later
        return
    atomic_write_text(root / RAY_SESSION_FILE, json.dumps(info, indent=1))


def _proc_text(pid: int, name: str) -> str:
    try:
        return (
            Path(f"/proc/{pid}/{name}").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        )
    except OSError:
        return ""


def _uses_session(pid: int, session: str) -> bool:
    """Whether ``pid`` has a file of the Ray session folder ``session`` open (its logs)."""
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    for fd in fds:
        try:
            if os.readlink(fd).startswith(session + os.sep):
                return True
        except OSError:
            continue
    return False


def local_ray_processes(info: Mapping[str, Any]) -> list[int]:
    """Live processes of the local Ray recorded in ``info``: Ray processes that name its
    session folder on their command line or hold its log files open, or whose raylet is the
    recorded one (``RAY_RAYLET_PID``). Its agents and idle workers outlive a killed driver.
    Linux only (``/proc``); elsewhere nothing is found."""
    session = str(info.get("session_dir") or "")
    raylets = {f"RAY_RAYLET_PID={pid} " for pid in info.get("raylet_pids") or []}
    found = []
    for entry in Path("/proc").iterdir() if Path("/proc").is_dir() else []:
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        pid = int(entry.name)
        cmdline = _proc_text(pid, "cmdline")
        if "ray" not in cmdline.lower():
            continue
        if (
            (session and session in cmdline)
            or (session and _uses_session(pid, session))
            or any(r in _proc_text(pid, "environ") + " " for r in raylets)
        ):
            found.append(pid)
    return sorted(found)


def cleanup_local_ray(root: str | Path, *, grace: float = 3.0) -> int:
    """Stop what is left of the local Ray a killed driver of sweep folder ``root`` started
    (``root/.ray_session.json``): SIGTERM, then SIGKILL after ``grace`` seconds. Called under
    the folder's lock, so that driver is gone. Returns how many processes were stopped."""
    path = Path(root) / RAY_SESSION_FILE
    if not path.is_file():
        return 0
    try:
        info = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        info = {}
    pids = local_ray_processes(info) if isinstance(info, dict) else []
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(_running(pid) for pid in pids):
        time.sleep(0.1)
    for pid in pids:
        if _running(pid):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    path.unlink(missing_ok=True)
    return len(pids)


def _running(pid: int) -> bool:
    state = _proc_text(pid, "stat").split(") ")[-1][:1]
    return bool(state) and state not in ("Z", "X")


def run(args: argparse.Namespace) -> int:

    check_folder(args.folder, "-f/--folder")
    sweep = load_sweep(args.sweep_file)
    if args.dry_run:
        check_configs(sweep, build=True)
        for run, state in plan(sweep, args.folder):
            print(f"{state:8} {run.run_id}  ({run.budget} agent-steps)")
        return 0
    summary = run_sweep(
        sweep, args.folder, address=args.address, max_concurrent=args.max_concurrent
    )
    return 1 if summary.failed else 0
