"""A sweep's runs on Ray workers that share no filesystem with the driver.

Worker side (:func:`run_in_scratch`): a run trains in a fresh scratch folder of its worker
(below :func:`tempfile.gettempdir`, so ``TMPDIR`` of the worker's ``ray start`` picks the
disk); a shared model it continues arrives as a bundle (:func:`shared_model_bundle`); each
periodic save of the run is shipped to the sweep's :class:`RunInbox` actor; a retried task
(its worker died) continues from the last save the inbox holds; the finished run's folder
returns with its row as the task's result, and the scratch folder is removed.

Driver side: :func:`store_run_files` writes a shipped folder into the sweep's storage
(:class:`~sb3_robust_cl.run.storage.Storage`), :func:`saved_bundle` reads one back for a run
that a killed driver left unfinished. Everything travels as bytes (rows as JSON values):
nothing shipped is unpickled or imported.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePosixPath
from typing import IO, Any

from sb3_cl_callbacks.persist import vecnormalize_path
from sb3_robust_cl.config.code import trusted_code
from sb3_robust_cl.config.sweep_file import RunSpec
from sb3_robust_cl.run.layout import STATISTICS_FILE
from sb3_robust_cl.run.results import ResultsStore
from sb3_robust_cl.run.shipping import SaveWatcher, pack_folder, relocate, unpack_folder
from sb3_robust_cl.run.sweep_run import base_row, execute_run, one_line

__all__ = [
    "RunInbox",
    "failed_row",
    "remove_dead_scratch",
    "run_in_scratch",
    "saved_bundle",
    "shared_model_bundle",
    "store_run_files",
]

#: seconds between a worker's looks at its run's saved models
WATCH_SECONDS = 0.5
#: a run's scratch folder: ``<tmp>/sb3-robust-cl-run-XXXX/``, locked by its worker
SCRATCH_PREFIX = "sb3-robust-cl-run-"
SCRATCH_LOCK = ".scratch.lock"


class RunInbox:
    """The latest shipped save of each run in flight (a Ray actor; see :func:`run_in_scratch`).

    A save is ``(origin, files)``: the scratch path its files were written in, and a
    :func:`~sb3_robust_cl.run.shipping.pack_folder` bundle. Workers :meth:`put` saves, a
    retried task reads its run's :meth:`latest`, the driver :meth:`take` s the new ones to
    write them into the sweep's storage and :meth:`forget` s a run once it has finished.
    """

    def __init__(self) -> None:
        self._latest: dict[str, tuple[str, dict[str, bytes]]] = {}
        self._new: set[str] = set()

    def put(self, run_id: str, origin: str, files: dict[str, bytes]) -> None:
        self._latest[run_id] = (origin, files)
        self._new.add(run_id)

    def latest(self, run_id: str) -> tuple[str, dict[str, bytes]] | None:
        return self._latest.get(run_id)

    def take(self) -> list[tuple[str, str, dict[str, bytes]]]:
        out = [(run_id, *self._latest[run_id]) for run_id in sorted(self._new)]
        self._new.clear()
        return out

    def forget(self, run_id: str) -> None:
        self._latest.pop(run_id, None)
        self._new.discard(run_id)


# --------------------------------------------------------------------------- worker side
def run_in_scratch(
    run: RunSpec,
    trusted: Sequence[str],
    shared: Mapping[str, Any] | None,
    inbox: Any,
    saves: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Execute ``run`` in a scratch folder of this worker; returns ``{"row", "files",
    "origin"}``: its row, its run folder's files and the path they were written in.

    :param shared: the shared model ``run`` continues (:func:`shared_model_bundle`), or None.
    :param inbox: the sweep's :class:`RunInbox` actor handle, or None (no periodic ships).
    :param saves: ``save_freq``/``save_minutes`` of the run's periodic saves.
    """
    import ray

    remove_dead_scratch()
    scratch = Path(tempfile.mkdtemp(prefix=SCRATCH_PREFIX))
    lock = _hold(scratch / SCRATCH_LOCK)
    run_root = scratch / "runs" / run.run_id
    try:
        if shared:
            unpack_folder(shared["files"], scratch)
            ResultsStore(scratch).write_row(shared["row"])
        latest = None if inbox is None else ray.get(inbox.latest.remote(run.run_id))

        def send(files: dict[str, bytes]) -> None:
            ray.get(inbox.put.remote(run.run_id, str(run_root), files))

        watcher = (
            SaveWatcher(run_root, send, poll=WATCH_SECONDS)
            if inbox is not None
            else contextlib.nullcontext()
        )
        with trusted_code(trusted), watcher:  # stopped (its last ship stored) on the way out
            row = execute_run(
                run,
                scratch,
                resume_files=latest[1] if latest else None,
                resume_origin=latest[0] if latest else "",
                saves=saves,
            )
        try:
            files = pack_folder(run_root)
        except ValueError as error:  # above the caps: the row says so, the driver keeps none
            row = {**row, "status": "failed", "error": one_line(error)}
            files = {}
        return {"row": row, "files": files, "origin": str(run_root)}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        lock.close()


