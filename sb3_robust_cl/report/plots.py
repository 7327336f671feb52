"""The report's matplotlib plots (PNG beside ``report.md``): highest mastered level per
method with bootstrap CIs, success against level, the (obs, action) grid, curriculum levels
over time and training curves from TensorBoard. matplotlib is imported only by the report."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.noise.levels import format_level
from sb3_robust_cl.report.figures import figure_key
from sb3_robust_cl.report.markdown import bold, slug, table
from sb3_robust_cl.report.statistics import (
    KIND_NAMES,
    RULE_NAMES,
    curriculum_history,
    is_fixed_level,
    label_order,
    pooled,
    recorded_rules,
)

#: What a kind's level is, on a plot's axis (the tables keep the paper's symbols).
AXIS_NAMES = {
    "obs": "observation noise level (std)",
    "action": "action noise level (std)",
    "reward": "reward noise level (std)",
    "dynamics": "dynamics noise level (spread)",
}
#: A kind in a plot's title.
NOISE_NAMES = {
    "obs": "observation noise",
    "action": "action noise",
    "reward": "reward noise",
    "dynamics": "dynamics noise",
}
#: A 95% CI's cell when one seed gives no spread to resample (not "[x, x]").
NO_INTERVAL = "1 seed: no interval"
#: Line styles one after the other, so that equal lines stay visible: markers, dashes.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
DASHES = ("-", "--", "-.", ":")


def steps_tick(value: float, _position: Any = None) -> str:
    """An agent-steps tick: ``300k``, ``1.5M`` (full numbers overlap)."""
    for size, unit in ((1e6, "M"), (1e3, "k")):
        if abs(value) >= size:
            return f"{value / size:g}{unit}"
    return f"{value:g}"


def line_style(i: int) -> dict[str, Any]:
    """Colour, marker and dash pattern of the ``i``-th line of a plot."""
    return {
        "color": f"C{i % 10}",
        "marker": MARKERS[i % len(MARKERS)],
        "linestyle": DASHES[i % len(DASHES)],
    }


def game_title(game: str) -> str:
    """A game's name in a plot's title: the paper's ("Cooperative Navigation")."""
    return get_game(game).paper_name


