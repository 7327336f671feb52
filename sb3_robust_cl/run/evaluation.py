"""``sb3-robust-cl evaluate``: a saved model over a grid of noise levels, as a table, CSV and JSON.

The game and its settings come from the run folder's ``<env>/config.yml``; flags override
them. Reward noise never acts at evaluation. ``success_mean`` is the run's own success rule
(``env_kwargs.success_rule``, or ``success_rule=``); ``success_any_mean`` and
``success_held_mean`` (and their std) are both rules read from the same episodes. The model
is loaded without unpickling anything (:mod:`sb3_robust_cl.run.models`) unless
``trust_pickle``; ``evaluation.csv``/``.json`` are written atomically.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.persist import atomic_write_text
from sb3_robust_cl.config.checks import MAX_COPIES, check_count
from sb3_robust_cl.noise.levels import parse_noise
from sb3_robust_cl.noise.registry import NOISE_KINDS, evaluable
from sb3_robust_cl.run.episodes import RECORDED_RULES, evaluate_games
from sb3_robust_cl.run.saved import open_run
from sb3_robust_cl.run.versions import current_versions

__all__ = ["evaluate_run"]


def evaluate_run(
    model: str | Path,
    levels: Mapping[str, Sequence[float]],
    *,
    n_episodes: int = 1000,
    seed: int = 0,
    n_envs: int = 200,
    deterministic: bool = True,
    success_rule: str | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    output: str | Path | None = None,
    print_table: bool = True,
    trust_pickle: bool = False,
    cells: Sequence[Mapping[str, float]] | None = None,
    keep_rows: Sequence[Mapping[str, Any]] = (),
) -> list[dict[str, Any]]:
    """Evaluate ``model`` at every combination of ``levels`` (kinds left out are at 0).

    Each combination is evaluated on episodes seeded ``seed`` alone, so a level's result does
    not depend on which other levels are evaluated beside it.

    :param trust_pickle: load the model and statistics the SB3 way, unpickling them (only
        for files you trust; this project's own runs never need it).
    :param cells: evaluate these combinations (each a mapping kind -> level over the same
        kinds) instead of every combination of ``levels``, which is then not read (pass
        ``{}``).
    :param keep_rows: rows of an earlier evaluation of the same model written into the same
        files before the new ones (a grid extended by more cells); only the new rows are
        returned.
    """
    n_episodes = check_count(n_episodes, "--n-episodes", high=10**7)
    n_envs = check_count(n_envs, "--n-envs", high=MAX_COPIES, reason="copies")
    acting = list(evaluable(dict.fromkeys(NOISE_KINDS)))
    for kind in set(levels) - set(acting):
        raise ValueError(f"{kind} noise never acts at evaluation: leave it out of the levels")
    if cells is not None:
        named = {k for cell in cells for k in cell}
        for kind in named - set(acting):
            raise ValueError(f"{kind} noise never acts at evaluation: leave it out of the cells")
        kinds = [k for k in acting if k in named] or acting[:1]
        if any(set(cell) != set(kinds) for cell in cells):
            raise ValueError(f"every cell must name the same kinds ({', '.join(kinds)})")
        combos = [tuple(float(cell[k]) for k in kinds) for cell in cells]
        if not combos:
            raise ValueError("`cells` is empty: give at least one combination of levels")
    else:
        kinds = [k for k in acting if k in levels] or acting[:1]
        combos = list(itertools.product(*[levels.get(k, [0.0]) for k in kinds]))
    grid = [parse_noise(dict(zip(kinds, combo)), "--noise") for combo in combos]  # checked once
    overrides = dict(env_kwargs or {})
    if success_rule:
        overrides["success_rule"] = success_rule
    run = open_run(model, env_kwargs=overrides, trust_pickle=trust_pickle)
    config, zip_path, env = run.config, run.zip_path, run.config.env
    copies = min(n_envs, n_episodes)
    rows = []
    for combo, checked in zip(combos, grid):
        noise = dict(zip(kinds, combo))
        venv = run.make_env(checked, seed=seed, n_envs=copies)
        model_obj = run.model
        start = time.perf_counter()
        stats = evaluate_games(model_obj, venv, n_episodes, deterministic=deterministic)
        venv.close()
        rows.append(
            {
                **{f"noise_{k}": v for k, v in noise.items()},
                **stats.summary(),
                "seconds": round(time.perf_counter() - start, 2),
            }
        )
    out_dir = Path(output) if output else run.run_dir
    # into the run folder, the run's own model writes evaluation.*; another zip of the run
    # (best_model.zip, a checkpoint) evaluation_<stem>.*, so it never overwrites the run's
    stem = "evaluation" if output or zip_path.stem == env else f"evaluation_{zip_path.stem}"
    written = [*keep_rows, *rows]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(dict.fromkeys(k for r in written for k in r)))
    writer.writeheader()
    writer.writerows(written)
    atomic_write_text(out_dir / f"{stem}.csv", buffer.getvalue())
    meta = {
        "model": str(zip_path),
        "env": env,
        "algo": config.algo,
        "n_episodes": n_episodes,
        "seed": seed,
        "n_envs": copies,  # the episodes are the seed's and the copies' (each its own stream)
        "deterministic": deterministic,
        "success_rule": config.env_kwargs.get("success_rule", "held"),
        "versions": current_versions(),
    }
    atomic_write_text(out_dir / f"{stem}.json", json.dumps({**meta, "rows": written}, indent=2))
    if print_table:
        _print(rows, meta, out_dir, stem)
    return rows


def _print(rows: list[dict[str, Any]], meta: dict[str, Any], out_dir: Path, stem: str) -> None:
    from rich.console import Console
    from rich.table import Table

    policy = "deterministic" if meta["deterministic"] else "stochastic"
    table = Table(
        title=f"{Path(meta['model']).name} ({meta['env']}, {meta['algo']}, {policy} actions): "
        f"success rule {meta['success_rule']!r}"
    )
    noise_cols = [k for k in rows[0] if k.startswith("noise_")]
    for col in [*noise_cols, "success", "true return", "episodes"]:
        table.add_column(col, justify="right")
    for row in rows:
        table.add_row(
            *[f"{row[c]:g}" for c in noise_cols],
            f"{row['success_mean']:.3f} +- {row['success_std']:.3f}",
            f"{row['return_mean']:.2f} +- {row['return_std']:.2f}",
            str(row["episodes"]),
        )
    console = Console()
    console.print(table)
    rules = [r for r in RECORDED_RULES if f"success_{r}_mean" in rows[0]]
    if rules:  # too wide for the table: the files hold them
        console.print(
            "success under each rule, from the same episodes: columns "
            + ", ".join(f"success_{r}_mean" for r in rules)
            + " of the files below"
        )
    console.print(f"written: {out_dir / (stem + '.csv')}, {out_dir / (stem + '.json')}")
