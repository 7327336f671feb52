"""A run folder as a value: packed on a worker, shipped through Ray, unpacked elsewhere.

On a Ray cluster without a shared filesystem a run trains in a scratch folder of its worker;
its files travel to the sweep's driver as a ``dict`` of relative POSIX path -> bytes (a Ray
task result, or an object held by the sweep's inbox actor), and the driver writes them into
the sweep's storage. The same value carries a shared model to the runs that continue it, and
a run's last shipped save to the retry of a killed worker.

A bundle is bounded: a file above :data:`MAX_FILE_BYTES` or a folder above
:data:`MAX_BUNDLE_BYTES` is refused with a one-line error naming it (Ray's object store holds
the bundle in memory). A run's lock and the temporary files of its atomic writes are never
shipped. Bundles hold bytes only: nothing in one is unpickled or imported.

Example::

    files = pack_folder(Path("scratch/runs/r1"))
    unpack_folder(files, Path("elsewhere/runs/r1"))
"""

from __future__ import annotations

import json
import re
import sys
import threading
from collections.abc import Callable, Mapping
from pathlib import Path, PurePosixPath

from sb3_cl_callbacks import STATE_FILE
from sb3_cl_callbacks.persist import atomic_write_bytes

__all__ = [
    "MAX_BUNDLE_BYTES",
    "MAX_FILE_BYTES",
    "SaveWatcher",
    "bundle_bytes",
    "pack_folder",
    "relocate",
    "unpack_folder",
]

#: The largest file a run may ship (the paper's navigation runs: ~0.1 MB models, ~1 MB logs).
MAX_FILE_BYTES = 256 * 2**20
#: The largest run folder a run may ship at once.
MAX_BUNDLE_BYTES = 512 * 2**20
#: Files of a run folder that stay where they are: its lock, temporary files of atomic writes.
_LOCAL_ONLY = re.compile(r"^(\.train\.lock|\..+\.\d+\.tmp)$")
#: Files whose text names the run folder by its absolute path (rewritten by :func:`relocate`).
TENSORBOARD_RUN_FILE = "tensorboard_run.txt"
_PATH_KEYS = ("last_model_path", "latest_model_path")


def bundle_bytes(files: Mapping[str, bytes]) -> int:
    """The size of a bundle's contents."""
    return sum(len(data) for data in files.values())


def pack_folder(
    folder: Path,
    *,
    max_file_bytes: int = MAX_FILE_BYTES,
    max_bundle_bytes: int = MAX_BUNDLE_BYTES,
) -> dict[str, bytes]:
    """Every file below ``folder`` (relative POSIX path -> bytes), lock and temporary files
    left out; an empty dict when ``folder`` does not exist.

    :raises ValueError: a symbolic link, a file above ``max_file_bytes``, or a folder above
        ``max_bundle_bytes`` (one line: the file, its size, the cap, the fix).
    """
    out: dict[str, bytes] = {}
    if not folder.is_dir():
        return out
    total = 0
    for path in sorted(folder.rglob("*")):
        if _LOCAL_ONLY.match(path.name) or path.is_dir() and not path.is_symlink():
            continue
        if path.is_symlink():
            raise ValueError(
                f"{str(path)!r} is a symbolic link: a run folder ships whole files only; "
                "replace the link by the file it points to"
            )
        try:
            data = path.read_bytes()
        except FileNotFoundError:  # replaced by an atomic write meanwhile: the next ship has it
            continue
        if len(data) > max_file_bytes:
            raise ValueError(
                f"{str(path)!r} is {len(data):,} bytes, above the {max_file_bytes:,} a run may "
                "ship through Ray: keep fewer or smaller files in the run (e.g. no numbered "
                "checkpoints), or use a shared filesystem"
            )
        total += len(data)
        if total > max_bundle_bytes:
            raise ValueError(
                f"run folder {str(folder)!r} is above the {max_bundle_bytes:,} bytes a run may "
                "ship through Ray at once: keep fewer or smaller files in the run"
            )
        out[path.relative_to(folder).as_posix()] = data
    return out


