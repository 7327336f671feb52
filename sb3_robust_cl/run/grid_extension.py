"""Finished runs whose sweep file now asks for more evaluation levels: the cells their grid
lacks, evaluated with each run's own final model. Widening ``eval_levels`` (or a ladder's
``stop``, which a curriculum's grid follows) then costs evaluations, not retraining.

A run qualifies when its recorded spec equals the sweep's in everything but
``eval_levels``: the same kinds, each holding at least the levels it had. Any other change
makes it a run made with other settings, which the sweep keeps with a warning. Each added
cell is evaluated as on the run's first pass (the same episode count, seeded
``FINAL_EVAL_SEED + seed`` for that cell alone). The grid then holds what a fresh run with
the wider grid would hold from the same model and code. The row's spec becomes the sweep's;
``evaluations_added`` records how many cells were added, in how long, with which versions.
A grid file missing from the run folder (a copy of a sweep without them) is rebuilt from the
row's cells and the new ones.
"""

from __future__ import annotations

import itertools
import json
import tempfile
import time
from collections.abc import Iterable, Mapping
from pathlib import Path, PurePosixPath
from typing import Any

from sb3_robust_cl.config.sweep_file import RunSpec
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable
from sb3_robust_cl.run.results import ResultsStore
from sb3_robust_cl.run.shipping import unpack_folder
from sb3_robust_cl.run.storage import INCOMING, Storage
from sb3_robust_cl.run.sweep_run import (
    FINAL_EVAL_SEED,
    GRID_DIR,
    GRID_METHODS,
    GRID_ROLE,
    grid_episodes,
    row_evaluations,
)
from sb3_robust_cl.run.versions import current_versions

__all__ = ["extend_grid", "missing_cells"]


def _key(levels: Iterable[Any]) -> tuple[float, ...]:
    """Levels as a comparable key (a level read back from JSON equals the sweep's)."""
    return tuple(round(float(level), 9) for level in levels)


def _grid_kinds(run: RunSpec) -> list[str]:
    """The kinds of ``run``'s grid, in the order ``evaluate_run`` lays them out."""
    return [kind for kind in evaluable(dict.fromkeys(NOISE_KINDS)) if kind in run.eval_levels]


def _grid(run: RunSpec) -> list[tuple[float, ...]]:
    """Every cell of ``run``'s grid, its levels in :func:`_grid_kinds` order, in grid order."""
    return list(itertools.product(*(run.eval_levels[kind] for kind in _grid_kinds(run))))


def missing_cells(run: RunSpec, row: Mapping[str, Any] | None) -> list[dict[str, float]]:
    """The cells of ``run``'s evaluation grid that its finished ``row`` lacks, in grid order.

    Empty when the row lacks none, or when it is not the same run with a narrower grid.
    """
    if row is None or row.get("status") != "ok" or run.method not in GRID_METHODS:
        return []
    spec, wanted = row.get("spec"), run.to_dict()
    if not isinstance(spec, dict) or not run.eval_levels:
        return []
    before = spec.get("eval_levels")
    if not isinstance(before, dict) or set(before) != set(run.eval_levels):
        return []  # other kinds: another episode count per cell, another grid
    if {k: v for k, v in spec.items() if k != "eval_levels"} != {
        k: v for k, v in wanted.items() if k != "eval_levels"
    }:
        return []
    for kind, levels in before.items():
        if not isinstance(levels, list) or not set(_key(levels)) <= set(
            _key(run.eval_levels[kind])
        ):
            return []  # a level taken away: not a wider grid
    if all(set(_key(levels)) == set(_key(run.eval_levels[k])) for k, levels in before.items()):
        return []  # the grid the run was made with: nothing to add
    kinds = _grid_kinds(run)
    present = {
        _key(evaluation.get(f"noise_{kind}", 0.0) for kind in kinds)
        for evaluation in row.get("evaluations") or []
        if isinstance(evaluation, dict) and evaluation.get("role") == GRID_ROLE
    }
    return [
        dict(zip(kinds, map(float, combo))) for combo in _grid(run) if _key(combo) not in present
    ]


