"""Where a sweep's results live: a local folder, or any URI fsspec opens (``s3://bucket/x``,
``memory://x``, ``gs://...`` with its fsspec package installed).

The sweep's driver is the only writer of its storage (rows, ``results.csv``, run folders); Ray
workers never see it (:mod:`sb3_robust_cl.run.shipping` brings their files to the driver). So a
cluster needs no shared filesystem, only the driver needs the storage's credentials, and those
come from the environment the way the fsspec back end reads them (``AWS_ACCESS_KEY_ID``,
``AWS_ENDPOINT_URL``, ...), never from the sweep file.

Atomic writes: a local folder (a plain path or ``file://``) gets today's temporary file,
fsync and rename; an object store has no rename, but one ``PUT`` of a whole object is atomic
(a reader sees the old object or the new one, never a part), which is what a file of ours is
written as. A run folder on an object store is replaced file by file, and its row, written
last, is what says the run finished.

Example::

    storage = Storage("memory://sweeps/cn")
    storage.write_bytes("rows/a.json", b"{}")
    assert storage.read_bytes("rows/a.json") == b"{}"
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

from sb3_cl_callbacks.persist import atomic_write_bytes

__all__ = ["INCOMING", "Storage", "is_uri"]

#: folder of a local storage where folders are put together before they are renamed in place
INCOMING = ".incoming"


def is_uri(location: str | os.PathLike[str]) -> bool:
    """Whether ``location`` is a URI (``scheme://...``) rather than a local path."""
    return isinstance(location, str) and "://" in location


def _relative(rel: str) -> str:
    """``rel`` as a clean relative POSIX path inside the storage.

    :raises ValueError: an absolute path or one with ``..``.
    """
    path = PurePosixPath(rel)
    if path.is_absolute() or ".." in path.parts or not path.parts:
        raise ValueError(f"{rel!r} is not a path inside the sweep storage: use a relative path")
    return path.as_posix()


def _below(name: str, top: str) -> str:
    """``name`` (a back end's path) relative to ``top`` (one of its folders)."""
    return PurePosixPath(name.lstrip("/")).relative_to(top.lstrip("/")).as_posix()


class Storage:
    """A sweep's storage: a local folder or an fsspec URI.

    :param location: a local path, ``file:///abs/path`` (the same as the path) or a URI whose
        scheme fsspec knows (``memory://``, ``s3://`` with s3fs installed).
    :raises ValueError: a URI whose scheme fsspec cannot open (one line, with the fix).
    """

    def __init__(self, location: str | os.PathLike[str]) -> None:
        self.fs: Any = None
        self.local: Path | None = None
        text = os.fspath(location)
        if is_uri(text) and not text.startswith("file://"):
            import fsspec

            try:
                fs, path = fsspec.core.url_to_fs(text)
            except (ImportError, ValueError) as error:
                scheme = text.split("://", 1)[0]
                raise ValueError(
                    f"--storage {text!r}: fsspec cannot open {scheme}:// "
                    f"({' '.join(str(error).split())[:160]}); install its back end (s3fs for "
                    "s3://, gcsfs for gs://) or use a local folder"
                ) from None
            self.fs = fs
            self.base = path.rstrip("/")
            self.url = text.rstrip("/")
        else:
            local = text[len("file://") :] if text.startswith("file://") else text
            self.local = Path(local).resolve()
            self.base = str(self.local)
            self.url = str(self.local)

    # ------------------------------------------------------------------ paths
    def path(self, rel: str) -> str:
        """The back end's own path of ``rel`` (a local path, or the URI's path part)."""
        rel = _relative(rel)
        if self.local is not None:
            return str(self.local / rel)
        return f"{self.base}/{rel}"

    def display(self, rel: str = "") -> str:
        """``rel`` as a user reads it (a path, or a URI)."""
        if not rel:
            return self.url
        return str(self.local / rel) if self.local is not None else f"{self.url}/{rel}"

    # ------------------------------------------------------------------ reading
    def read_bytes(self, rel: str) -> bytes | None:
        """The bytes of ``rel``, ``None`` when there is no such file."""
        try:
            if self.local is not None:
                return Path(self.path(rel)).read_bytes()
            return self.fs.cat_file(self.path(rel))
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            return None

    def exists(self, rel: str) -> bool:
        if self.local is not None:
            return Path(self.path(rel)).exists()
        return bool(self.fs.exists(self.path(rel)))

    def names(self, rel: str, suffix: str = "") -> list[str]:
        """Names of the files directly in folder ``rel`` ending in ``suffix``, sorted."""
        if self.local is not None:
            folder = Path(self.path(rel))
            if not folder.is_dir():
                return []
            return sorted(
                p.name for p in folder.iterdir() if p.is_file() and p.name.endswith(suffix)
            )
        try:
            entries = self.fs.ls(self.path(rel), detail=True)
        except FileNotFoundError:
            return []
        names = [PurePosixPath(e["name"]).name for e in entries if e.get("type") == "file"]
        return sorted(n for n in names if n.endswith(suffix))

    def read_folder(self, rel: str) -> dict[str, bytes]:
        """Every file below folder ``rel``, by its path relative to ``rel``."""
        out: dict[str, bytes] = {}
        if self.local is not None:
            folder = Path(self.path(rel))
            if not folder.is_dir():
                return out
            for path in sorted(folder.rglob("*")):
                if path.is_file() and not path.is_symlink():
                    out[path.relative_to(folder).as_posix()] = path.read_bytes()
            return out
        top = self.path(rel)
        try:
            found = self.fs.find(top)
        except FileNotFoundError:
            return out
        for name in sorted(found):
            out[_below(name, top)] = self.fs.cat_file(name)
        return out

    # ------------------------------------------------------------------ writing
    def write_bytes(self, rel: str, data: bytes) -> None:
        """Write ``data`` to ``rel`` atomically (see the module doc for what that is where)."""
        if self.local is not None:
            atomic_write_bytes(self.path(rel), data)
            return
        path = self.path(rel)
        self.fs.makedirs(str(PurePosixPath(path).parent), exist_ok=True)
        self.fs.pipe_file(path, data)  # one PUT: the whole object or the old one

    def remove(self, rel: str) -> None:
        """Remove file ``rel`` if it is there."""
        if self.local is not None:
            Path(self.path(rel)).unlink(missing_ok=True)
        elif self.fs.exists(self.path(rel)):
            self.fs.rm_file(self.path(rel))

    def make_folder(self, rel: str) -> None:
        """Make folder ``rel`` if it is missing (a local folder; an object store has no empty
        folders, so nothing is written there)."""
        if self.local is not None:
            Path(self.path(rel)).mkdir(parents=True, exist_ok=True)

    def write_text(self, rel: str, text: str) -> None:
        self.write_bytes(rel, text.encode("utf-8"))

    def replace_folder(self, rel: str, files: Mapping[str, bytes]) -> None:
        """Make folder ``rel`` hold exactly ``files`` (relative path -> bytes).

        Local: the files are written into a temporary folder in the storage's ``.incoming/``,
        which then takes ``rel``'s place by rename (the old folder is renamed away first and
        removed after), so a reader sees the old folder or the new one (or, for a moment
        between the two renames, none). Object store: each file is one PUT, and
        the files ``files`` no longer holds are removed after.
        """
        names = {_relative(name) for name in files}
        if self.local is not None:
            target = Path(self.path(rel))
            target.parent.mkdir(parents=True, exist_ok=True)
            incoming = self.local / INCOMING  # beside, not in, the folder's parent: readers
            incoming.mkdir(exist_ok=True)  # listing it (runs/) see only whole folders
            staging = Path(tempfile.mkdtemp(prefix=f"{target.name}.", dir=incoming))
            try:
                for name in sorted(names):
                    atomic_write_bytes(staging / name, files[name])
                old = None
                if target.exists():
                    old = incoming / f"{target.name}.{os.getpid()}.old"
                    shutil.rmtree(old, ignore_errors=True)
                    os.replace(target, old)
                os.replace(staging, target)
            except BaseException:
                shutil.rmtree(staging, ignore_errors=True)
                raise
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            return
        for name in sorted(names):
            self.write_bytes(f"{rel}/{name}", files[name])
        for name in self.read_folder_names(rel) - names:
            self.fs.rm_file(self.path(f"{rel}/{name}"))

    def read_folder_names(self, rel: str) -> set[str]:
        """The relative paths of the files below folder ``rel`` (object stores)."""
        if self.local is not None:
            folder = Path(self.path(rel))
            return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
        try:
            found = self.fs.find(self.path(rel))
        except FileNotFoundError:
            return set()
        return {_below(name, self.path(rel)) for name in found}

    def download(self, dest: Path) -> Path:
        """Copy the whole storage into the local folder ``dest`` (for ``report``)."""
        dest.mkdir(parents=True, exist_ok=True)
        if self.local is not None:
            shutil.copytree(self.local, dest, dirs_exist_ok=True)
            return dest
        if not self.fs.exists(self.base):
            return dest
        for name in sorted(self.fs.find(self.base)):
            atomic_write_bytes(dest / _relative(_below(name, self.base)), self.fs.cat_file(name))
        return dest
