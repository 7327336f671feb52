"""Sweep files (``zoo_configs/sweeps/*.yml``, format in ``docs/sweeps.md``): games, methods,
seeds, budgets and evaluation settings, validated and expanded into :class:`RunSpec` s whose
ids depend only on the grid (game, method, kinds, levels, SkipAhead, seed), so running the
same sweep again skips the runs already finished.

Example::

    sweep = load_sweep("zoo_configs/sweeps/smoke.yml")
    print(len(sweep.runs), sweep.runs[0].run_id)
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from decimal import Decimal
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.registry import DEFAULT_ALGORITHM, can_probe, schedule_class
from sb3_cl_callbacks.settings import SETTINGS
from sb3_robust_cl.config.checks import suggest
from sb3_robust_cl.config.zoo import read_yaml_mapping
from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.envs.games.success import SUCCESS_RULES
from sb3_robust_cl.noise.levels import check_level, format_level
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable, get_kind

__all__ = ["METHODS", "SELECTIONS", "RunSpec", "Sweep", "ladder", "load_sweep", "parse_sweep"]

#: bounds on what a sweep file can ask for (a file may be crafted; a real sweep is far smaller)
MAX_SEEDS = 100
#: what a run id (a folder and a file name) and a sweep's name may hold
RUN_ID = re.compile(r"[A-Za-z0-9_.+-]{1,200}")
MAX_RUNS = 20_000


METHODS = ("baseline", "curriculum", "randomisation", "baseline_scratch")


#: Which model a run returns, the same rule for every method (``selection:``): ``final``, the
#: model as trained when the budget is spent. (Rows from before the setting mean the old rule:
#: a curriculum its last confirmed model, every other method its final one.)
SELECTIONS = ("final",)


#: At most this many levels in one ladder (``{start, step, stop}``).
MAX_RUNGS = 200
LADDER_KEYS = ("start", "step", "stop")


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
    "selection",
    "skip_after_failed_levels",
)


GAME_KEYS = ("budget", "env_kwargs", "hyperparams")


BASELINE_KEYS = ("budget", "levels", "pairs", "seeds")


RANDOMISATION_KEYS = ("budget", "levels", "seeds")


PRETRAIN_KEYS = ("budget",)


#: A sweep's `methods.curriculum` keys: budgets in agent-steps (the sweep turns them into the
#: callback's patience), steps, limits, evaluation levels, and the settings a sweep lets vary (the
#: threshold is the sweep's own, `restore_at_end` follows `selection`).
SWEEP_CURRICULUM_KEYS = (
    "budget",
    "budget_per_kind",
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
    "confirm_z",
    "train_on",
    "success_rule",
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
    threshold: float = SETTINGS["threshold"].default
    init_run: str | None = None  # the run (a shared noise-free model) this one starts from
    selection: str = "final"  # which model the run returns (SELECTIONS), for every method

    def __post_init__(self) -> None:
        # the id names the run's folder (runs/<run_id>) and its row (rows/<run_id>.json)
        if not RUN_ID.fullmatch(self.run_id) or ".." in self.run_id:
            raise ValueError(
                f"run id {self.run_id!r} is not a plain file name (letters, digits, '_.+-'): "
                "a run's folder must stay inside the sweep folder"
            )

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
    #: skip a fixed level of a baseline or randomisation ladder once this many levels right
    #: below it failed on every seed (``skip_after_failed_levels``); None: run every level
    skip_after_failed_levels: int | None = None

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
    return get_kind(name, f"`{where}`").name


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


def _decimal(value: Any, where: str) -> Decimal:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"`{where}` must be a finite number, got {value!r}")
    return Decimal(repr(value))  # the number as written (0.05, not 0.05000000000000000277)


def ladder(value: Mapping[str, Any], where: str = "ladder") -> list[float]:
    """The levels ``start, start + step, ..., stop`` of a ladder ``{start, step, stop}``
    (``start`` defaults to 0; ``stop`` included and on the ladder), computed in decimal, so
    ``{start: 0.0, step: 0.05, stop: 0.5}`` gives exactly 0.0, 0.05, ..., 0.5.

    :raises ValueError: for unknown keys, a missing ``step``/``stop``, ``step <= 0``,
        ``stop < start``, a ``stop`` off the ladder, or more than :data:`MAX_RUNGS` levels.
    """
    _check_keys(value, LADDER_KEYS, f"the ladder `{where}`")
    for key in ("step", "stop"):
        if key not in value:
            raise ValueError(
                f"the ladder `{where}` has no `{key}`: write {{start: 0.0, step: 0.05, stop: 0.5}}"
            )
    start = _decimal(value.get("start", 0.0), f"{where}.start")
    step = _decimal(value["step"], f"{where}.step")
    stop = _decimal(value["stop"], f"{where}.stop")
    if step <= 0:
        raise ValueError(f"`{where}.step` must be > 0, got {value['step']!r}")
    if stop < start:
        raise ValueError(
            f"`{where}.stop` must be >= its start {format(start, 'f')}, got {value['stop']!r}"
        )
    if (stop - start) / step > 10**6:  # before divmod, which a huge quotient breaks
        raise ValueError(
            f"the ladder `{where}` has more than {MAX_RUNGS} levels ({value['stop']!r} in steps "
            f"of {value['step']!r}): take a larger step or split the sweep"
        )
    rungs, off = divmod(stop - start, step)
    if off:
        last = start + rungs * step
        raise ValueError(
            f"`{where}.stop` {value['stop']!r} is not on the ladder (start + k * step): it would "
            f"end at {format(last, 'f')}; give stop: {format(last, 'f')} or "
            f"{format(last + step, 'f')}"
        )
    if rungs + 1 > MAX_RUNGS:
        raise ValueError(
            f"the ladder `{where}` has {int(rungs) + 1} levels, more than {MAX_RUNGS}: "
            "take a larger step or split the sweep"
        )
    return [float(start + k * step) for k in range(int(rungs) + 1)]


def _level_list(value: Any, where: str, kind: str) -> list[float]:
    """A non-empty list of distinct levels of ``kind`` (or a ladder ``{start, step, stop}``
    that makes one), each checked by the one level check."""
    hint = (
        "write a non-empty list of noise levels >= 0, e.g. [0.0, 0.1, 0.2], or a ladder "
        "{start: 0.0, step: 0.1, stop: 0.2}"
    )
    if isinstance(value, Mapping):
        value = ladder(value, where)
    if not isinstance(value, list) or not value:
        raise ValueError(f"`{where}` must be a list of levels: {hint}; got {value!r}")
    levels = []
    for item in value:
        if isinstance(item, str):  # a level in a sweep file is a number, not text
            raise ValueError(f"`{where}` has a bad level {item!r}: {hint}")
        try:
            levels.append(round(check_level(kind, item, where), 10))
        except ValueError as error:
            raise ValueError(f"`{where}` has a bad level {item!r}: {error}") from None
    if len(set(levels)) != len(levels):
        duplicate = next(x for x in levels if levels.count(x) > 1)
        raise ValueError(f"`{where}` lists level {duplicate:g} twice")
    return levels


def _levels_by_kind(value: Any, where: str) -> dict[str, list[float]]:
    block = _mapping(value, where)
    return {
        _kind(k, where): _level_list(v, f"{where}.{k}", _kind(k, where)) for k, v in block.items()
    }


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


@dataclass
class _Cell:
    """One game and seed of the grid: what every method's runs there share."""

    game: str
    seed: int
    hyperparams: dict[str, Any]
    env_kwargs: dict[str, Any]
    common: dict[str, Any]  # algo, conf_file, threshold, episodes, selection
    budgets: tuple[Any, Any]  # the game's and the sweep's budget (None when not given)
    init_run: str | None = None  # the shared noise-free model the methods start from

    def budget(self, block: Mapping[str, Any], name: str) -> int:
        """A run's budget: the method's, else the game's, else the sweep's."""
        value = block.get(
            "budget", self.budgets[0] if self.budgets[0] is not None else self.budgets[1]
        )
        if value is None:
            raise ValueError(
                f"no budget for {name} on {self.game}: set `budget` (agent-steps per run)"
            )
        return _count(value, "budget" if "budget" not in block else f"methods.{name}.budget")

    def run(self, **fields: Any) -> RunSpec:
        fields.setdefault("init_run", self.init_run)
        fields.setdefault("env_kwargs", self.env_kwargs)
        return RunSpec(
            game=self.game,
            seed=self.seed,
            hyperparams=self.hyperparams,
            **self.common,
            **fields,
        )

    @property
    def success_rule(self) -> str:
        """The success rule the cell's runs use (the sweep's or game's ``env_kwargs``)."""
        return str(self.env_kwargs.get("success_rule", "held"))


