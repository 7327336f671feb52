"""``sb3-robust-cl report DIR [DIR ...] -o OUT``: the paper's tables and plots from the results
of one sweep, or of several in one report (the paper's three games: three sweep folders).

Writes ``OUT/report.md`` and PNG plots beside it (contents in ``docs/sweeps.md``):

- per game and kind, the paper's Table 1 form: success mean +- std at each level for the
  baseline (trained at that level) and the curriculum (its model evaluated at that level);
  reward noise as converged yes/no; the highest mastered level per method in bold;
- two kinds at once: the levels each curriculum run reached, and the (obs, action) success grid;
- bar plots of the highest mastered level per kind and method with 95% bootstrap confidence
  intervals over seeds (the mean; the interquartile mean with 4 seeds or more, as rliable);
  when the rows record both success rules (held and the paper's any-step rule, from the same
  episodes), the highest mastered rows and table under each;
- the model selection the rows were made with, and, when curriculum runs evaluated their last
  confirmed model beside the returned one, both at the mastered levels;
- success against noise level per method; curriculum level against timesteps (from
  ``curriculum_state.json``); training curves read back from TensorBoard logs (tbparse).

A storage URI (``sweep --storage s3://bucket/prefix``) stands for a folder too: its files are
copied into a temporary local folder first (credentials from the environment, as ``sweep``).

Success mean +- std pools the evaluation episodes of every seed (the paper's "0.94 +- 0.2" is
over episodes); the confidence intervals are over seeds. matplotlib is imported only here.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from sb3_robust_cl.commands.arguments import PROG, CliError, add_verbose, check_folder

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run", "write_report"]

SUMMARY = "tables and plots from one sweep folder or several (one report)"
EXAMPLE = f"{PROG} report sweeps/smoke -o sweeps/smoke/report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``report``'s flags."""
    parser.add_argument(
        "folders",
        metavar="DIR",
        nargs="+",
        help="sweep folders (sweep -f DIR) or storage URIs (sweep --storage URI), one or more",
    )
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="report folder")
    add_verbose(parser)


def write_report(roots: str | Path | Sequence[str | Path], out: str | Path) -> Path:
    """Write ``out/report.md`` and its PNG plots from one sweep folder or several.

    :raises ValueError: when a folder is missing or holds no results, when two folders hold
        the same run, or when their thresholds differ.
    """
    from sb3_robust_cl.report.tables import Report

    if isinstance(roots, (str, Path)):
        roots = [roots]
    if not roots:
        raise ValueError("no sweep folder given: pass at least one (sweep -f DIR)")
    with _local_copies(roots) as folders:
        for folder in folders:
            if not folder.is_dir():
                raise ValueError(f"sweep folder {str(folder)!r} not found")
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        return Report(folders, out).write()


@contextlib.contextmanager
def _local_copies(roots: Sequence[str | Path]) -> Iterator[list[Path]]:
    """Each of ``roots`` as a local folder: a path as it is, a storage URI copied into a
    temporary folder (removed after), named as its URI's last part so the report names it."""
    from sb3_robust_cl.run.storage import Storage, is_uri

    with tempfile.TemporaryDirectory(prefix="sb3-robust-cl-report-") as tmp:
        folders = []
        for k, root in enumerate(roots):
            if isinstance(root, str) and is_uri(root) and not root.startswith("file://"):
                storage = Storage(root)
                name = root.rstrip("/").rsplit("/", 1)[-1] or "storage"
                folder = storage.download(Path(tmp) / str(k) / name)
                if not any(folder.iterdir()):
                    raise ValueError(f"no results in {root!r}: nothing stored there")
                folders.append(folder)
            else:
                folders.append(
                    Path(str(root)[len("file://") :] if str(root).startswith("file://") else root)
                )
        yield folders


def run(args: argparse.Namespace) -> int:
    """``report.md`` and its plots are made in a temporary folder inside OUT, then each file
    is fsynced and renamed into OUT: a reader never sees half a report file."""
    from sb3_robust_cl.run.storage import Storage, is_uri

    for folder in args.folders:
        if is_uri(folder):
            Storage(folder)  # an unknown scheme: one line, exit 2
        elif not Path(folder).is_dir():
            raise CliError(f"report: sweep folder {folder!r} not found")
    out = check_folder(args.output, "-o/--output")
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        write_report(args.folders, staging)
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
