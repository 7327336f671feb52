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

from sb3_robust_cl.commands.arguments import (
    PROG,
    CliError,
    add_trust_flags,
    add_verbose,
    check_folder,
    positive_int,
)

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run"]

SUMMARY = "run a grid of baseline, curriculum and domain-randomisation runs on Ray"
EXAMPLE = f"{PROG} sweep zoo_configs/sweeps/smoke.yml -f sweeps/smoke --max-concurrent 2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``sweep``'s flags."""
    parser.add_argument("sweep_file", metavar="SWEEP.yml", help="e.g. zoo_configs/sweeps/smoke.yml")
    parser.add_argument("-f", "--folder", required=True, metavar="DIR", help="results and runs")
    parser.add_argument(
        "--storage",
        default=None,
        metavar="URI",
        help="where rows, results.csv and run folders go: a folder or a URI fsspec opens "
        "(s3://bucket/prefix, credentials from the environment); none: DIR",
    )
    parser.add_argument("--address", default=None, help="join this Ray cluster; none: local")
    parser.add_argument(
        "--max-concurrent",
        type=positive_int,
        default=None,
        metavar="N",
        help="runs at once; none: CPUs",
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="check every run's configuration (nothing is built or trained) and list their state",
    )
    add_trust_flags(parser, pickle=False)
    add_verbose(parser)


def run(args: argparse.Namespace) -> int:
    from sb3_robust_cl.config.sweep_file import load_sweep
    from sb3_robust_cl.run.storage import Storage, is_uri
    from sb3_robust_cl.run.sweep_driver import check_configs, plan, run_sweep

    check_folder(args.folder, "-f/--folder")
    storage = getattr(args, "storage", None)
    if storage is not None:
        if storage.startswith("file://"):  # a local folder by another name: checked as one
            if not storage[len("file://") :]:
                raise CliError("--storage 'file://' names no folder: give file:///path/to/dir")
            check_folder(storage[len("file://") :], "--storage")
        elif not is_uri(storage):
            check_folder(storage, "--storage")
        Storage(storage)  # an unknown scheme: one line, exit 2
    sweep = load_sweep(args.sweep_file)
    if args.dry_run:  # resolves every run's config, builds nothing
        from sb3_robust_cl.run.grid_extension import missing_cells
        from sb3_robust_cl.run.results import ResultsStore

        check_configs(sweep, build=False)
        store = ResultsStore(Storage(storage or args.folder))
        for run, state in plan(sweep, storage or args.folder):
            cells = (
                len(missing_cells(run, store.read_row(run.run_id))) if state == "finished" else 0
            )
            more = f"; {cells} grid cell(s) to evaluate" if cells else ""
            print(f"{state:8} {run.run_id}  ({run.budget} agent-steps{more})")
        return 0
    summary = run_sweep(
        sweep,
        args.folder,
        storage=storage,
        address=args.address,
        max_concurrent=args.max_concurrent,
    )
    return 1 if summary.failed else 0
