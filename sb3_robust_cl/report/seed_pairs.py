"""The report's seed-by-seed comparisons of the curriculum with the baseline and domain
randomisation: the runs of a seed all start from one shared model, so a difference on a seed
is like for like. Two measures, because they answer differently where success does not fall
with the level: each method's highest mastered level, and one model against one at the level
the curriculum declared (the half of :class:`~sb3_robust_cl.report.tables.Report` that needs
its ``_kind_groups``, ``_per_seed``, ``_tops``, ``figure`` and ``lines``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sb3_robust_cl.envs.games import get_game
from sb3_robust_cl.noise.levels import format_level
from sb3_robust_cl.report.figures import figure_key
from sb3_robust_cl.report.markdown import table
from sb3_robust_cl.report.statistics import (
    KIND_NAMES,
    RULE_NAMES,
    final_success,
    label_order,
    paired_difference,
    trained_at,
)

#: The methods a curriculum is set against.
OTHERS = ("baseline", "domain randomisation")

#: Differences within this are equal (a level or a success: both are printed coarser).
EQUAL = 1e-9

#: The columns both sections start with (:func:`_row_start`) and end with (the mean and signs).
FIRST_COLUMNS = ["game", "noise", "success rule", "curriculum", "against"]
LAST_COLUMNS = ["mean [95% CI]", "higher / equal / lower"]


def _row_start(game: str, kind: str, rule: str | None, label: str, other: str) -> list[str]:
    """A row's first cells: the game, the noise, the rule, and the two methods."""
    return [
        get_game(game).paper_name,
        KIND_NAMES[kind],
        RULE_NAMES[rule] if rule else "own",
        label,
        other,
    ]


