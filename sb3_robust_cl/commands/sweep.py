"""``sb3-robust-cl sweep``: a grid of baseline and curriculum runs, each a Ray task.

A sweep file (``zoo_configs/sweeps/*.yml``, format in ``docs/sweeps.md``) names games,
methods, seeds, budgets and evaluation settings. :func:`load_sweep` validates it and expands it
into :class:`RunSpec` s with ids that depend only on the grid (game, method, kinds, levels,
SkipAhead, seed), so running the same command again skips the runs already finished.
:func:`run_sweep` runs the rest on a local or remote Ray cluster; every run trains with
:func:`sb3_robust_cl.run.training.train` in a scratch folder of its worker, evaluates with
:func:`sb3_robust_cl.run.evaluation.evaluate_run`, and its folder travels back through Ray
(:mod:`sb3_robust_cl.run.remote`): the driver alone writes ``runs/<run_id>/`` and the row
(:mod:`sb3_robust_cl.run.results`) into the sweep's storage (``DIR``, or ``--storage URI``),
so the cluster needs no shared filesystem.

Example::

    sweep = load_sweep("zoo_configs/sweeps/smoke.yml")
    print(len(sweep.runs), sweep.runs[0].run_id)
    run_sweep(sweep, "sweeps/smoke")
"""

from __future__ import annotations

import argparse

from sb3_robust_cl.commands.arguments import check_folder
from sb3_robust_cl.config.sweep_file import load_sweep
from sb3_robust_cl.run.storage import Storage, is_uri
from sb3_robust_cl.run.sweep_driver import check_configs, plan, run_sweep

__all__ = ["run"]


def run(args: argparse.Namespace) -> int:

    check_folder(args.folder, "-f/--folder")
    storage = getattr(args, "storage", None)
    if storage is not None:
        if not is_uri(storage):
            check_folder(storage, "--storage")
        Storage(storage)  # an unknown scheme: one line, exit 2
    sweep = load_sweep(args.sweep_file)
    if args.dry_run:  # resolves every run's config, builds nothing
        check_configs(sweep, build=False)
        for run, state in plan(sweep, storage or args.folder):
            print(f"{state:8} {run.run_id}  ({run.budget} agent-steps)")
        return 0
    summary = run_sweep(
        sweep,
        args.folder,
        storage=storage,
        address=args.address,
        max_concurrent=args.max_concurrent,
    )
    return 1 if summary.failed else 0