def _hold(path: Path) -> IO[str]:
    """Lock ``path`` for as long as this process lives (or the file is closed)."""
    import fcntl

    handle = open(path, "a+")  # noqa: SIM115 - held for the run, closed after
    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return handle


def remove_dead_scratch() -> int:
    """Remove the scratch folders of this node whose worker died (killed: no ``finally``
    ran): those whose lock nobody holds. Returns how many were removed."""
    import fcntl

    removed = 0
    for folder in Path(tempfile.gettempdir()).glob(f"{SCRATCH_PREFIX}*"):
        lock = folder / SCRATCH_LOCK
        if folder.is_symlink() or not lock.is_file():
            continue
        try:
            with open(lock, "a+") as handle:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                shutil.rmtree(folder, ignore_errors=True)
                removed += 1
        except OSError:  # held: its run is alive (BlockingIOError), or gone meanwhile
            continue
    return removed


# --------------------------------------------------------------------------- driver side
def shared_model_bundle(store: ResultsStore, run_id: str) -> dict[str, Any]:
    """What a run continuing ``run_id``'s shared model needs on its worker: that run's row and
    its model zip with the VecNormalize statistics beside it (``<name>_vecnormalize.npz`` or
    the run's ``<env>/vecnormalize.npz``), by their paths in the sweep folder.

    :raises ValueError: the run has not finished, or its model is missing from the storage.
    """
    row = store.read_row(run_id)
    if row is None or row.get("status") != "ok" or not row.get("model"):
        raise ValueError(f"the shared model {run_id} has not finished: run it first")
    model = PurePosixPath(row["model"])
    data = store.storage.read_bytes(model.as_posix())
    if data is None:
        raise ValueError(
            f"the shared model {store.storage.display(model.as_posix())!r} is missing: delete "
            f"rows/{run_id}.json to train it again"
        )
    files = {model.as_posix(): data}
    for stats in (
        PurePosixPath(vecnormalize_path(model).as_posix()),
        model.parent / model.stem / STATISTICS_FILE,
    ):
        found = store.storage.read_bytes(stats.as_posix())
        if found is not None:
            files[stats.as_posix()] = found
    return {"row": row, "files": files}


def store_run_files(
    store: ResultsStore, run_id: str, origin: str, files: Mapping[str, bytes]
) -> None:
    """Make the storage's ``runs/<run_id>/`` hold ``files`` (written in ``origin``), their
    absolute paths moved to the storage's own (:func:`~sb3_robust_cl.run.shipping.relocate`)."""
    if not files:  # nothing shipped (above the caps): keep the last save there is
        return
    rel = f"runs/{run_id}"
    store.storage.replace_folder(rel, relocate(files, origin, store.storage.display(rel)))


def saved_bundle(store: ResultsStore, run_id: str) -> tuple[str, dict[str, bytes]] | None:
    """The last save of ``run_id`` in the storage (a run a killed driver left without a row)
    as ``(origin, files)``, or None when there is none."""
    rel = f"runs/{run_id}"
    files = store.storage.read_folder(rel)
    return (store.storage.display(rel), files) if files else None


def failed_row(run: RunSpec, error: BaseException, seconds: float) -> dict[str, Any]:
    """The row of a run whose task did not return (its worker died on every attempt)."""
    return {**base_row(run), "error": one_line(error), "wall_seconds": round(seconds, 2)}