def kinds_title(kinds: str) -> str:
    """``"obs+action"`` as ``"observation + action noise"``."""
    names = [NOISE_NAMES[k].removesuffix(" noise") for k in kinds.split("+")]
    return " + ".join(names) + " noise"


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
            row = [format_level(o)]
            for j, a in enumerate(action):
                p, _, _ = pooled(grid.get((o, a), []))
                values[i, j] = p
                row.append("" if math.isnan(p) else bold(f"{p:.2f}", p > threshold))
            rows.append(row)
        self.lines += [
            f"(obs, action) success grid, {label} ({n_seeds} seed(s); bold: > {threshold:g}):",
            "",
            table(["obs \\ action", *map(format_level, action)], rows),
            "",
        ]
        plt = self.plt
        fig, ax = plt.subplots(figsize=(1.2 + 0.8 * len(action), 1.0 + 0.6 * len(obs)))
        image = ax.imshow(values, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
        ax.set_xticks(range(len(action)), [format_level(a) for a in action])
        ax.set_yticks(range(len(obs)), [format_level(o) for o in obs])
        ax.set_xlabel(AXIS_NAMES["action"])
        ax.set_ylabel(AXIS_NAMES["obs"])
        for i in range(len(obs)):
            for j in range(len(action)):
                if not math.isnan(values[i, j]):
                    ax.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", color="w")
        ax.set_title(f"{game_title(game)}: success, {label}")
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
        intervals = False  # some method has the 2 seeds an interval needs
        rules = recorded_rules(runs[runs["kinds"].isin(kinds)])
        for ax, kind in zip(axes[0], kinds):
            group = runs[runs["kinds"] == kind]
            labels = sorted(group["label"].unique(), key=label_order)
            for i, label in enumerate(labels):
                # the plot: each run's own rule; the table: both rules when the rows have them
                for rule in [None, *rules]:
                    centre, low, high, n_seeds = self._summary(
                        group[group["label"] == label], game, kind, label, rule
                    )
                    interval = n_seeds >= 2  # one seed has no spread to resample
                    intervals |= interval
                    if rule is None:
                        ax.bar(i, centre, color=f"C{i}")
                        if interval:
                            ax.errorbar(
                                i,
                                centre,
                                yerr=[[centre - low], [high - centre]],
                                color="k",
                                capsize=4,
                            )
                        if rules:
                            continue
                    stat = "IQM" if n_seeds >= 4 else "mean"
                    key = figure_key(game, kind, label, stat.lower(), rule)
                    rows.append(
                        [
                            KIND_NAMES[kind],
                            label,
                            *([RULE_NAMES[rule]] if rule else []),
                            f"{self.figure(key, f'{centre:.3g}')} ({stat})",
                            self.figure(
                                figure_key(game, kind, label, "ci", rule),
                                f"[{low:.3g}, {high:.3g}]" if interval else NO_INTERVAL,
                            ),
                            str(n_seeds),
                        ]
                    )
            ax.set_xticks(range(len(labels)), [lb.replace(" + ", "\n+ ") for lb in labels])
            ax.set_title(NOISE_NAMES[kind])
            ax.set_ylabel("highest mastered level (" + AXIS_NAMES[kind].rsplit("(", 1)[1])
        over = "95% bootstrap CI over seeds" if intervals else NO_INTERVAL
        fig.suptitle(f"{game_title(game)}: highest mastered level ({over})")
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

    def _success_plot(
        self, game: str, kind: str, series: dict[str, list[tuple[float, float, float]]]
    ) -> None:
        """Success against the level of ``kind``, one line per method: the table's cells,
        ``(level, mean, std)`` over the pooled final-evaluation episodes; the error bars are
        the table's +- std, cut at 0 and 1. The methods' points are shifted slightly sideways
        (and each has its marker and dashes) so that equal values stay visible."""
        plt = self.plt
        fig, ax = plt.subplots(figsize=(5.2, 3.6))
        levels = sorted({x for points in series.values() for x, _, _ in points})
        width = (levels[-1] - levels[0]) if len(levels) > 1 else 1.0
        drawn = [label for label, points in series.items() if points]
        for i, label in enumerate(series):
            points = series[label]
            if not points:
                continue
            shift = (drawn.index(label) - (len(drawn) - 1) / 2) * 0.012 * width
            xs = [x + shift for x, _, _ in points]
            ys = [p for _, p, _ in points]
            low = [p - max(p - sd, 0.0) for _, p, sd in points]
            high = [min(p + sd, 1.0) - p for _, p, sd in points]
            ax.errorbar(
                xs, ys, yerr=[low, high], capsize=3, label=label, alpha=0.9, **line_style(i)
            )
        ax.axhline(self._threshold(), color="grey", linestyle=":", label="threshold")
        ax.set_xlabel(AXIS_NAMES[kind])
        ax.set_ylabel("success rate (final evaluation)")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize="small")
        ax.set_title(f"{game_title(game)}: success against {NOISE_NAMES[kind]}", fontsize=10)
        self.lines += [
            "The plot: the table's cells, error bars +- std over episodes (cut at 0 and 1); "
            "the methods' points are shifted slightly sideways so equal ones stay visible.",
            "",
        ]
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
            n_seeds = 0
            for _, r in group.sort_values("seed").iterrows():
                history = curriculum_history(Path(r["sweep_root"]) / r["run_dir"])
                if not history:
                    continue
                style = line_style(n_seeds)
                width = max(1.0, 3.0 - 0.6 * n_seeds)
                n_seeds += 1
                for ax, kind in zip(axes[0], names):
                    points = [(0, history[0]["levels"].get(kind, 0.0))]
                    points += [(h["timesteps"], h["levels"].get(kind, 0.0)) for h in history]
                    xs, ys = zip(*points)
                    # the earlier seeds drawn wider, so a later one on top leaves them visible
                    ax.step(
                        xs,
                        ys,
                        where="post",
                        label=f"seed {r['seed']}",
                        linewidth=width,
                        markersize=5,
                        **style,
                    )
                    drawn = True
            if not drawn:
                plt.close(fig)
                continue
            for ax, kind in zip(axes[0], names):
                ax.set_xlabel("agent-steps")
                ax.xaxis.set_major_formatter(steps_tick)
                ax.set_ylabel(AXIS_NAMES[kind])
                ax.legend(fontsize="small")
            fig.suptitle(
                f"{game_title(game)}: curriculum level against agent-steps\n"
                f"{kinds_title(kinds)}, {label}",
                fontsize=10,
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
                if scalars.empty or "tag" not in scalars:  # no scalars logged (yet): no curve
                    continue
                curve = scalars[scalars["tag"] == "rollout/success_rate"]
                if curve.empty:
                    continue
                name = r["label"]
                if is_fixed_level(r["method"]):
                    name += " " + ", ".join(
                        f"{k}={format_level(v)}" for k, v in r["levels"].items()
                    )
                first = name not in legend
                index = legend.setdefault(name, len(legend))
                ax.plot(
                    curve["step"],
                    curve["value"],
                    alpha=0.8,
                    label=name if first else None,
                    markevery=max(1, len(curve) // 8),
                    markersize=4,
                    **line_style(index),
                )
            if not legend:
                plt.close(fig)
                continue
            ax.set_xlabel("agent-steps")
            ax.set_ylabel("training success rate")
            ax.set_ylim(-0.02, 1.02)
            ax.legend(fontsize="x-small")
            ax.xaxis.set_major_formatter(steps_tick)
            ax.set_title(
                f"{game_title(game)}: training success rate\n{kinds_title(kinds)} runs", fontsize=10
            )
            if not added:
                self.lines += ["### Training curves (TensorBoard, `rollout/success_rate`)", ""]
                added = True
            self._save(fig, f"{game}_training_{slug(kinds)}.png", f"training {kinds}")