def extend_grid(run: RunSpec, row: Mapping[str, Any], where: Storage) -> dict[str, Any]:
    """Evaluate the cells ``row`` lacks (:func:`missing_cells`) with the run's final model and
    store the row with them (rows last: the grid files first), its spec now ``run``'s.

    The run folder is read from ``where`` into a scratch folder, so a sweep in an object store
    extends as a local one does; the grid's ``evaluation.csv``/``.json`` are rewritten whole,
    the earlier cells first.

    :return: the stored row.
    :raises ValueError: a row whose model is not in its run folder or not in the sweep folder
        at all, or a grid file that is not one ``evaluate`` wrote.
    """
    from sb3_robust_cl.run.evaluation import evaluate_run

    cells = missing_cells(run, row)
    if not cells:
        return dict(row)
    names = row.get("run_dir"), row.get("model")
    if not all(isinstance(name, str) and name for name in names):
        raise ValueError(
            f"run {run.run_id}: its row names no run folder or model, so its grid cannot be "
            "extended; delete its row to redo the run"
        )
    run_dir, model = PurePosixPath(names[0]), PurePosixPath(names[1])
    if not run_dir.is_relative_to(PurePosixPath("runs") / run.run_id) or not (
        model.is_relative_to(run_dir)
    ):
        raise ValueError(
            f"run {run.run_id}: its model {str(model)!r} is not in its own run folder "
            f"(runs/{run.run_id}/), so its grid cannot be extended; delete its row to redo it"
        )
    started = time.perf_counter()
    grid = run_dir / GRID_DIR
    episodes = grid_episodes(run)
    kinds = _grid_kinds(run)
    wanted = {_key(combo) for combo in _grid(run)}
    # scratch inside the sweep folder (the driver clears it at start), else the system's
    inside = None
    if where.local is not None:
        inside = where.local / INCOMING
        inside.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="grid-", dir=inside) as scratch:
        local = Path(scratch)
        unpack_folder(where.read_folder(str(run_dir)), local / run_dir)
        if not (local / model).is_file():
            raise ValueError(
                f"run {run.run_id}: its final model {str(model)!r} is not in the sweep folder "
                "(a copy without model zips?), so its grid cannot be extended"
            )
        adding = {_key(cell.values()) for cell in cells}
        earlier = _grid_rows(local / grid / "evaluation.json", run.run_id)
        if earlier is None:  # no grid file (a copy without them): the row's cells
            earlier = [
                {k: v for k, v in e.items() if k != "role"}
                for e in row.get("evaluations") or []
                if isinstance(e, dict) and e.get("role") == GRID_ROLE
            ]
        earlier = [  # an interrupted extension may have written some of the cells already
            kept
            for kept in earlier
            if _key(kept.get(f"noise_{kind}", 0.0) for kind in kinds) in wanted - adding
        ]
        rows = evaluate_run(
            local / model,
            {},
            cells=cells,
            n_episodes=episodes,
            seed=FINAL_EVAL_SEED + run.seed,
            n_envs=min(200, episodes),
            output=local / grid,
            print_table=False,
            keep_rows=earlier,
        )
        meta = json.loads((local / grid / "evaluation.json").read_text())
        meta["model"] = str(model)  # the sweep folder's path, not the scratch copy's
        where.write_bytes(str(grid / "evaluation.json"), json.dumps(meta, indent=2).encode())
        where.write_bytes(
            str(grid / "evaluation.csv"), (local / grid / "evaluation.csv").read_bytes()
        )
    added = {
        "cells": len(cells),
        "seconds": round(time.perf_counter() - started, 1),
        "versions": current_versions(),
    }
    extended = {
        **row,
        "evaluations": [*row["evaluations"], *row_evaluations(rows, GRID_ROLE)],
        "spec": run.to_dict(),
        "evaluations_added": [*(row.get("evaluations_added") or []), added],
    }
    ResultsStore(where).write_row(extended)
    return extended


def _grid_rows(path: Path, run_id: str) -> list[dict[str, Any]] | None:
    """The rows of a grid's ``evaluation.json``; None when there is no such file."""
    if not path.is_file():
        return None
    try:
        rows = json.loads(path.read_text())["rows"]
    except (ValueError, KeyError, TypeError):
        rows = None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ValueError(
            f"run {run_id}: {path.name} of its grid is not an evaluation file (no list of "
            "rows); delete its row to redo the run"
        )
    return rows
