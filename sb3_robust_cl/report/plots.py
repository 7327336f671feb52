"""The report's matplotlib plots (PNG beside ``report.md``): highest mastered level per
method with bootstrap CIs, success against level, the (obs, action) grid, curriculum levels
over time and training curves from TensorBoard. matplotlib is imported only by the report."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_robust_cl.report.markdown import bold, fmt_level, slug, table
from sb3_robust_cl.report.statistics import (
    EVALUABLE,
    KIND_NAMES,
    RULE_NAMES,
    bootstrap_ci,
    curriculum_history,
    highest_mastered,
    is_fixed_level,
    label_order,
    level_at,
    point_estimate,
    pooled,
    recorded_rules,
)


class ReportPlots:
    """The plotting half of :class:`~sb3_robust_cl.report.tables.Report` (needs its
    ``plt``, ``out``, ``lines`` and ``plots``)."""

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
            row = [fmt_level(o)]
            for j, a in enumerate(action):
                p, _, _ = pooled(grid.get((o, a), []))
                values[i, j] = p
                row.append("" if math.isnan(p) else bold(f"{p:.2f}", p > threshold))
            rows.append(row)
        self.lines += [
            f"(obs, action) success grid, {label} ({n_seeds} seed(s); bold: > {threshold:g}):",
            "",
            table(["obs \\ action", *map(fmt_level, action)], rows),
            "",
        ]
        plt = self.plt
        fig, ax = plt.subplots(figsize=(1.2 + 0.8 * len(action), 1.0 + 0.6 * len(obs)))
        image = ax.imshow(values, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
        ax.set_xticks(range(len(action)), [fmt_level(a) for a in action])
        ax.set_yticks(range(len(obs)), [fmt_level(o) for o in obs])
        ax.set_xlabel(KIND_NAMES["action"])
        ax.set_ylabel(KIND_NAMES["obs"])
        for i in range(len(obs)):
            for j in range(len(action)):
                if not math.isnan(values[i, j]):
                    ax.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", color="w")
        ax.set_title(f"{game}: success, {label}")
        fig.colorbar(image, ax=ax)
        self._save(fig, f"{game}_grid_obs_action_{slug(label)}.png", f"{label} grid")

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
        rules = recorded_rules(runs[runs["kinds"].isin(kinds)])
        for ax, kind in zip(axes[0], kinds):
            group = runs[runs["kinds"] == kind]
            labels = sorted(group["label"].unique(), key=label_order)
            for i, label in enumerate(labels):
                # the plot: each run's own rule; the table: both rules when the rows have them
                for rule in [None, *rules]:
                    per_seed = highest_mastered(
                        group[group["label"] == label], kind, self._threshold(), rule
                    ).values()
                    values = [0.0 if v is None else v for v in per_seed]  # none counts as 0
                    centre = point_estimate(values)
                    low, high = bootstrap_ci(values)
                    if rule is None:
                        ax.bar(i, centre, color=f"C{i}")
                        ax.errorbar(
                            i, centre, yerr=[[centre - low], [high - centre]], color="k", capsize=4
                        )
                        if rules:
                            continue
                    stat = "IQM" if len(values) >= 4 else "mean"
                    rows.append(
                        [
                            KIND_NAMES[kind],
                            label,
                            *([RULE_NAMES[rule]] if rule else []),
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
            table(
                ["noise", "method", *(["success rule"] if rules else []), "level"]
                + ["95% CI over seeds", "seeds"],
                rows,
            ),
            "",
            "A seed that mastered no level, not even 0, counts as 0 here."
            + (" The plot: each run's own rule." if rules else ""),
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
                    if e.get("role") == role and all(level_at(e, k) == 0 for k in others):
                        by_level.setdefault(round(level_at(e, kind), 10), []).append(
                            e["success_mean"]
                        )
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
                history = curriculum_history(Path(r["sweep_root"]) / r["run_dir"])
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
                fig, f"{game}_curriculum_{slug(kinds)}_{slug(label)}.png", f"{kinds} {label}"
            )

    def _training_curves(self, game: str, runs: Any) -> None:
        from tbparse import SummaryReader

        plt = self.plt
        added = False
        for kinds, group in runs.groupby("kinds"):
            fig, ax = plt.subplots(figsize=(5.5, 3.4))
            legend: dict[str, int] = {}
            for _, r in group.sort_values(["label", "seed"]).iterrows():
                tb = Path(r["sweep_root"]) / r["tensorboard_dir"] if r["tensorboard_dir"] else None
                if tb is None or not tb.is_dir():
                    continue
                scalars = SummaryReader(str(tb)).scalars
                curve = scalars[scalars["tag"] == "rollout/success_rate"]
                if curve.empty:
                    continue
                name = r["label"]
                if is_fixed_level(r["method"]):
                    name += " " + ", ".join(f"{k}={fmt_level(v)}" for k, v in r["levels"].items())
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
            self._save(fig, f"{game}_training_{slug(kinds)}.png", f"training {kinds}")
