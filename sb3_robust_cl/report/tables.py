"""The report's markdown: the paper's Table 1 and Table 2 forms per game and kind, the
pairs, the failures; the plots come from :class:`~sb3_robust_cl.report.plots.ReportPlots`,
the seed-by-seed comparisons from :class:`~sb3_robust_cl.report.seed_pairs.SeedComparisons`."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.noise.levels import format_level
from sb3_robust_cl.noise.registry import NOISE_KINDS
from sb3_robust_cl.report.figures import FIGURES_FILE, Figures, figure_key
from sb3_robust_cl.report.markdown import (
    bold,
    cell,
    duration,
    escape,
    span,
    table,
    yes_no,
)
from sb3_robust_cl.report.plots import ReportPlots
from sb3_robust_cl.report.seed_pairs import SeedComparisons
from sb3_robust_cl.report.statistics import (
    FINAL_ROLES,
    KIND_NAMES,
    PAPER,
    POINT_ROLES,
    RULE_NAMES,
    RULES,
    acts,
    converged_by,
    declared_masteries,
    evals_at,
    highest_mastered,
    highest_summary,
    is_fixed_level,
    label_order,
    level_at,
    masteries_that_hold,
    method_label,
    pooled,
    recorded_rules,
    run_rule,
    selection_of,
    share_noise_free,
    success_of,
    with_seed,
)
from sb3_robust_cl.run.results import load_results
from sb3_robust_cl.run.sweep_run import CONFIRMED_ROLE

#: The game options of the paper's runs (Agrawal et al. 2023): 100-step episodes, and in
#: cooperative navigation 3 agents. A sweep on another game gets a caveat beside :data:`PAPER`.
PAPER_GAME = {
    "simple_spread_v3": {"max_cycles": 100, "N": 3},
    "simple_push_v3": {"max_cycles": 100},
}


def _highest_cell_level(row: Any, kind: str) -> float:
    """The highest level of ``kind`` a ladder's run has a table cell at: a baseline's own
    level; a randomisation run's highest evaluated level (its range's top for reward)."""
    if is_fixed_level(row["method"]):
        return float(row["levels"][kind])
    if not acts(kind):
        return float(row["levels"][kind][1])
    return max(
        (
            level_at(e, kind)
            for e in row["evaluations"] or []
            if e.get("role") in FINAL_ROLES[row["method"]]
        ),
        default=0.0,
    )


class Report(ReportPlots, SeedComparisons):
    """The report of one sweep, or of several side by side (the paper's three games are three
    sweeps): ``write()`` assembles ``report.md`` in ``out``."""

    def __init__(
        self, roots: Sequence[Path], out: Path, names: Sequence[str] | None = None
    ) -> None:
        """:param names: how the report names each of ``roots`` (a storage URI for the local
        copy made of it); default: the folders themselves."""
        import matplotlib
        import pandas as pd

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self.plt = plt
        self.roots, self.out = list(roots), out
        self.names = [str(root) for root in self.roots] if names is None else list(names)
        frames = []
        for root in self.roots:
            frame = load_results(root)
            frame["sweep_root"] = str(root)  # run folders are relative to their sweep folder
            frames.append(frame)
        frame = pd.concat(frames, ignore_index=True)
        twice = frame[frame.duplicated(["game", "run_id"], keep=False)]
        if len(twice):
            run_id = twice["run_id"].iloc[0]
            named = dict(zip(map(str, self.roots), self.names))
            where = sorted({named[r] for r in twice[twice["run_id"] == run_id]["sweep_root"]})
            raise ValueError(
                f"run {run_id!r} is in more than one sweep folder ({', '.join(where)}): "
                "report them separately"
            )
        thresholds = sorted(set(frame["threshold"].dropna()))
        if len(thresholds) > 1:
            raise ValueError(
                f"the sweeps use different thresholds ({', '.join(f'{t:g}' for t in thresholds)}): "
                "report them separately"
            )
        self.all = frame
        ok = frame[frame["status"] == "ok"]
        self.pretrain = ok[ok["method"] == "pretrain"]
        self.ok = ok[ok["method"] != "pretrain"].copy()
        self.ok["label"] = [method_label(r) for _, r in self.ok.iterrows()]
        self.lines: list[str] = []
        self.plots: list[str] = []
        self.figure = Figures()  # every number the report states, by name (figures.json)
        self._entries: dict[tuple, dict[str, Any]] = {}  # zoo env_kwargs per (algo, game, file)
        self._tops: dict[tuple, float | None] = {}  # (game, kind, label): its highest level
        # (game, kind, label) of a ladder (a baseline's levels, domain randomisation's ranges):
        # each seed's highest level with a cell (a ladder still running has reached different
        # levels on different seeds)
        self._seed_tops: dict[tuple, dict[int, float]] = {}
        # (game, kind, label, rule): each seed's highest mastered level, and over seeds
        self._per_seeds: dict[tuple, dict[int, float | None]] = {}
        self._summaries: dict[tuple, tuple[float, float, float, int]] = {}

    def write(self) -> Path:
        """Write ``report.md``, its plots and ``figures.json`` (the numbers it states)."""
        name = escape(self._sweep_name())
        frame, ok = self.all, self.ok
        fig = self.figure
        n_ok = int((frame["status"] == "ok").sum())  # the shared noise-free models included
        n_skipped = int((frame["status"] == "skipped").sum())
        folders = ", ".join(f"`{name}`" for name in self.names)
        games = list(  # in the order of the folders given (the paper's: CN, KA, PD)
            dict.fromkeys(
                game
                for root in self.roots
                for game in sorted(ok[ok["sweep_root"] == str(root)]["game"].unique())
            )
        )
        by_game = len(games) > 1  # lines per game, not pooled across them
        self.lines += [
            f"# Sweep report: {name}",
            "",
            f"Results: {folders}. Runs: {fig('runs', len(frame))} ({fig('runs/ok', n_ok)} ok, "
            f"{fig('runs/failed', len(frame) - n_ok - n_skipped)} failed"
            + (
                f", {n_skipped} ladder levels not trained: the levels below failed on every seed"
                if n_skipped
                else ""
            )
            + f"). Seeds: {', '.join(map(str, sorted(ok['seed'].unique())))}."
            f" Mastered: success > {self._threshold():g}. Wall time of all runs: "
            f"{fig('wall_time', duration(frame['wall_seconds'].sum()))} (summed over runs).",
            "",
            "Success is mean +- std over the final-evaluation episodes of all seeds together "
            "(n: the seeds that have the cell); baseline cells are runs trained at that level, "
            "curriculum and domain-randomisation cells are that method's final model evaluated "
            "at that level. Final evaluations are seeded apart from every training and "
            "curriculum-evaluation seed. Reward noise never acts at evaluation: a reward level "
            "is *converged* when the noise-free evaluation succeeds. *Mastered*: at an obs "
            "or action level, the pooled final-evaluation success beats the threshold; at a "
            "reward level, at least half the seeds' runs converged (*yes k/n*; per seed, its "
            "own run's evaluation beats the threshold: a baseline's run at the level, domain "
            "randomisation's over [0, level], a curriculum's final model if it reached the "
            "level in training). Bold: the highest mastered level per "
            "method; *highest mastered per seed* and the bar plot count each seed's own. "
            "The curriculum's own verdict (its smaller, confirmed evaluations during training) "
            "is the separate *declared* row. *>= L*: mastered at the highest level the method "
            "was trained or evaluated at (a ladder's seed: that seed's highest), so it may "
            "master more (the ladder or grid stops there).",
            "",
            self._protocol_line(),
            "",
        ]
        if len(self.pretrain):
            parts = []
            for game in dict.fromkeys([*games, *sorted(self.pretrain["game"].unique())]):
                group = self.pretrain[self.pretrain["game"] == game]
                if group.empty:
                    continue
                shared = ", ".join(
                    f"seed {int(r['seed'])} "
                    + fig(
                        figure_key(game, "shared", f"seed{int(r['seed'])}"),
                        f"{r['success_mean']:.3f}",
                    )
                    + f" ({int(r['timesteps']):,} agent-steps)"
                    for _, r in group.sort_values("seed").iterrows()
                )
                parts.append(f"{game}: {shared}" if by_game else shared)
            self.lines += [
                "The runs of a seed (except *baseline (from scratch)*) continue from one shared "
                f"noise-free model trained for that seed; its final success: {'; '.join(parts)}.",
                "",
            ]
        held, total = masteries_that_hold(ok)
        if total:
            line = (
                "Declared masteries that hold in the final evaluation: "
                f"{fig('masteries', f'{held} of {total}')} "
                f"({fig('masteries/share', f'{held / total:.0%}')})"
            )
            if by_game:
                counts = [(game, masteries_that_hold(ok[ok["game"] == game])) for game in games]
                line += ": " + ", ".join(
                    f"{game} {fig(figure_key(game, 'masteries'), f'{h} of {t}')}"
                    for game, (h, t) in counts
                    if t
                )
            self.lines += [line + ".", ""]
        keys = ["game", "label"] if by_game else "label"
        for column, title in (
            ("timesteps", "Agent-steps used per run"),
            ("budget", "Budgets (agent-steps per run)"),
        ):
            spans = ok.groupby(keys)[column].agg(["min", "max"])
            if len(spans):
                self.lines += [
                    f"{title}: "
                    + "; ".join(
                        f"{' '.join(key) if by_game else key} {span(r['min'], r['max'])}"
                        for key, r in spans.iterrows()
                    )
                    + ".",
                    "",
                ]
        for game in games:
            self._game(game)
        self._against_the_baseline(games)
        self._at_the_declared_level(games)
        self._beside_the_paper(games)
        self._run_figures()
        self._failures()
        path = self.out / "report.md"
        path.write_text("\n".join(self.lines).rstrip() + "\n")
        self.figure.write(self.out / FIGURES_FILE)
        return path

    def _beside_the_paper(self, games: Sequence[str]) -> None:
        """The paper's highest mastered levels (baseline / lookahead CL) beside each method's
        here, per game and kind the paper reports: the IQM over seeds and its interval under
        the paper's any-step rule when the rows record it (then the held rule too), else under
        the runs' own rule."""
        rows = []
        for game, kind, group, rules in self._kind_groups(games):
            paper = PAPER.get((game, kind))
            if paper and not group.empty:
                labels = sorted(group["label"].unique(), key=label_order)
                for rule in rules or [None]:
                    cells = []
                    for label in labels:
                        centre, low, high, n = self._summary(
                            group[group["label"] == label], game, kind, label, rule
                        )
                        stat = "iqm" if n >= 4 else "mean"
                        text = self.figure(
                            figure_key(game, kind, label, stat, rule), f"{centre:.3g}"
                        )
                        if n >= 2:
                            text += " " + self.figure(
                                figure_key(game, kind, label, "ci", rule),
                                f"[{low:.3g}, {high:.3g}]",
                            )
                        censored = self._censored(group, game, kind, label, rule)
                        if censored:
                            text += f" (>= on {censored} of {n} seeds)"
                        cells.append(f"{label} {text}")
                    rows.append(
                        [
                            get_game(game).paper_name,
                            KIND_NAMES[kind],
                            f"{paper[0]:g} / {paper[1]:g}",
                            RULE_NAMES[rule] if rule else f"own (`{run_rule(group.iloc[0])}`)",
                            "; ".join(cells),
                        ]
                    )
        if not rows:
            return
        self.lines += [
            "## Beside the paper",
            "",
            "The paper's highest mastered levels (its MADDPG-family learner and its any-step "
            "rule) beside each method's here: the IQM over seeds of each seed's highest "
            "mastered level (the mean below 4 seeds; a seed that mastered nothing counts as 0) "
            "and its 95% percentile bootstrap interval over seeds (on 3 seeds: their range), "
            "under the paper's any-step rule first "
            "when the rows record it. *>= on k of n seeds*: k seeds master the highest level "
            "they were trained or evaluated at, so the number is a lower bound there.",
            "",
            table(
                ["game", "noise", "paper baseline / CL", "success rule", "here: IQM [95% CI]"],
                rows,
            ),
            "",
        ]

    def _kind_groups(
        self, games: Sequence[str]
    ) -> Iterator[tuple[str, str, Any, list[str | None]]]:
        """Per game and noise kind: its runs of that kind (the noise-free baseline filed under
        every kind) and the success rules the game's rows record, the paper's first."""
        for game in games:
            runs = share_noise_free(self.ok[self.ok["game"] == game])
            rules: list[str | None] = [r for r in ("any", "held") if r in recorded_rules(runs)]
            for kind in NOISE_KINDS:
                yield game, kind, runs[runs["kinds"] == kind], rules

    def _at_top(self, game: str, kind: str, label: str, seed: int, value: float | None) -> bool:
        """Whether a seed's highest mastered level is a lower bound: the highest level that
        seed's ladder has a cell at (a baseline or domain randomisation), or the highest level
        the method has a table cell at (a curriculum: its grid is the same on every seed)."""
        tops = self._seed_tops.get((game, kind, label))
        top = tops.get(seed) if tops is not None else self._tops.get((game, kind, label))
        return value is not None and top is not None and math.isclose(value, top)

    def _censored(self, runs: Any, game: str, kind: str, label: str, rule: str | None) -> int:
        """How many seeds of a method master the highest level they have a table cell at (so
        they may master more: the ladder or grid stops there); ``runs``: the kind's runs."""
        per_seed = self._per_seed(runs[runs["label"] == label], game, kind, label, rule)
        return sum(self._at_top(game, kind, label, s, v) for s, v in per_seed.items())

    def _per_seed(
        self, group: Any, game: str, kind: str, label: str, rule: str | None
    ) -> dict[int, float | None]:
        """Each seed's highest mastered level of ``kind`` for one method (``group``: its runs
        of that kind), computed once: the tables, the bar plot and the paper's table read it."""
        key = (game, kind, label, rule)
        if key not in self._per_seeds:
            self._per_seeds[key] = highest_mastered(group, kind, self._threshold(), rule)
        return self._per_seeds[key]

    def _summary(
        self, group: Any, game: str, kind: str, label: str, rule: str | None
    ) -> tuple[float, float, float, int]:
        """:func:`highest_summary` of :meth:`_per_seed`, computed once (its bootstrap is the
        report's slowest step); the bar plot's table and the paper's table read it."""
        key = (game, kind, label, rule)
        if key not in self._summaries:
            self._summaries[key] = highest_summary(self._per_seed(group, *key))
        return self._summaries[key]

    def _run_figures(self) -> None:
        """Figures the tables do not state but sentences quote: per game, its runs (all, and
        those trained), their summed wall time and its declared masteries that hold (also in
        a one-game report, so a page's sentence on one game keeps its figure when the report
        takes in another); per run, its success at its own levels (under its own rule and
        each recorded one) and the agent-steps it used."""
        fig = self.figure
        for game, group in self.all.groupby("game", sort=True):
            fig(figure_key(game, "runs"), len(group))
            trained = group[group["status"] == "ok"]
            fig(figure_key(game, "runs", "ok"), len(trained))
            fig(figure_key(game, "wall_time"), duration(group["wall_seconds"].sum()))
            held, total = masteries_that_hold(self.ok[self.ok["game"] == game])
            if total:
                fig(figure_key(game, "masteries"), f"{held} of {total}")
                fig(figure_key(game, "masteries", "share"), f"{held / total:.0%}")
        for _, r in self.all[self.all["status"] == "ok"].iterrows():
            key = figure_key(r["game"], "run", r["run_id"])  # run ids are a game's
            fig(f"{key}/success", f"{r['success_mean']:.3f}")
            fig(f"{key}/agent_steps", f"{int(r['timesteps']):,}")
            point = POINT_ROLES.get(r["method"])
            for e in r["evaluations"] or []:
                if e.get("role") == point:
                    for rule in RULES:
                        value = success_of(e, rule)
                        if value is not None:
                            fig(f"{key}/success/{rule}", f"{value:.3f}")
                    break

    def _protocol_line(self) -> str:
        """The success rule(s) and the model selection the rows were made with."""
        ok = self.ok
        own = ", ".join(f"`{r}`" for r in sorted({run_rule(r) for _, r in ok.iterrows()}))
        rules = recorded_rules(ok)
        if set(rules) == {"held", "any"}:
            line = (
                f"Success rule of every cell: each run's own ({own}). Every final evaluation "
                "also records the held rule (the goal met for `hold_steps` consecutive steps) and "
                "the paper's any-step rule (the goal met at some step) from the same episodes; the "
                "*highest mastered* rows and tables give both."
            )
        else:
            line = (
                f"Success rule: each run's own ({own}); these rows record only that rule "
                "(they predate recording the any-step and held rules side by side), so every "
                "table uses it alone."
            )
        by_method = {}
        for _, r in ok.sort_values("label", key=lambda c: c.map(label_order)).iterrows():
            by_method.setdefault(selection_of(r), []).append(r["label"])
        words = {
            "final": "its final model (the budget spent)",
            "confirmed": "its last confirmed model (the last that held its levels)",
        }
        if "selection" not in ok or ok["selection"].isna().all():
            line += (
                " Model selection (rows from before the `selection` setting): a curriculum "
                "returned its last confirmed model, every other method its final one."
            )
        elif len(by_method) == 1:
            (selection,) = by_method
            line += f" Model selection: every method returns {words.get(selection, selection)}."
        else:
            line += (
                " Model selection: "
                + "; ".join(
                    f"{', '.join(dict.fromkeys(labels))} {words.get(sel, sel)}"
                    for sel, labels in by_method.items()
                )
                + "."
            )
        return line

    def _sweep_name(self) -> str:
        from sb3_robust_cl.config.yaml_files import load_yaml_file

        names = []
        for root in self.roots:
            sweep = root / "sweep.yml"
            try:
                data = load_yaml_file(sweep, "sweep copy") if sweep.is_file() else None
            except ValueError:
                data = None
            if isinstance(data, dict) and data.get("name"):
                names.append(str(data["name"]))
            else:
                names.append(Path(root).resolve().name)  # `report .` names the folder too
        return " + ".join(names)

    def _threshold(self) -> float:
        values = self.all["threshold"].dropna()
        return float(values.iloc[0]) if len(values) else 0.9

    def _game(self, game: str) -> None:
        spec = get_game(game)
        runs = share_noise_free(self.ok[self.ok["game"] == game])
        self.lines += [f"## {spec.paper_name} (`{game}`)", ""]
        single = [k for k in NOISE_KINDS if (runs["kinds"] == k).any()]
        for kind in single:
            self._single_kind(game, kind, runs[runs["kinds"] == kind])
        if single:
            self._bar_plot(game, runs, single)
        pairs = sorted({k for k in runs["kinds"] if "+" in k})
        if pairs:
            self.lines += ["### Two kinds at once", ""]
            for kinds in pairs:
                self._pair(game, kinds, runs[runs["kinds"] == kinds])
        self._selection(runs)
        self._curriculum_plots(game, runs)
        self._training_curves(game, runs)

    def _single_kind(self, game: str, kind: str, runs: Any) -> None:
        threshold = self._threshold()
        labels = sorted(runs["label"].unique(), key=label_order)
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
                    round(level_at(e, kind), 10)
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
        # the highest level each method has a cell at: mastered there is censored (it may
        # master more; no higher level was trained or evaluated)
        tops = {
            label: max((lv for lv, (text, _) in zip(levels, col) if text), default=None)
            for label, col in cells.items()
        }
        self._tops.update({(game, kind, label): top for label, top in tops.items()})
        for label in labels:
            group = runs[runs["label"] == label]
            method = group["method"].iloc[0]
            if is_fixed_level(method) or method == "randomisation":  # a ladder
                self._seed_tops[(game, kind, label)] = {
                    int(seed): max(_highest_cell_level(r, kind) for _, r in of_seed.iterrows())
                    for seed, of_seed in group.groupby("seed")
                }

        def shown(label: str, value: float | None, seed: int | None = None) -> str:
            if value is None:
                return "none"
            if seed is None:  # a level over seeds: the method's highest
                at_top = tops[label] is not None and math.isclose(value, tops[label])
            else:
                at_top = self._at_top(game, kind, label, seed, value)
            return f">= {format_level(value)}" if at_top else format_level(value)

        rows = []
        for i, level in enumerate(levels):
            row = [format_level(level)]
            for label in labels:
                text, mastered = cells[label][i]
                row.append(bold(text, mastered and best[label] == level) if text else "")
            rows.append(row)
        fig = self.figure
        for i, level in enumerate(levels):
            for label in labels:
                if cells[label][i][0]:
                    fig(
                        figure_key(game, kind, label, "level", format_level(level)),
                        cells[label][i][0],
                    )
        mastered_row = ["highest mastered per seed"]
        declared_row = ["declared by the curriculum per seed"]
        for label in labels:
            group = runs[runs["label"] == label]
            per_seed = self._per_seed(group, game, kind, label, None)
            mastered_row.append(
                fig(
                    figure_key(game, kind, label, "per_seed"),
                    ", ".join(shown(label, v, s) for s, v in per_seed.items()),
                )
            )
            declared = declared_masteries(group, kind) if label.startswith("curriculum") else {}
            declared_row.append(
                ", ".join("none" if v is None else format_level(v) for v in declared.values())
            )
            if declared:
                fig(figure_key(game, kind, label, "declared"), declared_row[-1])
        rows.append(mastered_row)
        rules = recorded_rules(runs)
        for rule in rules:
            rule_row = [f"highest mastered per seed, {RULE_NAMES[rule]} rule"]
            for label in labels:
                per_seed = self._per_seed(runs[runs["label"] == label], game, kind, label, rule)
                rule_row.append(
                    fig(
                        figure_key(game, kind, label, "per_seed", rule),
                        ", ".join(shown(label, v, s) for s, v in per_seed.items()),
                    )
                )
            rows.append(rule_row)
        if any(label.startswith("curriculum") for label in labels):
            rows.append(declared_row)
        self.lines += [
            f"### {KIND_NAMES[kind]}",
            "",
            table([f"{kind} level", *labels], rows),
            "",
        ]
        paper = PAPER.get((game, kind))
        ours = ", ".join(
            f"{label} {fig(figure_key(game, kind, label, 'highest'), shown(label, best[label]))}"
            for label in labels
        )
        line = f"Highest mastered here: {ours}."
        for rule in rules:
            at_rule = {}
            for label in labels:
                group = runs[runs["label"] == label]
                rule_cells = [self._level_cell(group, kind, lv, threshold, rule) for lv in levels]
                for level, (text, _) in zip(levels, rule_cells):
                    if text:
                        fig(figure_key(game, kind, label, "level", format_level(level), rule), text)
                passed = [lv for lv, (_, ok) in zip(levels, rule_cells) if ok]
                at_rule[label] = max(passed, default=None)
                fig(figure_key(game, kind, label, "highest", rule), shown(label, at_rule[label]))
            line += (
                f" Under the {RULE_NAMES[rule]} rule: "
                + ", ".join(f"{label} {shown(label, v)}" for label, v in at_rule.items())
                + "."
            )
        if paper:
            line += (
                f" Paper (MADDPG-family learner): baseline {paper[0]:g}, lookahead CL {paper[1]:g}."
            )
            line += self._paper_caveat(game, runs)
        self.lines += [line, ""]
        if acts(kind):
            series = {}
            for label in labels:
                group = runs[runs["label"] == label]
                points = []
                for level in levels:
                    p, sd, _ = pooled(self._level_evals(group, kind, level))
                    if not math.isnan(p):
                        points.append((level, p, sd))
                series[label] = points
            self._success_plot(game, kind, series)

    def _paper_caveat(self, game: str, runs: Any) -> str:
        """A sentence when the runs played another game than the paper's (episode length,
        agents): the paper's levels are then no yardstick for these."""
        paper = PAPER_GAME.get(game)
        if not paper:
            return ""
        seen: dict[str, set] = {}
        for _, r in runs.iterrows():
            settings = self._game_settings(r)
            for key in paper:
                seen.setdefault(key, set()).add(settings.get(key))
        differ = {k: v for k, v in seen.items() if v != {paper[k]}}
        if not differ:
            return ""
        here = ", ".join(f"{k}={'/'.join(sorted(map(str, v)))}" for k, v in differ.items())
        theirs = ", ".join(f"{k}={paper[k]}" for k in differ)
        return (
            f" Caveat: these runs play another game than the paper's (here {here}; the "
            f"paper's: {theirs}), so the paper's levels are not comparable with these."
        )

    def _game_settings(self, row: Any) -> dict[str, Any]:
        """The game options a run played: make_vec_env's and the engine's defaults, under its
        zoo entry's ``env_kwargs``, under the sweep's (the row's ``spec``)."""
        spec = row.get("spec") if isinstance(row.get("spec"), dict) else {}
        key = (str(spec.get("algo") or "ppo"), row["game"], spec.get("conf_file"))
        if key not in self._entries:
            from sb3_robust_cl.config.zoo import read_entry

            try:
                entry = read_entry(*key).get("env_kwargs") or {}
            except (OSError, ValueError):  # a zoo file moved since: the sweep's options alone
                entry = {}
            import inspect

            from sb3_robust_cl.envs.build import make_vec_env

            default = inspect.signature(make_vec_env).parameters["max_cycles"].default
            self._entries[key] = {
                "max_cycles": default,
                **get_game(row["game"]).engine.supported_kwargs,
                **(entry if isinstance(entry, dict) else {}),
            }
        return {**self._entries[key], **(spec.get("env_kwargs") or {})}

    def _level_cell(
        self, group: Any, kind: str, level: float, threshold: float, rule: str | None = None
    ) -> tuple:
        """A table cell: its text and whether it is mastered, under ``rule`` (``None``: each
        run's own, ``success_mean``)."""
        if group.empty:
            return "", False
        method = group["method"].iloc[0]
        if is_fixed_level(method):
            at = group[[math.isclose(r[kind], level, abs_tol=1e-9) for r in group["levels"]]]
            if at.empty:
                return "", False
            if not acts(kind):  # converged yes/no, and the noise-free success it rests on
                text, passed = yes_no([converged_by(r, rule, threshold) for _, r in at.iterrows()])
                evals = [
                    e for _, r in at.iterrows() for e in with_seed(r, evals_at(r, {}, ["fixed"]))
                ]
                success, p = cell(evals, rule)
                self._cell_mean(group, kind, level, rule, p)
                return (f"{text}: {success}" if success else text), passed
            text, p = cell(self._level_evals(group, kind, level), rule)
            self._cell_mean(group, kind, level, rule, p)
            return text, bool(p > threshold)
        if not acts(kind):  # reached that level in training, and the final evaluation succeeds
            flags: dict[int, bool] = {}
            for _, r in group.iterrows():
                if method == "randomisation":  # a ladder: each seed's own run over [0, level],
                    # as a baseline's cell is its run at the level (not the best of the ladder)
                    if not math.isclose(r["levels"][kind][1], level, abs_tol=1e-9):
                        continue
                    passed = converged_by(r, rule, threshold)
                else:
                    reached = (r["mastered"] or {}).get(kind)
                    passed = reached is not None and reached >= level  # 0 is a level
                    passed = passed and converged_by(r, rule, threshold)
                flags[int(r["seed"])] = flags.get(int(r["seed"]), False) or passed
            if not flags:
                return "", False
            return yes_no(list(flags.values()))
        text, p = cell(self._level_evals(group, kind, level), rule)
        self._cell_mean(group, kind, level, rule, p)
        return text, bool(p > threshold)

    def _cell_mean(self, group: Any, kind: str, level: float, rule: str | None, p: float) -> None:
        """Record a cell's pooled success alone (two decimals, as the cell prints it), the
        figure a sentence quotes ("0.81 pooled")."""
        if not math.isnan(p):
            game, label = group["game"].iloc[0], group["label"].iloc[0]
            key = figure_key(game, kind, label, "level", format_level(level), rule, "mean")
            self.figure(key, f"{p:.2f}")

    @staticmethod
    def _level_evals(group: Any, kind: str, level: float) -> list[dict]:
        """The final evaluations a cell of a kind that acts at evaluation pools (each with its
        run's ``seed``): a baseline's at its own level; another method's on the grid, else at
        its own level. The table's cell and the success plot's point both read these."""
        method = group["method"].iloc[0]
        if is_fixed_level(method):
            at = group[[math.isclose(r[kind], level, abs_tol=1e-9) for r in group["levels"]]]
            return [
                e
                for _, r in at.iterrows()
                for e in with_seed(r, evals_at(r, {kind: level}, ["fixed"]))
            ]
        evals = []
        grid_role, point_role = FINAL_ROLES[method]
        for _, r in group.iterrows():  # the grid evaluation, else the one at its own level
            at = evals_at(r, {kind: level}, [grid_role]) or evals_at(r, {kind: level}, [point_role])
            evals += with_seed(r, at)
        return evals

    def _selection(self, runs: Any) -> None:
        """The effect of model selection, when the curriculum runs evaluated both models: per
        kind(s) and method, success at the mastered levels with the returned model and with
        the last confirmed one (same levels, same episodes' seed)."""
        threshold = self._threshold()
        rows = []
        totals = [0, 0, 0]  # over every row: held by the final model, by the confirmed, runs
        curricula = runs[runs["method"] == "curriculum"]
        for (kinds, label), group in curricula.groupby(["kinds", "label"], sort=True):
            returned, confirmed, holds = [], [], [0, 0]
            for _, r in group.iterrows():
                other = [e for e in r["evaluations"] or [] if e.get("role") == CONFIRMED_ROLE]
                point = [
                    e for e in r["evaluations"] or [] if e.get("role") == POINT_ROLES["curriculum"]
                ]
                if not other or not point:
                    continue
                returned += with_seed(r, point[:1])
                confirmed += with_seed(r, other[:1])
                holds[0] += float(point[0]["success_mean"]) > threshold
                holds[1] += float(other[0]["success_mean"]) > threshold
            if not returned:
                continue
            totals = [totals[0] + holds[0], totals[1] + holds[1], totals[2] + len(returned)]
            (p_final, _, _), (p_confirmed, _, _) = pooled(returned), pooled(confirmed)
            selection = selection_of(group.iloc[0])
            key = figure_key(runs["game"].iloc[0], kinds, label, "selection")
            fig = self.figure
            rows.append(
                [
                    " + ".join(KIND_NAMES[k] for k in kinds.split("+")),
                    label,
                    selection,
                    str(len(returned)),
                    fig(f"{key}/final", cell(returned)[0]),
                    fig(f"{key}/confirmed", cell(confirmed)[0]),
                    fig(f"{key}/difference", f"{p_confirmed - p_final:+.3f}"),
                    fig(f"{key}/holds", f"{holds[0]} / {holds[1]} of {len(returned)}"),
                ]
            )
        if not rows:
            return
        self.lines += [
            "### Model selection: the final model against the last confirmed one",
            "",
            "Each curriculum run evaluated its returned model and its last confirmed model "
            "(the last that held its levels in training) at its mastered levels, on the same "
            "final-evaluation seed; runs that mastered nothing are left out.",
            "",
            table(
                [
                    "noise",
                    "method",
                    "returned",
                    "runs",
                    "final model",
                    "last confirmed model",
                    "confirmed - final",
                    f"> {threshold:g} (final / confirmed)",
                ],
                rows,
            ),
            "",
            "Over all of them, the runs whose model beats the threshold at their mastered levels: "
            + self.figure(
                figure_key(runs["game"].iloc[0], "selection", "holds"),
                f"{totals[0]} / {totals[1]} of {totals[2]}",
            )
            + " (final / last confirmed): what the selection rule does to the masteries that hold.",
            "",
        ]

    def _pair(self, game: str, kinds: str, runs: Any) -> None:
        threshold = self._threshold()
        names = kinds.split("+")
        self.lines += [f"#### {' + '.join(KIND_NAMES[k] for k in names)}", ""]
        curriculum = runs[runs["method"] == "curriculum"]
        if len(curriculum):
            rows = []
            reached: dict[tuple[str, str], list[str]] = {}  # (label, kind): per seed, in order
            for _, r in curriculum.sort_values(["label", "seed"]).iterrows():
                mastered = r["mastered"] or {}
                levels = [
                    "none" if mastered.get(k) is None else format_level(mastered[k]) for k in names
                ]
                for k, level in zip(names, levels, strict=True):
                    reached.setdefault((r["label"], k), []).append(level)
                rows.append(
                    [
                        r["label"],
                        str(r["seed"]),
                        *levels,
                        f"{r['success_mean']:.2f} +- {r['success_std']:.2f}",
                        f"{int(r['timesteps']):,}",
                    ]
                )
            for (label, k), levels in reached.items():  # what a sentence quotes, seed by seed
                self.figure(figure_key(game, kinds, label, "reached", k), ", ".join(levels))
            self.lines += [
                "Levels the curriculum reached (one model robust to both):",
                "",
                table(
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
            for label in sorted(runs["label"].unique(), key=label_order):
                group = runs[runs["label"] == label]
                role = ["fixed"] if label.startswith("baseline") else ["grid"]
                grid: dict[tuple[float, float], list[dict]] = {}
                for _, r in group.iterrows():
                    for e in r["evaluations"] or []:
                        if e.get("role") in role:
                            key = (round(level_at(e, "obs"), 10), round(level_at(e, "action"), 10))
                            grid.setdefault(key, []).append(e)
                if grid:
                    self._grid(game, label, grid, threshold, len(group["seed"].unique()))
        elif runs["method"].eq("baseline").any():
            base = runs[runs["method"] == "baseline"]
            rows = []
            for _, r in base.sort_values("seed").iterrows():
                rows.append(
                    [
                        *[format_level(r["levels"][k]) for k in names],
                        str(r["seed"]),
                        f"{r['success_mean']:.2f} +- {r['success_std']:.2f}",
                        "yes" if r["converged"] else "no",
                    ]
                )
            self.lines += [
                "Baseline trained at both levels:",
                "",
                table([*names, "seed", "success", "mastered"], rows),
                "",
            ]

    def _failures(self) -> None:
        failed = self.all[self.all["status"] == "failed"]
        skipped = self.all[self.all["status"] == "skipped"]
        if not skipped.empty:
            rows = [[escape(r["run_id"]), escape(r["error"])] for _, r in skipped.iterrows()]
            self.lines += [
                "## Ladder levels not trained",
                "",
                "A baseline or randomisation level is skipped once the levels right below it "
                "failed on every seed under every success rule (`skip_after_failed_levels`).",
                "",
                table(["run", "why"], rows),
                "",
            ]
        if failed.empty:
            return
        rows = [[escape(r["run_id"]), escape(r["error"])] for _, r in failed.iterrows()]
        self.lines += [
            "## Failed runs",
            "",
            "Re-running the same `sweep` command retries them.",
            "",
            table(["run", "error"], rows),
            "",
        ]
