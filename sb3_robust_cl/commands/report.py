"""``sb3-robust-cl report DIR -o OUT``: the paper's tables and plots from a sweep's results.

Writes ``OUT/report.md`` and PNG plots beside it (contents in ``docs/sweeps.md``):

- per game and kind, the paper's Table 1 form: success mean +- std at each level for the
  baseline (trained at that level) and the curriculum (its model evaluated at that level);
  reward noise as converged yes/no; the highest mastered level per method in bold;
- two kinds at once: the levels each curriculum run reached, and the (obs, action) success grid;
- bar plots of the highest mastered level per kind and method with 95% bootstrap confidence
  intervals over seeds (the mean; the interquartile mean with 4 seeds or more, as rliable);
- success against noise level per method; curriculum level against timesteps (from
  ``curriculum_state.json``); training curves read back from TensorBoard logs (tbparse).

Success mean +- std pools the evaluation episodes of every seed (the paper's "0.94 +- 0.2" is
over episodes); the confidence intervals are over seeds. matplotlib is imported only here.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_robust_cl.commands.arguments import CliError, check_folder
from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.noise.registry import KINDS as NOISE_REGISTRY
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable, get_kind
from sb3_robust_cl.run.results import load_results

__all__ = ["PAPER", "bootstrap_ci", "iqm", "write_report"]


def acts(kind: str) -> bool:
    """Whether ``kind`` acts at evaluation (the registry's word)."""
    return get_kind(kind).acts_at_evaluation


KINDS = NOISE_KINDS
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


# --------------------------------------------------------------------------- statistics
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


def pooled(evals: Sequence[dict[str, Any]]) -> tuple[float, float, int]:
    """Success mean and std over the episodes of several evaluations taken together."""
    episodes = sum(int(e["episodes"]) for e in evals)
    if episodes == 0:
        return math.nan, math.nan, 0
    p = sum(float(e["success_mean"]) * int(e["episodes"]) for e in evals) / episodes
    return p, math.sqrt(max(p * (1 - p), 0.0)), episodes


# --------------------------------------------------------------------------- helpers
#: Roles of a run's evaluations that tell how its final model does at a level: a baseline's
#: at its own level ("fixed"), the others' at their levels and on the grid.
FINAL_ROLES = {
    "baseline": ("fixed",),
    "baseline_scratch": ("fixed",),
    "curriculum": ("grid", "mastered"),
    "randomisation": ("grid", "randomised"),
}


def method_label(row: Any) -> str:
    method = row["method"]
    if method == "baseline":
        return "baseline"
    if method == "baseline_scratch":
        return "baseline (from scratch)"
    if method == "randomisation":
        return "domain randomisation"
    if str(row.get("run_id", "")).split("-curriculum-")[-1].startswith("ramp-"):
        return "linear ramp"
    return "curriculum + SkipAhead" if row["skip_ahead"] is True else "curriculum"


def is_fixed_level(method: str) -> bool:
    """Baselines train at one fixed level per run."""
    return method in ("baseline", "baseline_scratch")


def _fmt(level: float) -> str:
    return format(float(level), "g")


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _bold(text: str, on: bool) -> str:
    return f"**{text}**" if on else text


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")


def _evals_at(row: Any, kind_levels: dict[str, float], roles: Sequence[str]) -> list[dict]:
    """Evaluations of ``row`` at exactly these levels (the kinds that act at evaluation;
    those not given at 0)."""
    want = {**dict.fromkeys(EVALUABLE, 0.0), **kind_levels}
    return [
        e
        for e in row["evaluations"] or []
        if e.get("role") in roles
        and all(math.isclose(_at(e, k), level, abs_tol=1e-9) for k, level in want.items())
    ]


def _at(evaluation: Mapping[str, Any], kind: str) -> float:
    """The level of ``kind`` an evaluation was at (0 when its row predates the kind)."""
    return float(evaluation.get(f"noise_{kind}", 0.0))


def _cell(evals: Sequence[dict[str, Any]]) -> tuple[str, float]:
    """``mean +- std`` over the pooled episodes, with ``n`` = the seeds that evaluated there
    (each evaluation carries its run's ``seed``)."""
    p, sd, _ = pooled(evals)
    if math.isnan(p):
        return "", math.nan
    n_seeds = len({e.get("seed") for e in evals})
    seeds = f" (n={n_seeds})" if n_seeds > 1 else ""
    return f"{p:.2f} +- {sd:.2f}{seeds}", p


def _with_seed(row: Any, evals: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{**e, "seed": int(row["seed"])} for e in evals]


def _yes_no(flags: Sequence[bool]) -> tuple[str, bool]:
    if not flags:
        return "", False
    yes = sum(bool(f) for f in flags)
    passed = yes * 2 >= len(flags) and yes > 0
    text = "yes" if passed else "no"
    return (f"{text} ({yes}/{len(flags)})" if len(flags) > 1 else text), passed


def highest_mastered(group: Any, kind: str, threshold: float = 0.9) -> dict[int, float | None]:
    """Per seed, the highest level of ``kind`` whose final evaluation beats ``threshold``
    (``None`` when none did, not even 0): a baseline's at its own level; a curriculum's or
    randomised model's at each level it was evaluated at. Reward noise does not act at
    evaluation: a reward level counts when the run trained there (a baseline at that level,
    a curriculum that reached it) and its noise-free final evaluation succeeds."""
    out: dict[int, float | None] = {}
    for seed, runs in group.groupby("seed"):
        levels: list[float] = []
        for _, r in runs.iterrows():
            method = r["method"]
            if is_fixed_level(method) or not acts(kind):
                if not r["converged"]:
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
                    and all(_at(e, k) == 0 for k in other)
                    and float(e["success_mean"]) > threshold
                ):
                    levels.append(_at(e, kind))
        out[int(seed)] = max(levels, default=None)
    return out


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
    have = {(r["seed"], r["kinds"]) for r in shared}
    copies = []
    for kinds in runs["kinds"].unique():
        for row in shared:
            if (row["seed"], kinds) not in have:
                copy = row.copy()
                copy["kinds"] = kinds
                copy["levels"] = {k: 0.0 for k in kinds.split("+")}
                copies.append(copy)
                have.add((row["seed"], kinds))
    if not copies:
        return runs
    return pd.concat([runs, pd.DataFrame(copies)], ignore_index=True)


