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
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        with _local_copies(roots) as folders:
            for folder in folders:
                if not folder.is_dir():
                    raise ValueError(f"sweep folder {str(folder)!r} not found")
            Report(folders, staging).write()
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
    return out / "report.md"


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
