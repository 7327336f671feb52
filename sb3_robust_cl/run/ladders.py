"""Which levels of a sweep's ladders still need training.

A baseline or domain-randomisation method trained at one kind's levels, one run per level and
seed, is a *ladder*. The paper raises such a level "until failure"; a sweep with
``skip_after_failed_levels: n`` stops a ladder early: a level is not trained once the ``n``
levels right below it failed on every seed, since a higher level of the same noise is no
easier. A level *fails* on a seed when its final evaluation is at or below the threshold under
every success rule the row records (held and the paper's any-step rule), so a level either
rule could credit is always trained. Runs of other methods, and runs over two kinds at once,
are never skipped.

Example::

    ladders = Ladders(sweep.runs, n_failed=2)
    verdict = ladders.verdict(run, store.read_row)   # "run", "skip" or "wait"
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from sb3_robust_cl.config.sweep_file import RunSpec

__all__ = ["LADDER_METHODS", "SKIPPED", "Ladders", "level_failed"]

#: the methods whose single-kind runs form ladders
LADDER_METHODS = ("baseline", "baseline_scratch", "randomisation")
#: the row status of a level a ladder skipped
SKIPPED = "skipped"
#: the success rates a row's final evaluation may hold: one per rule
_RULES = ("success_mean", "success_held_mean", "success_any_mean")

RowReader = Callable[[str], "Mapping[str, Any] | None"]


def level_failed(row: Mapping[str, Any]) -> bool | None:
    """Whether a finished run's level failed (at or below its threshold under every rule its
    final evaluation records); None when the row is not a finished one (it failed to run)."""
    if row.get("status") == SKIPPED:
        return True
    if row.get("status") != "ok":
        return None
    evaluations = row.get("evaluations") or []
    main = evaluations[0] if evaluations else row
    rates = [main[k] for k in _RULES if main.get(k) is not None]
    if not rates:
        return None
    return max(rates) <= float(row["threshold"])


def _key(run: RunSpec) -> tuple[str, str, str] | None:
    if run.method not in LADDER_METHODS or len(run.kinds) != 1:
        return None
    return run.game, run.method, run.kinds[0]


def _level(run: RunSpec) -> float:
    level = run.levels[run.kinds[0]]
    return float(level[-1]) if isinstance(level, list) else float(level)  # randomisation: top


class Ladders:
    """The ladders of a sweep's runs, and which of their levels to skip."""

    def __init__(self, runs: Sequence[RunSpec], n_failed: int | None) -> None:
        self.n_failed = n_failed
        self._rungs: dict[tuple[str, str, str], list[float]] = defaultdict(list)
        self._runs: dict[tuple[tuple[str, str, str], float], list[RunSpec]] = defaultdict(list)
        for run in runs:
            key = _key(run)
            if key is None:
                continue
            level = _level(run)
            if level not in self._rungs[key]:
                self._rungs[key].append(level)
            self._runs[key, level].append(run)
        for levels in self._rungs.values():
            levels.sort()

    def position(self, run: RunSpec) -> int:
        """The run's rung on its ladder (0 for the lowest level, and for runs on no ladder)."""
        key = _key(run)
        return 0 if key is None else self._rungs[key].index(_level(run))

    def verdict(self, run: RunSpec, read_row: RowReader) -> str:
        """``skip`` when the ``n_failed`` levels right below ``run``'s failed on every seed,
        ``wait`` while one of them is still unknown (a seed has no row yet), else ``run``."""
        key = _key(run)
        if self.n_failed is None or key is None:
            return "run"
        rungs = self._rungs[key]
        at = rungs.index(_level(run))
        if at < self.n_failed:
            return "run"
        waiting = False
        for level in rungs[at - self.n_failed : at]:
            rows = [read_row(r.run_id) for r in self._runs[key, level]]
            if any(row is None for row in rows):
                waiting = True  # a seed has not finished this level yet
                continue
            if not all(level_failed(row) is True for row in rows):
                return "run"  # a seed held it (or its run crashed: no verdict to stop on)
        return "wait" if waiting else "skip"

    def reason(self, run: RunSpec) -> str:
        """Why ``run`` was skipped, for its row and the console."""
        key = _key(run)
        if key is None or not self.n_failed:
            return ""
        rungs = self._rungs[key]
        at = rungs.index(_level(run))
        below = ", ".join(format(x, "g") for x in rungs[at - self.n_failed : at])
        return f"{key[2]} levels {below} failed on every seed"