def _parse_fixed(block: Mapping[str, Any], name: str, _: Any) -> dict[str, Any]:
    return {
        "name": name,
        "block": block,
        "levels": _levels_by_kind(block.get("levels"), f"methods.{name}.levels"),
        "pairs": _pairs(block.get("pairs")),
        "from_shared": name == "baseline",  # baseline_scratch starts from scratch
    }


def _expand_fixed(method: Mapping[str, Any], cell: _Cell) -> list[RunSpec]:
    """A baseline: one run per kind and level (the other kinds at 0), and per pair cell."""
    name = method["name"]
    grid = [{k: v} for k, levels in method["levels"].items() for v in levels]
    for pair in method["pairs"]:
        (k1, l1), (k2, l2) = pair.items()
        grid += [{k1: a, k2: b} for a in l1 for b in l2]
    # Every kind at 0 is the same noise-free training: run it once (the report shares it with
    # every kind's table).
    noise_free = [g for g in grid if not any(g.values())]
    grid = [g for g in grid if any(g.values()) or g is noise_free[0]]
    out = []
    for levels in grid:
        tag = "-".join(f"{k}{format_level(v)}" for k, v in levels.items())
        out.append(
            cell.run(
                run_id=f"{cell.game}-{name}-{tag}-seed{cell.seed}",
                method=name,
                kinds=tuple(levels),
                budget=cell.budget(method["block"], name),
                levels=dict(levels),
                init_run=cell.init_run if method["from_shared"] else None,
            )
        )
    return out