class SeedComparisons:
    """The sections *The curriculum against the baseline, seed by seed* and *At the level the
    curriculum declared, seed by seed*."""

    def _against_the_baseline(self, games: Sequence[str]) -> None:
        """Each curriculum's highest mastered level minus the baseline's and domain
        randomisation's, seed by seed over the seeds both ran (the same shared model), per
        game, kind and recorded rule: the like-for-like answer to the paper's question."""
        rows = []
        for game, kind, group, rules in self._kind_groups(games):
            labels = sorted(group["label"].unique(), key=label_order)
            others = [x for x in labels if x in OTHERS]
            for rule in rules or [None]:
                for label in (x for x in labels if x.startswith("curriculum")):
                    mine = self._per_seed(group[group["label"] == label], game, kind, label, rule)
                    for other in others:
                        theirs = self._per_seed(
                            group[group["label"] == other], game, kind, other, rule
                        )
                        row = self._difference_row(game, kind, rule, (label, mine), (other, theirs))
                        if row:
                            rows.append(row)
        if not rows:
            return
        self.lines += [
            "## The curriculum against the baseline, seed by seed",
            "",
            "Each seed's highest mastered level of the curriculum minus that of the baseline (or "
            "domain randomisation) on the same seed, whose runs all start from the same shared "
            "model, over the seeds both ran; a seed that mastered nothing counts as 0. *mean "
            "[95% CI]*: the mean difference and its percentile bootstrap interval over those "
            "seeds (on 3 seeds it is the range of the three differences, which holds the median "
            "seed's value only ~75% of the time: narrower than a 95% interval, not wider; equal "
            "differences give a zero-width one). *>=* (*<=*): the curriculum's (the other "
            "method's) level on that seed is a lower bound, so the difference may be larger "
            "(smaller); *?*: both are; a mean over such seeds carries the mark of their side "
            "(*?* when they lean both ways).",
            "",
            table([*FIRST_COLUMNS, "difference per seed", *LAST_COLUMNS], rows),
            "",
        ]

    def _difference_row(
        self,
        game: str,
        kind: str,
        rule: str | None,
        mine: tuple[str, dict[int, float | None]],
        theirs: tuple[str, dict[int, float | None]],
    ) -> list[str] | None:
        """One row of :meth:`_against_the_baseline` (None when the methods share no seed)."""
        (label, levels), (other, other_levels) = mine, theirs
        differences, mean, low, high = paired_difference(levels, other_levels)
        if not differences:
            return None
        shown, marks = [], set()
        for seed, difference in differences.items():
            censored = (
                self._at_top(game, kind, label, seed, levels[seed]),
                self._at_top(game, kind, other, seed, other_levels[seed]),
            )
            mark = {(True, True): "? ", (True, False): ">= ", (False, True): "<= "}.get(
                censored, ""
            )
            shown.append(f"{mark}{difference:+.3g}" if difference else f"{mark}0")
            marks.add(mark)
        # a mean over bounds is itself a bound: of that side when they all lean one way
        sides = marks - {""}
        mean_mark = "" if not sides else sides.pop() if len(sides) == 1 else "? "
        key = figure_key(game, kind, label, "against", other, rule)
        return [
            *_row_start(game, kind, rule, label, other),
            self.figure(f"{key}/per_seed", ", ".join(shown)),
            self._mean_and_interval(key, mean, low, high, "{:+.3g}", mean_mark),
            self._signs(key, list(differences.values())),
        ]

    def _at_the_declared_level(self, games: Sequence[str]) -> None:
        """Per seed, the model the curriculum returned at the level it declared against the
        baseline run trained at that level, or the randomisation run whose range tops out
        there, on the same seed: one model against one, per game, kind and recorded rule.
        Where success hardly falls with the level (keep-away's reward), a method with a run
        at every level of a ladder has its highest mastered level from the best of many
        runs; this measure has no such advantage."""
        rows = []
        for game, kind, group, rules in self._kind_groups(games):
            labels = sorted(group["label"].unique(), key=label_order)
            for rule in rules or [None]:
                for label in (x for x in labels if x.startswith("curriculum")):
                    for other in (x for x in labels if x in OTHERS):
                        row = self._declared_level_row(game, kind, rule, group, label, other)
                        if row:
                            rows.append(row)
        if not rows:
            return
        self.lines += [
            "## At the level the curriculum declared, seed by seed",
            "",
            "The table above compares highest mastered levels, and a baseline has a run at "
            "every level of its ladder: where success hardly falls with the level, its "
            "highest mastered level is the best of many runs and grows with the ladder. Here "
            "one model meets one: on each seed, the model the curriculum returned (its final "
            "one under `selection: final`) at the level it declared in training (by its own "
            "evaluations and rule, the same level in every rule's row) against the baseline "
            "trained at that level (domain randomisation: its run whose range tops out there), "
            "both from the seed's shared model; success is each one's final evaluation there "
            "(a reward level: the noise-free one). *Left out*: seeds whose curriculum declared "
            "nothing, or whose level the other method has no run at.",
            "",
            table(
                [
                    *FIRST_COLUMNS,
                    "seeds",
                    "level per seed",
                    "success per seed (curriculum / other)",
                    "difference per seed",
                    *LAST_COLUMNS,
                    "left out",
                ],
                rows,
            ),
            "",
        ]

    def _declared_level_row(
        self, game: str, kind: str, rule: str | None, group: Any, label: str, other: str
    ) -> list[str] | None:
        """One row of :meth:`_at_the_declared_level` (None when no seed has both runs)."""
        theirs_by_seed: dict[tuple[int, float], Any] = {}
        for _, r in group[group["label"] == other].iterrows():
            level = trained_at(r, kind)
            if level is not None:
                theirs_by_seed[(int(r["seed"]), round(level, 9))] = r
        seeds, levels, pairs, left_out = [], [], [], []
        for _, r in group[group["label"] == label].sort_values("seed").iterrows():
            seed, level = int(r["seed"]), (r["mastered"] or {}).get(kind)
            if level is None:
                left_out.append(f"{seed} (declared none)")
                continue
            level = float(level)
            partner = theirs_by_seed.get((seed, round(level, 9)))
            mine = final_success(r, kind, level, rule)
            theirs = None if partner is None else final_success(partner, kind, level, rule)
            if mine is None or theirs is None:
                left_out.append(f"{seed} (no run at {format_level(level)})")
                continue
            seeds.append(seed)
            levels.append(level)
            pairs.append((mine, theirs))
        if not pairs:
            return None
        by_seed, mean, low, high = paired_difference(
            {s: a for s, (a, _) in zip(seeds, pairs)}, {s: b for s, (_, b) in zip(seeds, pairs)}
        )
        differences = list(by_seed.values())
        key = figure_key(game, kind, label, "at_declared", other, rule)
        fig = self.figure
        return [
            *_row_start(game, kind, rule, label, other),
            ", ".join(map(str, seeds)),
            fig(f"{key}/levels", ", ".join(format_level(x) for x in levels)),
            fig(f"{key}/success", ", ".join(f"{a:.3f} / {b:.3f}" for a, b in pairs)),
            fig(f"{key}/per_seed", ", ".join(_signed(d) for d in differences)),
            self._mean_and_interval(key, mean, low, high, "{:+.3f}"),
            self._signs(key, differences),
            ", ".join(left_out),
        ]

    def _mean_and_interval(
        self, key: str, mean: float, low: float, high: float, form: str, mark: str = ""
    ) -> str:
        """The mean difference (``mark``: ``>= ``, ``<= `` or ``? `` when it is a bound) and its
        bootstrap interval, each recorded as a figure."""
        interval = f"[{form.format(low)}, {form.format(high)}]"
        return (
            self.figure(f"{key}/difference", mark + form.format(mean))
            + " "
            + self.figure(f"{key}/ci", interval)
        )

    def _signs(self, key: str, differences: Sequence[float]) -> str:
        """How many seeds are higher / equal / lower, recorded as a figure."""
        higher = sum(d > EQUAL for d in differences)
        lower = sum(d < -EQUAL for d in differences)
        equal = len(differences) - higher - lower
        return self.figure(f"{key}/signs", f"{higher} / {equal} / {lower} of {len(differences)}")


def _signed(difference: float) -> str:
    """A success difference as the table prints it: 0 when equal, else signed."""
    return "0" if abs(difference) <= EQUAL else f"{difference:+.3f}"