# --------------------------------------------------------------------------- the report
class _Report:
    def __init__(self, root: Path, out: Path) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self.plt = plt
        self.root, self.out = root, out
        frame = load_results(root)
        self.all = frame
        ok = frame[frame["status"] == "ok"]
        self.pretrain = ok[ok["method"] == "pretrain"]
        self.ok = ok[ok["method"] != "pretrain"].copy()
        self.ok["label"] = [method_label(r) for _, r in self.ok.iterrows()]
        self.lines: list[str] = []
        self.plots: list[str] = []

    # ------------------------------------------------------------------ assembly
    def write(self) -> Path:
        name = self._sweep_name()
        frame, ok = self.all, self.ok
        n_ok = int((frame["status"] == "ok").sum())  # the shared noise-free models included
        self.lines += [
            f"# Sweep report: {name}",
            "",
            f"Results: `{self.root}`. Runs: {len(frame)} ({n_ok} ok, "
            f"{len(frame) - n_ok} failed). Seeds: {', '.join(map(str, sorted(ok['seed'].unique())))}."
            f" Mastered: success > {self._threshold():g}. Wall time of all runs: "
            f"{_duration(frame['wall_seconds'].sum())} (summed over runs).",
            "",
            "Success is mean +- std over the final-evaluation episodes of all seeds together "
            "(n: the seeds that have the cell); baseline cells are runs trained at that level, "
            "curriculum and domain-randomisation cells are that method's final model evaluated "
            "at that level. Final evaluations are seeded apart from every training and "
            "curriculum-evaluation seed. Reward noise never acts at evaluation: a reward level "
            "is *converged* when the noise-free evaluation succeeds. *Mastered* means one "
            "thing in every table: the final evaluation beats the threshold (bold: the highest "
            "such level per method; *highest mastered per seed* and the bar plot likewise). "
            "The curriculum's own verdict (its smaller, confirmed evaluations during training) "
            "is the separate *declared* row.",
            "",
        ]
        if len(self.pretrain):
            shared = ", ".join(
                f"seed {int(r['seed'])} {r['success_mean']:.3f} ({int(r['timesteps']):,} agent-steps)"
                for _, r in self.pretrain.sort_values("seed").iterrows()
            )
            self.lines += [
                "The runs of a seed (except *baseline (from scratch)*) continue from one shared "
                f"noise-free model trained for that seed; its final success: {shared}.",
                "",
            ]
        held, total = masteries_that_hold(ok)
        if total:
            self.lines += [
                f"Declared masteries that hold in the final evaluation: {held} of {total} "
                f"({held / total:.0%}).",
                "",
            ]
        steps = ok.groupby("label")["timesteps"].agg(["mean", "min", "max"])
        if len(steps):
            self.lines += [
                "Agent-steps used per run: "
                + "; ".join(
                    f"{label} {_range(r['min'], r['max'])}" for label, r in steps.iterrows()
                )
                + ".",
                "",
            ]
        budgets = ok.groupby("label")["budget"].agg(["min", "max"])
        if len(budgets):
            self.lines.append(
                "Budgets (agent-steps per run): "
                + "; ".join(
                    f"{label} {_range(r['min'], r['max'])}" for label, r in budgets.iterrows()
                )
                + "."
            )
            self.lines.append("")
        for game in sorted(ok["game"].unique()):
            self._game(game)
        self._failures()
        path = self.out / "report.md"
        path.write_text("\n".join(self.lines).rstrip() + "\n")
        return path

    def _sweep_name(self) -> str:
        import yaml

        sweep = self.root / "sweep.yml"
        if sweep.is_file():
            data = yaml.safe_load(sweep.read_text()) or {}
            if isinstance(data, dict) and data.get("name"):
                return str(data["name"])
        return self.root.name

    def _threshold(self) -> float:
        values = self.all["threshold"].dropna()
        return float(values.iloc[0]) if len(values) else 0.9

    def _game(self, game: str) -> None:
        spec = get_game(game)
        runs = share_noise_free(self.ok[self.ok["game"] == game])
        self.lines += [f"## {spec.paper_name} (`{game}`)", ""]
        single = [k for k in KINDS if (runs["kinds"] == k).any()]
        for kind in single:
            self._single_kind(game, kind, runs[runs["kinds"] == kind])
        if single:
            self._bar_plot(game, runs, single)
        pairs = sorted({k for k in runs["kinds"] if "+" in k})
        if pairs:
            self.lines += ["### Two kinds at once", ""]
            for kinds in pairs:
                self._pair(game, kinds, runs[runs["kinds"] == kinds])
        self._curriculum_plots(game, runs)
        self._training_curves(game, runs)

    # ------------------------------------------------------------------ single kinds
    def _single_kind(self, game: str, kind: str, runs: Any) -> None:
        threshold = self._threshold()
        labels = sorted(runs["label"].unique(), key=_label_order)
        levels = set()
        for _, row in runs.iterrows():
            if is_fixed_level(row["method"]):
                levels.add(round(row["levels"][kind], 10))
            elif not acts(kind):
                mastered = (row["mastered"] or {}).get(kind)
                if row["method"] == "randomisation":
                    mastered = row["levels"][kind][1]
                if mastered is not None:
                    levels.add(round(mastered, 10))
            else:
                levels.update(
                    round(_at(e, kind), 10)
                    for e in row["evaluations"] or []
                    if e.get("role") in FINAL_ROLES[row["method"]]
                )
        levels = sorted(levels)
        cells: dict[str, list[tuple[str, bool]]] = {}
        for label in labels:
            group = runs[runs["label"] == label]
            column = []
            for level in levels:
                column.append(self._level_cell(group, kind, level, threshold))
            cells[label] = column
        best = {
            label: max((lv for lv, (_, m) in zip(levels, col) if m), default=None)
            for label, col in cells.items()
        }
        rows = []
        for i, level in enumerate(levels):
            row = [_fmt(level)]
            for label in labels:
                text, mastered = cells[label][i]
                row.append(_bold(text, mastered and best[label] == level) if text else "")
            rows.append(row)
        mastered_row = ["highest mastered per seed"]
        declared_row = ["declared by the curriculum per seed"]
        for label in labels:
            group = runs[runs["label"] == label]
            per_seed = highest_mastered(group, kind, threshold)
            mastered_row.append(
                ", ".join("none" if v is None else _fmt(v) for v in per_seed.values())
            )
            declared = declared_masteries(group, kind) if label.startswith("curriculum") else {}
            declared_row.append(
                ", ".join("none" if v is None else _fmt(v) for v in declared.values())
            )
        rows.append(mastered_row)
        if any(label.startswith("curriculum") for label in labels):
            rows.append(declared_row)
        self.lines += [
            f"### {KIND_NAMES[kind]}",
            "",
            _table([f"{kind} level", *labels], rows),
            "",
        ]
        paper = PAPER.get((game, kind))
        ours = ", ".join(
            f"{label} {'none' if best[label] is None else _fmt(best[label])}" for label in labels
        )
        line = f"Highest mastered here: {ours}."
        if paper:
            line += (
                f" Paper (MADDPG-family learner): baseline {paper[0]:g}, lookahead CL {paper[1]:g}."
            )
        self.lines += [line, ""]
        if acts(kind):
            self._success_plot(game, kind, runs, labels)

    def _level_cell(self, group: Any, kind: str, level: float, threshold: float) -> tuple:
        if group.empty:
            return "", False
        method = group["method"].iloc[0]
        if is_fixed_level(method):
            at = group[[math.isclose(r[kind], level, abs_tol=1e-9) for r in group["levels"]]]
            if at.empty:
                return "", False
            if not acts(kind):  # converged yes/no, and the noise-free success it rests on
                text, passed = _yes_no(list(at["converged"]))
                evals = [
                    e for _, r in at.iterrows() for e in _with_seed(r, _evals_at(r, {}, ["fixed"]))
                ]
                success, _ = _cell(evals)
                return (f"{text}: {success}" if success else text), passed
            evals = [
                e
                for _, r in at.iterrows()
                for e in _with_seed(r, _evals_at(r, {kind: level}, ["fixed"]))
            ]
            text, p = _cell(evals)
            return text, bool(p > threshold)
        if not acts(kind):  # reached that level in training, and the final evaluation succeeds
            flags = []
            for _, r in group.iterrows():
                if method == "randomisation":
                    reached = r["levels"][kind][1]
                else:
                    reached = (r["mastered"] or {}).get(kind)
                if reached is not None and reached >= level:  # 0 is a level
                    flags.append(bool(r["converged"]))
                else:
                    flags.append(False)
            return _yes_no(flags)
        evals = []
        grid_role, point_role = FINAL_ROLES[method]
        for _, r in group.iterrows():  # the grid evaluation, else the one at its own level
            at = _evals_at(r, {kind: level}, [grid_role]) or _evals_at(
                r, {kind: level}, [point_role]
            )
            evals += _with_seed(r, at)
        text, p = _cell(evals)
        return text, bool(p > threshold)

    # ------------------------------------------------------------------ pairs
    def _pair(self, game: str, kinds: str, runs: Any) -> None:
        threshold = self._threshold()
        names = kinds.split("+")
        self.lines += [f"#### {' + '.join(KIND_NAMES[k] for k in names)}", ""]
        curriculum = runs[runs["method"] == "curriculum"]
        if len(curriculum):
            rows = []
            for _, r in curriculum.sort_values(["label", "seed"]).iterrows():
                mastered = r["mastered"] or {}
                rows.append(
                    [
                        r["label"],
                        str(r["seed"]),
                        *["none" if mastered.get(k) is None else _fmt(mastered[k]) for k in names],
                        f"{r['success_mean']:.2f} +- {r['success_std']:.2f}",
                        f"{int(r['timesteps']):,}",
                    ]
                )
            self.lines += [
                "Levels the curriculum reached (one model robust to both):",
                "",
                _table(
                    [
                        "method",
                        "seed",
                        *[f"{k} reached" for k in names],
                        "success at the reached levels",
                        "agent-steps",
                    ],
                    rows,
                ),
                "",
            ]
        if set(names) == {"obs", "action"}:
            for label in sorted(runs["label"].unique(), key=_label_order):
                group = runs[runs["label"] == label]
                role = ["fixed"] if label.startswith("baseline") else ["grid"]
                grid: dict[tuple[float, float], list[dict]] = {}
                for _, r in group.iterrows():
                    for e in r["evaluations"] or []:
                        if e.get("role") in role:
                            key = (round(_at(e, "obs"), 10), round(_at(e, "action"), 10))
                            grid.setdefault(key, []).append(e)
                if grid:
                    self._grid(game, label, grid, threshold, len(group["seed"].unique()))
        elif runs["method"].eq("baseline").any():
            base = runs[runs["method"] == "baseline"]
            rows = []
            for _, r in base.sort_values("seed").iterrows():
                rows.append(
                    [
                        *[_fmt(r["levels"][k]) for k in names],
                        str(r["seed"]),
                        f"{r['success_mean']:.2f} +- {r['success_std']:.2f}",
                        "yes" if r["converged"] else "no",
                    ]
                )
            self.lines += [
                "Baseline trained at both levels:",
                "",
                _table([*names, "seed", "success", "mastered"], rows),
                "",
            ]

    def _grid(
        self,
        game: str,
        label: str,
        grid: dict[tuple[float, float], list[dict]],
        threshold: float,
        n_seeds: int,
    ) -> None:
        obs = sorted({k[0] for k in grid})
        action = sorted({k[1] for k in grid})
        values = np.full((len(obs), len(action)), np.nan)
        rows = []
        for i, o in enumerate(obs):
            row = [_fmt(o)]
            for j, a in enumerate(action):
                p, _, _ = pooled(grid.get((o, a), []))
                values[i, j] = p
                row.append("" if math.isnan(p) else _bold(f"{p:.2f}", p > threshold))
            rows.append(row)
        self.lines += [
            f"(obs, action) success grid, {label} ({n_seeds} seed(s); bold: > {threshold:g}):",
            "",
            _table(["obs \\ action", *map(_fmt, action)], rows),
            "",
        ]
        plt = self.plt
        fig, ax = plt.subplots(figsize=(1.2 + 0.8 * len(action), 1.0 + 0.6 * len(obs)))
        image = ax.imshow(values, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
        ax.set_xticks(range(len(action)), [_fmt(a) for a in action])
        ax.set_yticks(range(len(obs)), [_fmt(o) for o in obs])
        ax.set_xlabel("action noise nu")
        ax.set_ylabel("observation noise mu")
        for i in range(len(obs)):
            for j in range(len(action)):
                if not math.isnan(values[i, j]):
                    ax.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", color="w")
        ax.set_title(f"{game}: success, {label}")
        fig.colorbar(image, ax=ax)
        self._save(fig, f"{game}_grid_obs_action_{_slug(label)}.png", f"{label} grid")

    # ------------------------------------------------------------------ plots
    def _save(self, fig: Any, name: str, caption: str) -> None:
        fig.tight_layout()
        fig.savefig(self.out / name, dpi=90)
        self.plt.close(fig)
        self.plots.append(name)
        self.lines += [f"![{caption}]({name})", ""]

    def _bar_plot(self, game: str, runs: Any, kinds: Sequence[str]) -> None:
        plt = self.plt
        fig, axes = plt.subplots(1, len(kinds), figsize=(3.6 * len(kinds), 3.2), squeeze=False)
        rows = []
        for ax, kind in zip(axes[0], kinds):
            group = runs[runs["kinds"] == kind]
            labels = sorted(group["label"].unique(), key=_label_order)
            for i, label in enumerate(labels):
                per_seed = highest_mastered(
                    group[group["label"] == label], kind, self._threshold()
                ).values()
                values = [0.0 if v is None else v for v in per_seed]  # none counts as 0
                centre = point_estimate(values)
                low, high = bootstrap_ci(values)
                ax.bar(i, centre, color=f"C{i}")
                ax.errorbar(i, centre, yerr=[[centre - low], [high - centre]], color="k", capsize=4)
                stat = "IQM" if len(values) >= 4 else "mean"
                rows.append(
                    [
                        KIND_NAMES[kind],
                        label,
                        f"{centre:.3g} ({stat})",
                        f"[{low:.3g}, {high:.3g}]",
                        str(len(values)),
                    ]
                )
            ax.set_xticks(range(len(labels)), [lb.replace(" + ", "\n+ ") for lb in labels])
            ax.set_title(KIND_NAMES[kind])
            ax.set_ylabel("highest mastered level")
        fig.suptitle(f"{game}: highest mastered level, 95% bootstrap CI over seeds")
        self.lines += [
            "### Highest mastered level",
            "",
            _table(["noise", "method", "level", "95% CI over seeds", "seeds"], rows),
            "",
            "A seed that mastered no level, not even 0, counts as 0 here.",
            "",
        ]
        self._save(fig, f"{game}_highest_mastered.png", "highest mastered level")

    def _success_plot(self, game: str, kind: str, runs: Any, labels: Sequence[str]) -> None:
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5, 3.4))
        for i, label in enumerate(labels):
            group = runs[runs["label"] == label]
            role = "fixed" if label.startswith("baseline") else "grid"
            by_level: dict[float, list[float]] = {}
            for _, r in group.iterrows():
                for e in r["evaluations"] or []:
                    others = [k for k in EVALUABLE if k != kind]
                    if e.get("role") == role and all(_at(e, k) == 0 for k in others):
                        by_level.setdefault(round(_at(e, kind), 10), []).append(e["success_mean"])
            if not by_level:
                continue
            xs = sorted(by_level)
            ys = [float(np.mean(by_level[x])) for x in xs]
            cis = [bootstrap_ci(by_level[x], np.mean) for x in xs]
            ax.errorbar(
                xs,
                ys,
                yerr=[[y - c[0] for y, c in zip(ys, cis)], [c[1] - y for y, c in zip(ys, cis)]],
                marker="o",
                capsize=3,
                label=label,
                color=f"C{i}",
            )
        ax.axhline(self._threshold(), color="grey", linestyle=":", label="threshold")
        ax.set_xlabel(f"{KIND_NAMES[kind]} (evaluation level)")
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize="small")
        ax.set_title(f"{game}: success against {kind} noise")
        self._save(fig, f"{game}_{kind}_success.png", f"success against {kind} noise")

    def _curriculum_plots(self, game: str, runs: Any) -> None:
        curriculum = runs[runs["method"] == "curriculum"]
        if curriculum.empty:
            return
        plt = self.plt
        added = False
        for (kinds, label), group in curriculum.groupby(["kinds", "label"]):
            names = kinds.split("+")
            fig, axes = plt.subplots(
                1, len(names), figsize=(max(5.5, 4.2 * len(names)), 3.4), squeeze=False
            )
            drawn = False
            for _, r in group.sort_values("seed").iterrows():
                history = _history(self.root / r["run_dir"])
                if not history:
                    continue
                for ax, kind in zip(axes[0], names):
                    points = [(0, history[0]["levels"].get(kind, 0.0))]
                    points += [(h["timesteps"], h["levels"].get(kind, 0.0)) for h in history]
                    xs, ys = zip(*points)
                    ax.step(xs, ys, where="post", label=f"seed {r['seed']}")
                    drawn = True
            if not drawn:
                plt.close(fig)
                continue
            for ax, kind in zip(axes[0], names):
                ax.set_xlabel("agent-steps")
                ax.set_ylabel(f"{kind} level")
                ax.legend(fontsize="small")
            fig.suptitle(
                f"{game}: curriculum level against timesteps\n{kinds} ({label})", fontsize=10
            )
            if not added:
                self.lines += ["### Curriculum level against timesteps", ""]
                added = True
            self._save(
                fig, f"{game}_curriculum_{_slug(kinds)}_{_slug(label)}.png", f"{kinds} {label}"
            )

    def _training_curves(self, game: str, runs: Any) -> None:
        from tbparse import SummaryReader

        plt = self.plt
        added = False
        for kinds, group in runs.groupby("kinds"):
            fig, ax = plt.subplots(figsize=(5.5, 3.4))
            legend: dict[str, int] = {}
            for _, r in group.sort_values(["label", "seed"]).iterrows():
                tb = self.root / r["tensorboard_dir"] if r["tensorboard_dir"] else None
                if tb is None or not tb.is_dir():
                    continue
                scalars = SummaryReader(str(tb)).scalars
                curve = scalars[scalars["tag"] == "rollout/success_rate"]
                if curve.empty:
                    continue
                name = r["label"]
                if is_fixed_level(r["method"]):
                    name += " " + ", ".join(f"{k}={_fmt(v)}" for k, v in r["levels"].items())
                first = name not in legend
                color = legend.setdefault(name, len(legend))
                ax.plot(
                    curve["step"],
                    curve["value"],
                    color=f"C{color % 10}",
                    alpha=0.8,
                    label=name if first else None,
                )
            if not legend:
                plt.close(fig)
                continue
            ax.set_xlabel("agent-steps")
            ax.set_ylabel("rollout/success_rate")
            ax.set_ylim(-0.02, 1.02)
            ax.legend(fontsize="x-small")
            ax.set_title(f"{game}: training success, {kinds} (TensorBoard)")
            if not added:
                self.lines += ["### Training curves (TensorBoard, `rollout/success_rate`)", ""]
                added = True
            self._save(fig, f"{game}_training_{_slug(kinds)}.png", f"training {kinds}")

    def _failures(self) -> None:
        failed = self.all[self.all["status"] != "ok"]
        if failed.empty:
            return
        rows = [[r["run_id"], str(r["error"]).replace("|", "/")] for _, r in failed.iterrows()]
        self.lines += [
            "## Failed runs",
            "",
            "Re-running the same `sweep` command retries them.",
            "",
            _table(["run", "error"], rows),
            "",
        ]