def _parse_randomisation(
    block: Mapping[str, Any], name: str, base_levels: Mapping[str, list[float]]
) -> dict[str, Any]:
    levels = _levels_by_kind(block.get("levels"), "methods.randomisation.levels")
    return {"block": block, "levels": levels, "base_levels": base_levels}


def _expand_randomisation(method: Mapping[str, Any], cell: _Cell) -> list[RunSpec]:
    """Domain randomisation: one run per kind and top ``L``, levels drawn from ``[0, L]``."""
    out = []
    for kind, tops in method["levels"].items():
        for top in tops:
            out.append(
                cell.run(
                    run_id=f"{cell.game}-randomisation-{kind}0-{format_level(top)}-seed{cell.seed}",
                    method="randomisation",
                    kinds=(kind,),
                    budget=cell.budget(method["block"], "randomisation"),
                    levels={kind: [0.0, top]},
                    # one top: also evaluated at the baseline's levels; a ladder of tops is its
                    # own curve (each run at its own L)
                    eval_levels=(
                        {kind: method["base_levels"].get(kind) or [top]}
                        if get_kind(kind).acts_at_evaluation and len(tops) == 1
                        else {}
                    ),
                )
            )
    return out


def _parse_curriculum(
    block: Mapping[str, Any], name: str, base_levels: Mapping[str, list[float]]
) -> dict[str, Any]:
    return {**_curriculum_block(block, base_levels), "raw": block}