def _inside(name: str) -> str:
    path = PurePosixPath(name)
    if path.is_absolute() or ".." in path.parts or not path.parts or "\\" in name:
        raise ValueError(f"a shipped file {name!r} is not a path inside its run folder")
    return path.as_posix()


def unpack_folder(files: Mapping[str, bytes], dest: Path) -> Path:
    """Write ``files`` (a :func:`pack_folder` bundle) below ``dest``, each atomically.

    :raises ValueError: a name that is not a relative path inside ``dest``.
    """
    names = {name: _inside(name) for name in files}
    dest.mkdir(parents=True, exist_ok=True)
    for name, rel in sorted(names.items()):
        atomic_write_bytes(dest / rel, files[name])
    return dest


def relocate(files: Mapping[str, bytes], old: str, new: str) -> dict[str, bytes]:
    """``files`` with the absolute paths a run wrote into them (the TensorBoard folder it logs
    to, the curriculum's checkpoints) moved from ``old`` (the run's folder where they were
    written) to ``new`` (where they go), so a resumed run appends to its own curves and finds
    its checkpoints, and the copy in the sweep's storage names its own files."""
    old, new = old.rstrip("/"), new.rstrip("/")
    out = dict(files)
    if old == new:
        return out
    for name, data in files.items():
        base = PurePosixPath(name).name
        if base == TENSORBOARD_RUN_FILE:
            text = data.decode("utf-8", errors="replace").strip()
            if text == old or text.startswith(old + "/"):
                out[name] = (new + text[len(old) :] + "\n").encode("utf-8")
        elif base == STATE_FILE:
            try:
                state = json.loads(data.decode("utf-8"))
            except (ValueError, UnicodeDecodeError):
                continue  # the curriculum's own reader reports a bad file
            if not isinstance(state, dict):
                continue
            moved = False
            for key in _PATH_KEYS:
                value = state.get(key)
                if isinstance(value, str) and (value == old or value.startswith(old + "/")):
                    state[key] = new + value[len(old) :]
                    moved = True
            if moved:
                out[name] = json.dumps(state, indent=1).encode("utf-8")
    return out


class SaveWatcher:
    """Ship ``folder`` (a run's scratch folder) with ``send`` each time the run saves a model.

    A thread polls, every ``poll`` seconds, the models of the run folder
    (``<algo>/<env>_1/*.zip``, which the run writes at its periodic saves, atomically); when
    one changed, it waits ``settle`` seconds (the curriculum state is written right after the
    model) and sends :func:`pack_folder` of ``folder``. ``send`` returns once the bundle is
    stored, so after :meth:`stop` every save that was sent is where ``send`` put it. A bundle
    that cannot be packed (above the caps) is reported on stderr and the run trains on; its
    final ship reports the same error in its row.

    :param folder: ``runs/<run_id>/`` in the worker's scratch folder.
    :param send: called with each bundle (e.g. a Ray actor call it waits for).
    """

    def __init__(
        self,
        folder: Path,
        send: Callable[[dict[str, bytes]], None],
        *,
        poll: float = 1.0,
        settle: float = 0.5,
    ) -> None:
        if poll <= 0 or settle < 0:
            raise ValueError(f"poll must be > 0 and settle >= 0, got {poll} and {settle}")
        self.folder, self.send, self.poll, self.settle = folder, send, poll, settle
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="ship-saves", daemon=True)
        self._seen: dict[str, int] = {}

    def __enter__(self) -> SaveWatcher:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        """Stop watching (waits for a ship in progress)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _models(self) -> dict[str, int]:
        found = {}
        for path in self.folder.glob("*/*_1/*.zip"):
            try:
                found[str(path)] = path.stat().st_mtime_ns
            except FileNotFoundError:
                continue
        return found

    def _watch(self) -> None:
        while not self._stop.wait(self.poll):
            models = self._models()
            if not models or models == self._seen:
                continue
            if self._stop.wait(self.settle):
                return
            self._seen = self._models()
            try:
                self.send(pack_folder(self.folder))
                self.sent += 1
            except Exception as error:  # the run trains on; its final ship says the same
                print(f"note: save of {self.folder.name} not shipped: {error}", file=sys.stderr)