def _label_order(label: str) -> tuple[int, str]:
    return (0 if label.startswith("baseline") else 1, label)


def _range(low: Any, high: Any) -> str:
    return f"{int(low):,}" if low == high else f"{int(low):,}-{int(high):,}"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _history(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "curriculum" / "curriculum_state.json"
    if not path.is_file():
        return []
    state = json.loads(path.read_text())
    return list(state.get("schedule", {}).get("state", {}).get("history", []))


def write_report(root: str | Path, out: str | Path) -> Path:
    """Write ``out/report.md`` and its PNG plots from the sweep folder ``root``.

    :raises ValueError: when ``root`` holds no results.
    """
    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise ValueError(f"sweep folder {str(root)!r} not found")
    out.mkdir(parents=True, exist_ok=True)
    return _Report(root, out).write()


def run(args: argparse.Namespace) -> int:
    """``report.md`` and its plots are made in a temporary folder inside OUT, then each file
    is fsynced and renamed into OUT: a reader never sees half a report file."""

    if not Path(args.folder).is_dir():
        raise CliError(f"report: sweep folder {args.folder!r} not found")
    out = check_folder(args.output, "-o/--output")
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        write_report(args.folder, staging)
        for path in sorted(staging.iterdir()):
            if path.is_file():
                with open(path, "rb") as handle:
                    os.fsync(handle.fileno())
                os.replace(path, out / path.name)
        dir_fd = os.open(out, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if made and not any(out.iterdir()):
            out.rmdir()
        raise
    shutil.rmtree(staging, ignore_errors=True)
    print(f"written: {out / 'report.md'}")
    return 0