def _expand_curriculum(method: Mapping[str, Any], cell: _Cell) -> list[RunSpec]:
    """The curriculum: one run per kind set (and SkipAhead setting, when it can probe; and
    success rule it decides by, when ``success_rule`` lists several)."""
    algorithm = method["block"].get("algorithm", DEFAULT_ALGORITHM)
    probes = can_probe(algorithm)
    raw = method["raw"]
    out = []
    variants = [
        (kinds, skip, rule)
        for kinds in method["kinds"]
        for skip in (
            list(method["skip_ahead"])
            if probes and any(get_kind(k).acts_at_evaluation for k in kinds)
            else [None]
        )
        for rule in method["success_rules"] or [cell.success_rule]
    ]
    for kinds, skip, rule in variants:
        evaluable = [k for k in kinds if get_kind(k).acts_at_evaluation]
        tag = ("" if algorithm == DEFAULT_ALGORITHM else f"{algorithm}-") + "+".join(kinds)
        if skip is not None:
            tag += "-skip" if skip else "-noskip"
        env_kwargs = cell.env_kwargs
        if rule != cell.success_rule:  # the curriculum decides by another rule
            tag += f"-{rule}"
            env_kwargs = {**cell.env_kwargs, "success_rule": rule}
        budget = (
            _count(raw["budget_per_kind"], "methods.curriculum.budget_per_kind") * len(kinds)
            if "budget_per_kind" in raw
            else cell.budget(raw, "curriculum")
        )
        out.append(
            cell.run(
                run_id=f"{cell.game}-curriculum-{tag}-seed{cell.seed}",
                method="curriculum",
                kinds=kinds,
                budget=budget,
                skip_ahead=skip,
                env_kwargs=env_kwargs,
                curriculum={
                    **method["block"],
                    "kinds": {k: method["kind_specs"][k] for k in kinds},
                },
                eval_levels={
                    k: method["eval_levels"][k] for k in evaluable if k in method["eval_levels"]
                },
            )
        )
    return out


@dataclass(frozen=True)
class _Method:
    """A method of a sweep file: how its block is read, and how it expands into runs."""

    parse: Callable[[Mapping[str, Any], str, Mapping[str, list[float]]], Any]
    expand: Callable[[Any, _Cell], list[RunSpec]]


#: The sweep methods, in the order their runs are made for each game and seed. Adding a
#: method is one row here, its two functions, and its name in :data:`METHODS`.
METHOD_TABLE: dict[str, _Method] = {
    "baseline": _Method(_parse_fixed, _expand_fixed),
    "baseline_scratch": _Method(_parse_fixed, _expand_fixed),
    "randomisation": _Method(_parse_randomisation, _expand_randomisation),
    "curriculum": _Method(_parse_curriculum, _expand_curriculum),
}


