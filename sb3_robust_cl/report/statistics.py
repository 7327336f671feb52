"""What the report computes from a sweep's rows: statistics over seeds (bootstrap
confidence intervals, the interquartile mean), which level each method mastered and which
declared masteries hold, and the evaluations a table cell pools."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_cl_callbacks import STATE_FILE
from sb3_robust_cl.noise.registry import KINDS as NOISE_REGISTRY
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable, get_kind
from sb3_robust_cl.run.layout import CURRICULUM_DIR


def acts(kind: str) -> bool:
    """Whether ``kind`` acts at evaluation (the registry's word)."""
    return get_kind(kind).acts_at_evaluation


KIND_NAMES = {name: kind.label for name, kind in NOISE_REGISTRY.items()}


#: The kinds an evaluation can be at (the others never act at evaluation).
EVALUABLE = tuple(evaluable(dict.fromkeys(NOISE_KINDS)))


#: Highest level mastered in the paper (Agrawal et al. 2023, Table 1): (baseline, lookahead CL).
PAPER = {
    ("simple_spread_v3", "reward"): (9, 47),
    ("simple_spread_v3", "obs"): (0.5, 1.1),
    ("simple_spread_v3", "action"): (2.0, 2.2),
    ("simple_push_v3", "reward"): (40, 43),
    ("simple_push_v3", "obs"): (0.9, 2.5),
    ("simple_push_v3", "action"): (2.0, 3.1),
}


N_BOOT = 2000


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (rliable's aggregate)."""
    x = np.sort(np.asarray(values, dtype=float))
    k = int(len(x) * 0.25)
    return float(x[k : len(x) - k].mean())


def point_estimate(values: Sequence[float]) -> float:
    """IQM with 4 values or more, else the mean."""
    return iqm(values) if len(values) >= 4 else float(np.mean(values))


def bootstrap_ci(
    values: Sequence[float],
    statistic: Callable[[Sequence[float]], float] = point_estimate,
    *,
    n_boot: int = N_BOOT,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over ``values`` (resampled with a seeded
    Generator). One value gives a zero-width interval."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    samples = rng.choice(x, size=(n_boot, len(x)), replace=True)
    stats = np.array([statistic(s) for s in samples])
    alpha = (1 - confidence) / 2
    low, high = np.quantile(stats, [alpha, 1 - alpha])
    return float(low), float(high)


def pooled(evals: Sequence[dict[str, Any]], rule: str | None = None) -> tuple[float, float, int]:
    """Success mean and std over the episodes of several evaluations taken together (under
    ``rule``, :func:`success_of`; evaluations without it are left out)."""
    evals = [e for e in evals if success_of(e, rule) is not None]
    episodes = sum(int(e["episodes"]) for e in evals)
    if episodes == 0:
        return math.nan, math.nan, 0
    p = sum(float(success_of(e, rule)) * int(e["episodes"]) for e in evals) / episodes
    return p, math.sqrt(max(p * (1 - p), 0.0)), episodes


#: Roles of a run's evaluations that tell how its final model does at a level: a baseline's
#: at its own level ("fixed"), the others' at their levels and on the grid.
FINAL_ROLES = {
    "baseline": ("fixed",),
    "baseline_scratch": ("fixed",),
    "curriculum": ("grid", "mastered"),
    "randomisation": ("grid", "randomised"),
}


#: The role of each method's evaluation at its own levels (the row's ``success_mean``).
POINT_ROLES = {
    "baseline": "fixed",
    "baseline_scratch": "fixed",
    "curriculum": "mastered",
    "randomisation": "randomised",
}
#: The success rules a row's evaluations may record beside the run's own (``success_mean``).
RULES = ("held", "any")
RULE_NAMES = {"held": "held", "any": "any-step (the paper's)"}
#: A rule's name inside a method's label.
RULE_WORDS = {"any": "any-step"}


def success_of(evaluation: Mapping[str, Any], rule: str | None = None) -> float | None:
    """An evaluation's success under ``rule`` (``None``: the run's own rule, ``success_mean``);
    ``None`` when the evaluation did not record that rule (rows from before both rules)."""
    value = evaluation.get("success_mean" if rule is None else f"success_{rule}_mean")
    return None if value is None else float(value)


def recorded_rules(runs: Any) -> list[str]:
    """The rules of :data:`RULES` that every evaluation of ``runs`` recorded (none for rows
    from before both rules were recorded)."""
    evals = [e for _, r in runs.iterrows() for e in r["evaluations"] or []]
    return [rule for rule in RULES if evals and all(success_of(e, rule) is not None for e in evals)]


def run_rule(row: Any) -> str:
    """The run's own success rule (its ``success_mean``): the row's, else the held default."""
    rule = row.get("success_rule") if hasattr(row, "get") else None
    if isinstance(rule, str) and rule:
        return rule
    spec = row.get("spec") if hasattr(row, "get") else None
    env_kwargs = (spec or {}).get("env_kwargs") or {} if isinstance(spec, dict) else {}
    return str(env_kwargs.get("success_rule", "held"))


def selection_of(row: Any) -> str:
    """Which model the run returned: the row's ``selection``; rows from before the setting
    mean the old rule (a curriculum its last confirmed model, other methods their final one)."""
    value = row.get("selection") if hasattr(row, "get") else None
    if isinstance(value, str) and value:
        return value
    return "confirmed" if row["method"] == "curriculum" else "final"


def converged_by(row: Any, rule: str | None, threshold: float) -> bool:
    """Whether the run's evaluation at its own levels beats ``threshold`` under ``rule``
    (``None``: the row's ``converged``, its own rule)."""
    if rule is None:
        return bool(row["converged"])
    for e in row["evaluations"] or []:
        if e.get("role") == POINT_ROLES.get(row["method"]):
            value = success_of(e, rule)
            return value is not None and value > threshold
    return False


def method_label(row: Any) -> str:
    method = row["method"]
    if method == "baseline":
        return "baseline"
    if method == "baseline_scratch":
        return "baseline (from scratch)"
    if method == "randomisation":
        return "domain randomisation"
    if str(row.get("run_id", "")).split("-curriculum-")[-1].startswith("ramp-"):
        label = "linear ramp"
    else:
        label = "curriculum + SkipAhead" if row["skip_ahead"] is True else "curriculum"
    # a curriculum deciding by another rule than its sweep's is another method (its run id
    # carries the rule: ``...-skip-any-seed0``)
    rule = run_rule(row)
    if str(row.get("run_id", "")).endswith(f"-{rule}-seed{int(row['seed'])}"):
        return f"{label} ({RULE_WORDS.get(rule, rule)} rule)"
    return label


def is_fixed_level(method: str) -> bool:
    """Baselines train at one fixed level per run."""
    return method in ("baseline", "baseline_scratch")


def evals_at(row: Any, kind_levels: dict[str, float], roles: Sequence[str]) -> list[dict]:
    """Evaluations of ``row`` at exactly these levels (the kinds that act at evaluation;
    those not given at 0)."""
    want = {**dict.fromkeys(EVALUABLE, 0.0), **kind_levels}
    return [
        e
        for e in row["evaluations"] or []
        if e.get("role") in roles
        and all(math.isclose(level_at(e, k), level, abs_tol=1e-9) for k, level in want.items())
    ]


def level_at(evaluation: Mapping[str, Any], kind: str) -> float:
    """The level of ``kind`` an evaluation was at (0 when its row predates the kind)."""
    return float(evaluation.get(f"noise_{kind}", 0.0))


def with_seed(row: Any, evals: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{**e, "seed": int(row["seed"])} for e in evals]


def highest_mastered(
    group: Any, kind: str, threshold: float = 0.9, rule: str | None = None
) -> dict[int, float | None]:
    """Per seed, the highest level of ``kind`` whose final evaluation beats ``threshold``
    (``None`` when none did, not even 0): a baseline's at its own level; a curriculum's or
    randomised model's at each level it was evaluated at. Reward noise does not act at
    evaluation: a reward level counts when the run trained there (a baseline at that level,
    a curriculum that reached it) and its noise-free final evaluation succeeds.

    :param rule: the success rule (``"held"``, ``"any"``) read from the evaluations; ``None``:
        the run's own (``success_mean``, ``converged``)."""
    out: dict[int, float | None] = {}
    for seed, runs in group.groupby("seed"):
        levels: list[float] = []
        for _, r in runs.iterrows():
            method = r["method"]
            if is_fixed_level(method) or not acts(kind):
                if not converged_by(r, rule, threshold):
                    continue
                if is_fixed_level(method):
                    levels.append(float((r["levels"] or {}).get(kind, 0.0)))
                elif method == "curriculum":
                    reached = (r["mastered"] or {}).get(kind)
                    if reached is not None:
                        levels.append(float(reached))
                elif method == "randomisation":
                    levels.append(float((r["levels"] or {}).get(kind, [0, 0])[1]))
                continue
            for e in r["evaluations"] or []:
                other = [k for k in EVALUABLE if k != kind]
                if (
                    e.get("role") in FINAL_ROLES[method]
                    and all(level_at(e, k) == 0 for k in other)
                    and (success_of(e, rule) or 0.0) > threshold
                ):
                    levels.append(level_at(e, kind))
        out[int(seed)] = max(levels, default=None)
    return out


def highest_summary(per_seed: Mapping[int, float | None]) -> tuple[float, float, float, int]:
    """Each seed's highest mastered level (:func:`highest_mastered`; a seed that mastered
    nothing counts as 0) over seeds: the IQM with 4 seeds or more (else the mean), its 95%
    bootstrap interval, and the number of seeds."""
    values = [0.0 if v is None else v for v in per_seed.values()]
    low, high = bootstrap_ci(values)
    return point_estimate(values), low, high, len(values)


def paired_difference(
    per_seed: Mapping[int, float | None], other: Mapping[int, float | None]
) -> tuple[dict[int, float], float, float, float]:
    """Seed by seed, one method's number minus another's (a highest mastered level, or a
    success), over the seeds both have (a seed that mastered nothing, None, counts as 0): the
    differences by seed, their mean and its 95% bootstrap interval over seeds. The runs of a
    seed start from the same shared model, so the difference is the like-for-like one; the
    mean, not the IQM, since the seeds in common are few."""
    seeds = sorted(set(per_seed) & set(other))
    differences = {s: (per_seed[s] or 0.0) - (other[s] or 0.0) for s in seeds}
    values = list(differences.values())
    low, high = bootstrap_ci(values, lambda x: float(np.mean(x)))
    return differences, float(np.mean(values)) if values else math.nan, low, high


def final_success(row: Any, kind: str, level: float, rule: str | None = None) -> float | None:
    """One run's final-model success at ``level`` of ``kind`` (the other evaluable kinds at
    0) under ``rule``, or None when the run has no such evaluation. A fixed-level run is
    evaluated at its own level only. Reward noise does not act at evaluation, so for reward
    ``level`` is not read: the number is the run's noise-free final evaluation at its own
    levels, and the caller pairs runs at the same level (:func:`trained_at`)."""
    method = row["method"]
    at = {kind: level} if acts(kind) else {}
    if is_fixed_level(method):
        evals = evals_at(row, at, ["fixed"])
    else:
        grid_role, point_role = FINAL_ROLES[method]
        evals = (evals_at(row, at, [grid_role]) if at else []) or evals_at(row, at, [point_role])
    p = pooled(evals, rule)[0]
    return None if math.isnan(p) else p


def trained_at(row: Any, kind: str) -> float | None:
    """The level of ``kind`` a baseline trained at, or the top ``L`` of a randomisation run's
    range ``[0, L]`` (None for other methods, and for a range that does not start at 0: it is
    no ladder's step)."""
    level = (row["levels"] or {}).get(kind, 0.0)
    if is_fixed_level(row["method"]):
        return float(level)
    if row["method"] == "randomisation" and isinstance(level, (list, tuple)):
        return float(level[-1]) if float(level[0]) == 0.0 else None
    return None


def declared_masteries(group: Any, kind: str) -> dict[int, float | None]:
    """Per seed, the level the curriculum itself declared mastered (its own evaluations)."""
    return {
        int(r["seed"]): (r["mastered"] or {}).get(kind)
        for _, r in group.sort_values("seed").iterrows()
    }


def masteries_that_hold(runs: Any) -> tuple[int, int]:
    """Of the curriculum's declared masteries (one per run and evaluable kind), how many its
    final evaluation at the declared levels confirms (success above the threshold)."""
    held = total = 0
    for _, r in runs[runs["method"] == "curriculum"].iterrows():
        mastered = r["mastered"] or {}
        if not mastered or all(v is None for v in mastered.values()):
            continue
        total += 1
        held += bool(r["converged"])
    return held, total


def share_noise_free(runs: Any) -> Any:
    """``runs`` with the noise-free baseline of each seed also filed under every other kind
    (and pair) of the sweep: training with all noise at 0 is one run, level 0 of every table."""
    import pandas as pd

    def noise_free(row: Any) -> bool:
        return is_fixed_level(row["method"]) and not any((row["levels"] or {}).values())

    shared = [r for _, r in runs.iterrows() if noise_free(r)]
    if not shared:
        return runs
    # per method too: a from-scratch baseline at 0 is a run of its own, not the shared one
    have = {(r["seed"], r["kinds"], r["method"]) for r in shared}
    copies = []
    for kinds in runs["kinds"].unique():
        for row in shared:
            if (row["seed"], kinds, row["method"]) not in have:
                copy = row.copy()
                copy["kinds"] = kinds
                copy["levels"] = {k: 0.0 for k in kinds.split("+")}
                copies.append(copy)
                have.add((row["seed"], kinds, row["method"]))
    if not copies:
        return runs
    return pd.concat([runs, pd.DataFrame(copies)], ignore_index=True)


def label_order(label: str) -> tuple[int, str]:
    return (0 if label.startswith("baseline") else 1, label)


def curriculum_history(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / CURRICULUM_DIR / STATE_FILE
    if not path.is_file():
        return []
    try:
        state = json.loads(path.read_text())
        history = state.get("schedule", {}).get("state", {}).get("history", [])
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError) as error:
        raise ValueError(f"{str(path)!r} is not a curriculum state: {error}") from None
    if not isinstance(history, list) or not all(
        isinstance(event, dict) and isinstance(event.get("levels"), dict) for event in history
    ):
        raise ValueError(f"{str(path)!r}: its history must be a list of evaluations with levels")
    return list(history)
