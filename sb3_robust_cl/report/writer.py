"""Write a sweep report (:class:`sb3_robust_cl.report.tables.Report`) from sweep folders or
storage URIs into a folder, atomically: what ``sb3-robust-cl report`` calls. A storage URI
(``sweep --storage s3://bucket/prefix``) stands for a folder: its files are copied into a
temporary local folder first (credentials from the environment, as ``sweep``)."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from sb3_robust_cl.run.storage import is_uri

__all__ = ["write_report"]


def write_report(roots: str | Path | Sequence[str | Path], out: str | Path) -> Path:
    """Write ``out/report.md`` and its PNG plots from one sweep folder or several: made in a
    temporary folder inside ``out``, then each file fsynced and renamed into ``out``, so a
    reader never sees half a report file.

    :raises ValueError: when a folder is missing or holds no results, when two folders hold
        the same run, or when their thresholds differ.
    """
    from sb3_robust_cl.report.tables import Report

    if isinstance(roots, (str, Path)):
        roots = [roots]
    if not roots:
        raise ValueError("no sweep folder given: pass at least one (sweep -f DIR)")
    out = Path(out)
    for root in roots:  # a report inside a sweep's rows/ or runs/ would be read as its rows
        if not (isinstance(root, str) and is_uri(root)):
            for part in ("rows", "runs"):
                inner = Path(root).resolve() / part
                if out.resolve() == inner or out.resolve().is_relative_to(inner):
                    raise ValueError(
                        f"-o {str(out)!r} is inside the sweep folder's {part}/ ({str(inner)!r}): "
                        "write the report somewhere else"
                    )
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        with _local_copies(roots) as folders:
            for folder in folders:
                if not folder.is_dir():
                    raise ValueError(f"sweep folder {str(folder)!r} not found")
            # a URI's local copy is a temporary folder: the report names the URI
            names = [
                str(root) if isinstance(root, str) and _copied(root) else str(folder)
                for root, folder in zip(roots, folders, strict=True)
            ]
            Report(folders, staging, names=names).write()
        written = {path.name for path in staging.iterdir() if path.is_file()}
        for path in sorted(staging.iterdir()):
            if path.is_file():
                with open(path, "rb") as handle:
                    os.fsync(handle.fileno())
                os.replace(path, out / path.name)
        for stale in _earlier_plots(out, written):  # an earlier report's, not this one's
            stale.unlink()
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
    return out / "report.md"


def _copied(root: str) -> bool:
    """Whether ``root`` is a storage URI the report reads from a local copy."""
    return is_uri(root) and not root.startswith("file://")


def _earlier_plots(out: Path, written: set[str]) -> list[Path]:
    """The plots in ``out`` an earlier report wrote (named after one of the games) that this
    one did not: left there, the folder would show figures its report.md no longer has."""
    from sb3_robust_cl.envs.games import GAMES

    return [
        path
        for path in sorted(out.glob("*.png"))
        if path.name not in written and any(path.name.startswith(f"{game}_") for game in GAMES)
    ]


@contextlib.contextmanager
def _local_copies(roots: Sequence[str | Path]) -> Iterator[list[Path]]:
    """Each of ``roots`` as a local folder: a path as it is, a storage URI copied into a
    temporary folder (removed after), named as its URI's last part so the report names it."""
    from sb3_robust_cl.run.storage import Storage

    with tempfile.TemporaryDirectory(prefix="sb3-robust-cl-report-") as tmp:
        folders = []
        for k, root in enumerate(roots):
            if isinstance(root, str) and _copied(root):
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