@dataclass(frozen=True)
class _SweepSettings:
    """The sweep file's top level, validated: what every run of the grid shares."""

    name: str
    algo: str
    conf_file: str | None
    threshold: float
    eval_episodes: int
    grid_episodes: int
    selection: str
    hyperparams: dict[str, Any]
    env_kwargs: dict[str, Any]
    games: dict[str, dict[str, Any]]
    seeds: list[int]
    budget: Any
    pretrain_budget: int | None
    skip_after_failed_levels: int | None

    @classmethod
    def read(
        cls, data: Mapping[str, Any], base_dir: str | Path, default_name: str
    ) -> _SweepSettings:
        _check_keys(data, SWEEP_KEYS, "the sweep file")
        conf_file = data.get("conf_file")
        if conf_file is not None:
            conf_path = Path(conf_file)
            conf_file = str(conf_path if conf_path.is_absolute() else Path(base_dir) / conf_path)
        threshold = SETTINGS["threshold"].check(  # the callback's own rule: in (0, 1)
            data.get("threshold", SETTINGS["threshold"].default), "threshold"
        )
        eval_episodes = _count(data.get("eval_episodes", 100), "eval_episodes")
        hyperparams = _mapping(data.get("hyperparams"), "hyperparams")
        _check_reserved(hyperparams, "hyperparams")
        settings = dict(
            algo=str(data.get("algo", "ppo")).lower(),
            conf_file=conf_file,
            threshold=threshold,
            eval_episodes=eval_episodes,
            grid_episodes=_count(data.get("grid_episodes", eval_episodes), "grid_episodes"),
            hyperparams=hyperparams,
            env_kwargs=_mapping(data.get("env_kwargs"), "env_kwargs"),
            selection=_selection(data.get("selection", "final")),
            games=_games(data.get("games")),
            seeds=_seeds(data.get("seeds")),
            budget=data.get("budget"),
        )
        pretrain = _mapping(data.get("pretrain"), "pretrain")
        _check_keys(pretrain, PRETRAIN_KEYS, "pretrain")
        if data.get("pretrain") is not None and "budget" not in pretrain:
            raise ValueError(
                "`pretrain` needs a budget: agent-steps of the shared noise-free model"
            )
        skip_after = data.get("skip_after_failed_levels")
        name = str(data.get("name") or default_name)
        if not RUN_ID.fullmatch(name) or ".." in name:
            raise ValueError(
                f"`name` {name!r} must be a plain name (letters, digits, '_.+-', at most 200)"
            )
        return cls(
            name=name,
            pretrain_budget=_count(pretrain["budget"], "pretrain.budget") if pretrain else None,
            skip_after_failed_levels=(
                None if skip_after is None else _count(skip_after, "skip_after_failed_levels")
            ),
            **settings,
        )

    def cell(self, game: str, seed: int) -> _Cell:
        """What the runs of ``game`` and ``seed`` share."""
        game_block = self.games[game]
        return _Cell(
            game=game,
            seed=seed,
            hyperparams={**self.hyperparams, **game_block["hyperparams"]},
            env_kwargs={**self.env_kwargs, **game_block["env_kwargs"]},
            common=dict(
                algo=self.algo,
                conf_file=self.conf_file,
                threshold=self.threshold,
                eval_episodes=self.eval_episodes,
                grid_episodes=self.grid_episodes,
                selection=self.selection,
            ),
            budgets=(game_block.get("budget"), self.budget),
        )


def _seeds(value: Any) -> list[int]:
    """The sweep's seeds: a non-empty list of distinct integers in ``[0, 2**31)``."""
    if not isinstance(value, list) or not value:
        raise ValueError(f"`seeds` must be a non-empty list of integers, got {value!r}")
    if len(value) > MAX_SEEDS:
        raise ValueError(
            f"`seeds` lists {len(value)} seeds, more than {MAX_SEEDS}: split the sweep"
        )
    for seed in value:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise ValueError(f"`seeds` must be integers in [0, 2**31), got {seed!r}")
    if len(set(value)) != len(value):
        twice = sorted({s for s in value if value.count(s) > 1})
        raise ValueError(f"`seeds` lists {twice} more than once: give each seed once")
    return list(value)


#: The keys each method's block may have.
METHOD_KEYS = {
    "baseline": BASELINE_KEYS,
    "baseline_scratch": BASELINE_KEYS,
    "randomisation": RANDOMISATION_KEYS,
    "curriculum": SWEEP_CURRICULUM_KEYS,
}


def _method_blocks(methods: Any) -> dict[str, dict[str, Any]]:
    """The blocks of the methods the file names, each checked for its keys and its content
    (every method of :data:`METHOD_TABLE` has a block: an empty one when not named)."""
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
    blocks = {name: _mapping(methods.get(name), f"methods.{name}") for name in METHOD_KEYS}
    for name, keys in METHOD_KEYS.items():
        _check_keys(blocks[name], keys, f"methods.{name}")
    for name in ("baseline", "baseline_scratch"):
        if name in methods and not (blocks[name].get("levels") or blocks[name].get("pairs")):
            raise ValueError(f"`methods.{name}` has no levels: give levels: {{obs: [0.0, 0.1]}}")
    if "randomisation" in methods and not blocks["randomisation"].get("levels"):
        raise ValueError(
            "`methods.randomisation` has no levels: give levels: {obs: [0.5]} "
            "(each run trains with levels drawn from [0, L])"
        )
    curriculum = blocks["curriculum"]
    if "curriculum" in methods and not curriculum.get("kinds"):
        raise ValueError("`methods.curriculum` has no kinds: give kinds: [obs, [obs, action]]")
    if "budget" in curriculum and "budget_per_kind" in curriculum:
        raise ValueError(
            "give `methods.curriculum.budget` or `budget_per_kind`, not both (budget_per_kind: "
            "a run over n kinds at once gets n times it)"
        )
    return blocks


def parse_sweep(
    data: Mapping[str, Any], *, base_dir: str | Path = ".", default_name: str = "sweep"
) -> Sweep:
    """Validate the sweep mapping ``data`` and expand its grid into runs: for each seed and
    game, the shared model (with ``pretrain``), then each method's runs in the table's order."""
    settings = _SweepSettings.read(data, base_dir, default_name)
    methods = data.get("methods")
    blocks = _method_blocks(methods)
    method_seeds = {
        name: _method_seeds(blocks[name].get("seeds"), settings.seeds, name)
        for name in ("baseline", "baseline_scratch", "randomisation")
        if name in methods
    }
    base_levels = _levels_by_kind(blocks["baseline"].get("levels"), "methods.baseline.levels")
    parsed = {
        name: method.parse(blocks[name], name, base_levels)
        for name, method in METHOD_TABLE.items()
        if name in methods
    }
    runs: list[RunSpec] = []
    for seed in settings.seeds:
        for game in settings.games:
            cell = settings.cell(game, seed)
            if settings.pretrain_budget is not None:
                cell.init_run = f"{game}-pretrain-seed{seed}"
                runs.append(
                    cell.run(
                        run_id=cell.init_run,
                        method="pretrain",
                        kinds=(),
                        budget=settings.pretrain_budget,
                        init_run=None,
                    )
                )
            for name, method_settings in parsed.items():  # in the table's order
                if seed in method_seeds.get(name, settings.seeds):
                    runs += METHOD_TABLE[name].expand(method_settings, cell)
    if not runs:
        raise ValueError("the grid is empty: no runs to make")
    seen: dict[str, RunSpec] = {}
    for run in runs:
        if run.run_id in seen:  # a repeated entry, or levels that print the same
            raise ValueError(
                f"two runs of the sweep would be {run.run_id!r} (levels "
                f"{seen[run.run_id].levels} and {run.levels}): each run needs its own id; remove "
                "the repeated entry or levels closer than 6 significant digits"
            )
        seen[run.run_id] = run
    if len(runs) > MAX_RUNS:
        raise ValueError(f"the grid has {len(runs)} runs, more than {MAX_RUNS}: split the sweep")
    # the long from-scratch baselines last: the side-by-side methods of each seed finish first
    runs.sort(key=lambda run: run.method == "baseline_scratch")
    return Sweep(
        name=settings.name,
        path=None,
        runs=runs,
        skip_after_failed_levels=settings.skip_after_failed_levels,
    )


def _method_seeds(value: Any, seeds: Sequence[int], method: str) -> list[int]:
    """A method's own seeds: a subset of the sweep's (default: all of them)."""
    if value is None:
        return list(seeds)
    if (
        not isinstance(value, list)
        or not value
        or any(isinstance(s, bool) or s not in seeds for s in value)
    ):
        raise ValueError(
            f"`methods.{method}.seeds` must be a non-empty list of the sweep's seeds {list(seeds)}, "
            f"got {value!r}"
        )
    return list(dict.fromkeys(value))


def _selection(value: Any) -> str:
    if value == "confirmed":
        raise ValueError(
            "`selection: confirmed` is not available yet: baselines and domain randomisation "
            "have no confirmation to select their model by, and one rule must hold for every "
            "method; use `selection: final` (a curriculum's last confirmed model is evaluated "
            "beside its final one, role mastered_confirmed_model)"
        )
    if value not in SELECTIONS:
        raise ValueError(
            f"`selection` must be one of {', '.join(SELECTIONS)}, got {value!r}: which model "
            "every method returns (final: the model when the budget is spent)"
        )
    return str(value)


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


def _sweep_lookahead_keys(
    block: Mapping[str, Any], kinds: Sequence[Sequence[str]], kind_specs: dict[str, dict]
) -> dict[str, Any]:
    """The lookahead's own keys of a sweep's curriculum block: none beyond the common ones."""
    if block.get("targets") or "ramp_steps" in block or "warmup_steps" in block:
        raise ValueError(
            "`methods.curriculum.targets`, `ramp_steps` and `warmup_steps` belong to "
            "`algorithm: ramp`: remove them or set the algorithm"
        )
    return {}


def _sweep_ramp_keys(
    block: Mapping[str, Any], kinds: Sequence[Sequence[str]], kind_specs: dict[str, dict]
) -> dict[str, Any]:
    """The linear ramp's keys of a sweep's curriculum block: its steps, and each kind's
    target (into ``kind_specs``)."""
    targets = _mapping(block.get("targets"), "methods.curriculum.targets")
    out: dict[str, Any] = {"algorithm": "ramp"}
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
    return out


#: How each algorithm of ``sb3_cl_callbacks.SCHEDULES`` reads its keys of a sweep's block.
_SWEEP_ALGORITHM_BLOCKS = {DEFAULT_ALGORITHM: _sweep_lookahead_keys, "ramp": _sweep_ramp_keys}


def _curriculum_block(block: Mapping[str, Any], base_levels: Mapping[str, list[float]]) -> dict:
    kinds = _curriculum_kinds(block.get("kinds"))
    steps = _mapping(block.get("steps"), "methods.curriculum.steps")
    limits = _mapping(block.get("limits"), "methods.curriculum.limits")
    kind_specs: dict[str, dict[str, float]] = {}
    for k in NOISE_KINDS:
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
    algorithm = block.get("algorithm", DEFAULT_ALGORITHM)
    schedule_class(algorithm)  # an unknown name: "did you mean ...?"
    out.update(_SWEEP_ALGORITHM_BLOCKS[algorithm](block, kinds, kind_specs))
    for key in ("eval_freq", "n_eval_episodes", "probe_episodes", "patience"):
        if key in block:
            out[key] = _count(block[key], f"methods.curriculum.{key}")
    if "deterministic" in block:
        out["deterministic"] = _bools(block["deterministic"], "methods.curriculum.deterministic")[0]
    if "confirm_episodes" in block:
        out["confirm_episodes"] = _count(
            block["confirm_episodes"], "methods.curriculum.confirm_episodes"
        )
    if "confirm_z" in block:
        out["confirm_z"] = _number(
            block["confirm_z"], "methods.curriculum.confirm_z", positive=True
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
        "eval_levels": eval_levels,
        "success_rules": _success_rules(block.get("success_rule")),
    }


def _success_rules(value: Any) -> list[str]:
    """The rules the curriculum decides by (``methods.curriculum.success_rule``: one or a
    list, each its own run); empty: the sweep's own rule."""
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    if not items or any(item not in SUCCESS_RULES for item in items):
        raise ValueError(
            f"`methods.curriculum.success_rule` must be one of {list(SUCCESS_RULES)} or a list "
            f"of them, got {value!r}"
        )
    return list(dict.fromkeys(items))
