"""The sweep driver: the unfinished runs of a sweep as Ray tasks, one CPU each, on a local or
remote Ray; their folders and periodic saves come back through Ray and only the driver writes
the sweep's storage (rows last). ``sb3-robust-cl sweep`` (:mod:`sb3_robust_cl.commands.sweep`)
parses its flags and calls :func:`run_sweep`.

Example::

    sweep = load_sweep("zoo_configs/sweeps/smoke.yml")
    run_sweep(sweep, "sweeps/smoke")
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import shutil
import signal
import time
from collections import deque
from collections.abc import Container, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.persist import remove_stale_temp_files
from sb3_robust_cl.config.code import trusted_packages
from sb3_robust_cl.config.sweep_file import RunSpec, Sweep
from sb3_robust_cl.run.grid_extension import extend_grid, missing_cells
from sb3_robust_cl.run.interrupts import interrupt_on_sigterm
from sb3_robust_cl.run.ladders import SKIPPED, Ladders
from sb3_robust_cl.run.layout import ARGS_FILE
from sb3_robust_cl.run.local_ray import (
    RAY_SESSION_FILE,
    cleanup_local_ray,
    record_local_ray,
    register_shutdown_at_exit,
)
from sb3_robust_cl.run.results import ROWS_DIR, ResultsStore
from sb3_robust_cl.run.storage import INCOMING, Storage
from sb3_robust_cl.run.sweep_run import base_row, build_run_config, one_line

__all__ = ["SweepSummary", "check_configs", "plan", "run_sweep"]

#: Times Ray runs a task again after its worker died (killed, out of memory) *(code)*.
RUN_RETRIES = 2
#: the file a driver holds locked while it runs on a folder
LOCK_FILE = ".sweep.lock"


#: seconds the driver waits for a finished run before it looks for shipped saves again
POLL_SECONDS = 0.5


def _execute_task(
    run: RunSpec,
    trusted: Sequence[str],
    shared: Mapping[str, Any] | None,
    inbox: Any,
    saves: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """One run on a worker, in its own scratch folder (:func:`run_in_scratch`); the driver's
    --trust-code travels with the task: a worker is another process."""
    from sb3_robust_cl.run.remote import run_in_scratch

    return run_in_scratch(run, trusted, shared, inbox, saves)


# --------------------------------------------------------------------------- the driver
@dataclass
class SweepSummary:
    """What a :func:`run_sweep` call did."""

    total: int
    skipped: int
    ok: int = 0
    failed: int = 0
    failed_ids: list[str] = field(default_factory=list)
    seconds: float = 0.0
    #: ladder levels not trained: the levels right below failed on every seed
    skipped_levels: int = 0
    #: finished runs whose grid got the cells a wider ``eval_levels`` adds
    extended: int = 0


def check_configs(sweep: Sweep, *, build: bool = True) -> None:
    """Resolve every run's configuration (its zoo entry, the sweep's overrides, its levels or
    curriculum block) and, with ``build``, build its envs, model and curriculum once (cheaply,
    without training: :func:`sb3_robust_cl.run.training.check_run`), before any Ray task. Runs that
    differ only in their fixed levels or seed share one build. A run that would fail on Ray
    fails here: a one-line ``ValueError`` naming it."""
    from sb3_robust_cl.run.training import check_run

    built = set()
    for run in sweep.runs:
        try:
            config = build_run_config(run)
            curriculum = run.method == "curriculum"
            key = json.dumps(
                [
                    run.algo,
                    run.game,
                    run.conf_file,
                    run.hyperparams,
                    run.env_kwargs,
                    list(run.kinds) if curriculum else None,
                    run.skip_ahead,
                    run.curriculum,
                ],
                sort_keys=True,
                default=str,
            )
            if build and key not in built:
                built.add(key)
                check_run(
                    config,
                    curriculum_kinds=list(run.kinds) if curriculum else None,
                    skip_ahead=run.skip_ahead if curriculum else None,
                    eval_freq=0,
                )
        except ValueError as error:
            raise ValueError(f"{run.run_id}: {' '.join(str(error).split())}") from None


@contextlib.contextmanager
def _sweep_lock(root: Path) -> Iterator[None]:
    """One driver per sweep folder (the lock goes away with the process, even on SIGKILL).
    The lock file is opened without following a link and without truncating: it never
    writes anywhere but in ``root``."""
    import fcntl

    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as error:
        raise ValueError(
            f"cannot open the lock {str(path)!r} ({error.strerror}): a sweep locks its folder "
            "with a file of its own; replace a link there by nothing"
        ) from None
    with os.fdopen(fd, "r+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(
                f"another sweep is running on {str(root)!r}: wait for it, or use another -f folder"
            ) from None
        yield


def plan(sweep: Sweep, root: str | Path) -> list[tuple[RunSpec, str]]:
    """Each run with its state in ``root``: ``finished``, ``failed``, ``skipped`` (a ladder
    level not trained: decided again when the sweep runs) or ``todo``."""
    store = ResultsStore(root)
    out = []
    for run in sweep.runs:
        row = store.read_row(run.run_id)
        status = None if row is None else row.get("status")
        state = {None: "todo", "ok": "finished", SKIPPED: "skipped"}.get(status, "failed")
        out.append((run, state))
    return out


def run_sweep(
    sweep: Sweep,
    root: str | Path,
    *,
    storage: str | None = None,
    address: str | None = None,
    max_concurrent: int | None = None,
    console: Any = None,
    save_freq: int | None = None,
    save_minutes: float | None = None,
) -> SweepSummary:
    """Run the unfinished runs of ``sweep`` as Ray tasks, storing rows in ``root`` (or
    ``storage``).

    With Ray already initialised (e.g. by a test) that instance is used; otherwise ``address``
    joins a running cluster (``ray start --head`` prints it) and no address starts a local Ray
    with this machine's CPUs. One CPU per run; at most ``max_concurrent`` runs in flight
    (default: the cluster's CPUs). Workers need no shared filesystem: runs train in scratch
    folders of their workers and their folders travel back through Ray.

    :param root: the driver's own local folder (``-f DIR``): its lock, the record of a local
        Ray it starts, and the results unless ``storage`` is given.
    :param storage: where rows, ``results.csv`` and run folders go: a local path or a URI
        fsspec opens (``s3://bucket/prefix``; credentials from the environment); None: ``root``.
    :param save_freq: agent-steps between each run's periodic saves, each shipped to the
        driver (a lost worker's retry continues from the last); None: ``train``'s default.
    :param save_minutes: minutes between the same saves; None: ``train``'s default.
    """
    if max_concurrent is not None and max_concurrent < 1:
        raise ValueError(f"--max-concurrent must be >= 1, got {max_concurrent}")
    if console is None:
        from rich.console import Console

        console = Console(highlight=False, soft_wrap=True)
    root = Path(root).resolve()
    where = Storage(root if storage is None else storage)
    saves = {
        key: value
        for key, value in (("save_freq", save_freq), ("save_minutes", save_minutes))
        if value is not None
    }
    check_configs(sweep)
    started = time.perf_counter()
    for name in (ROWS_DIR, "runs", "sweep.yml", "results.csv", INCOMING, LOCK_FILE):
        if where.local is not None and (where.local / name).is_symlink():  # rewritten below
            raise ValueError(
                f"{str(where.local / name)!r} is a symbolic link: a sweep writes and deletes "
                "only inside its own folder; replace the link by a folder"
            )
    # a local storage other than -f is locked too: two drivers writing one storage's rows
    # would also remove each other's staging folders
    other = where.local if where.local is not None and where.local.resolve() != root else None
    with _sweep_lock(root), _sweep_lock(other) if other is not None else contextlib.nullcontext():
        cleaned = cleanup_local_ray(root)  # what a killed driver of this folder left running
        if cleaned:
            console.print(f"stopped {cleaned} leftover Ray process(es) of a killed sweep driver")
        if where.local is not None:
            remove_stale_temp_files(where.local / ROWS_DIR, recursive=False)
            shutil.rmtree(where.local / INCOMING, ignore_errors=True)  # a killed driver's
        store = ResultsStore(where)
        if sweep.text:
            where.write_text("sweep.yml", sweep.text)
        store.rows()  # a bad row stops the sweep now (one line), not after its first run
        states = plan(sweep, where.url)
        todo = [run for run, state in states if state != "finished"]
        summary = SweepSummary(total=len(sweep.runs), skipped=len(sweep.runs) - len(todo))
        finished = [run for run, state in states if state == "finished"]
        wider = [
            (run, row) for run in finished if missing_cells(run, row := store.read_row(run.run_id))
        ]
        extending = {run.run_id for run, _ in wider}
        _warn_changed(store, [run for run in finished if run.run_id not in extending], console)
        console.print(
            f"sweep {sweep.name}: {summary.total} runs, {summary.skipped} finished already "
            f"(skipped), {len(todo)} to run -> {where.url}"
        )
        _extend_grids(wider, where, summary, console)
        ladders = Ladders(sweep.runs, sweep.skip_after_failed_levels)
        if sweep.skip_after_failed_levels:  # a ladder's lower levels first, on every seed
            todo.sort(key=lambda run: (run.method == "baseline_scratch", ladders.position(run)))
        if todo:
            _run_on_ray(
                todo, root, store, summary, address, max_concurrent, console, ladders, saves
            )
        store.rebuild_csv()
    summary.seconds = round(time.perf_counter() - started, 1)
    levels = (
        f", {summary.skipped_levels} ladder level(s) not trained" if summary.skipped_levels else ""
    )
    if summary.extended:
        levels += f", {summary.extended} grid(s) extended"
    console.print(
        f"sweep {sweep.name}: {summary.ok} ok, {summary.failed} failed, {summary.skipped} "
        f"skipped{levels} in {summary.seconds:.0f} s; results: {store.csv_path}"
    )
    return summary


def _extend_grids(
    runs: Sequence[tuple[RunSpec, dict[str, Any]]],
    where: Storage,
    summary: SweepSummary,
    console: Any,
) -> None:
    """Evaluate the cells a wider ``eval_levels`` adds to finished runs' grids (each run with
    its row), in this process, before any run trains (:mod:`sb3_robust_cl.run.grid_extension`)."""
    if runs:
        console.print(
            f"{len(runs)} finished run(s) have a wider evaluation grid in the sweep file: their "
            "final models are evaluated at the new levels (no retraining)"
        )
    for run, row in runs:
        try:
            extended = extend_grid(run, row, where)
        except Exception as error:  # this run's grid stays as it was; the others go on
            console.print(f"warning: {one_line(error)}; its grid is kept as it was")
            continue
        summary.extended += 1
        added = extended["evaluations_added"][-1]
        console.print(
            f"extended {run.run_id}: {added['cells']} more cell(s) in {added['seconds']:.0f} s"
        )


def _warn_changed(store: ResultsStore, finished: Sequence[RunSpec], console: Any) -> None:
    changed = []
    for run in finished:
        row = store.read_row(run.run_id) or {}
        if row.get("spec") not in (None, run.to_dict()):
            changed.append(run.run_id)
    if changed:
        console.print(
            f"warning: {len(changed)} finished run(s) were made with other settings (e.g. "
            f"{changed[0]}); they are kept. Delete rows/<run_id>.json to redo one."
        )


def _next_ready(
    queue: deque[RunSpec],
    store: ResultsStore,
    ladders: Ladders,
    *,
    can_wait: bool,
    unsettled: Container[str] = (),
) -> tuple[RunSpec, str] | None:
    """Take the first queued run that can start, with its ladder verdict (``run`` or
    ``skip``): one whose shared model has finished (runs whose shared model failed stay
    queued; the caller records them when nothing else runs). A ladder level waits for the
    levels below it while ``can_wait`` (runs are in flight), else runs. The rows of
    ``unsettled`` runs (this sweep's, not yet done: an earlier sweep's failed or skipped
    rows) count as missing."""
    waiting = None

    @functools.cache  # rows do not change during one pick
    def read_row(run_id: str) -> dict[str, Any] | None:
        return None if run_id in unsettled else store.read_row(run_id)

    for run in list(queue):
        row = None if run.init_run is None else read_row(run.init_run)
        if run.init_run is None or (row is not None and row.get("status") == "ok"):
            verdict = ladders.verdict(run, read_row)
            if verdict == "wait":
                waiting = waiting or run
                continue
            queue.remove(run)
            return run, verdict
    if waiting is not None and not can_wait:
        queue.remove(waiting)
        return waiting, "run"
    return None


def _run_on_ray(
    todo: Sequence[RunSpec],
    root: Path,
    store: ResultsStore,
    summary: SweepSummary,
    address: str | None,
    max_concurrent: int | None,
    console: Any,
    ladders: Ladders,
    saves: Mapping[str, Any],
) -> None:
    import ray

    from sb3_robust_cl.run.remote import (
        RunInbox,
        failed_row,
        shared_model_bundle,
        store_run_files,
    )

    own_ray = not ray.is_initialized()
    local = own_ray and not address
    if own_ray:
        register_shutdown_at_exit(ray)
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            record_local_ray(root)
    previous = interrupt_on_sigterm()  # ray.init sets its own; ours ends in the finally below
    try:
        # a worker that dies (killed, out of memory) is retried; execute_run never raises
        task = ray.remote(num_cpus=1, max_retries=RUN_RETRIES)(_execute_task)
        inbox = _start_inbox(ray, RunInbox)
        shared: dict[str, Any] = {}  # init run -> its model bundle, put in Ray's store once
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = max_concurrent or max(cpus, 1)
        queue = deque(todo)
        unsettled = {run.run_id for run in todo}  # until this sweep writes their rows

        def write_row(row: Mapping[str, Any]) -> None:
            store.write_row(row)
            unsettled.discard(row["run_id"])  # its row is this sweep's from now on

        pending: dict[Any, tuple[RunSpec, float]] = {}
        done = 0
        while queue or pending:
            while len(pending) < limit:
                ready_run = _next_ready(
                    queue, store, ladders, can_wait=bool(pending), unsettled=unsettled
                )
                if ready_run is None:
                    break
                run, verdict = ready_run
                if verdict == "skip":
                    reason = ladders.reason(run)
                    write_row({**base_row(run), "status": SKIPPED, "error": reason})
                    summary.skipped_levels += 1
                    done += 1
                    console.print(
                        f"[{done}/{len(todo)} done | {len(pending)} running | "
                        f"{summary.failed} failed] {run.run_id}: not trained ({reason})"
                    )
                    continue
                trusted = sorted(trusted_packages())
                saved = _resumable_save(store, run, console)
                if saved is not None:  # a killed driver's run: it continues from its last save
                    ray.get(inbox.put.remote(run.run_id, *saved))
                model = None
                if run.init_run is not None:
                    try:
                        if run.init_run not in shared:
                            bundle = shared_model_bundle(store, run.init_run)
                            shared[run.init_run] = ray.put(bundle)
                    except ValueError as error:  # its files are gone from the storage
                        write_row({**base_row(run), "error": str(error)})
                        summary.failed += 1
                        summary.failed_ids.append(run.run_id)
                        done += 1
                        console.print(f"[{done}/{len(todo)} done] {run.run_id}: FAILED ({error})")
                        continue
                    model = shared[run.init_run]
                store.storage.make_folder(f"runs/{run.run_id}")  # started: a folder, no row
                ref = task.remote(run, trusted, model, inbox, dict(saves))
                pending[ref] = (run, time.perf_counter())
            if not pending:  # only runs whose shared model failed are left
                for run in queue:
                    row = {**base_row(run), "error": f"its shared model {run.init_run} failed"}
                    write_row(row)
                    summary.failed += 1
                    summary.failed_ids.append(run.run_id)
                break
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_SECONDS)
            in_flight = {run.run_id for ref, (run, _) in pending.items() if ref not in ready}
            for run_id, origin, files in ray.get(inbox.take.remote()):
                if run_id in in_flight:  # a periodic save: at most one interval is lost
                    try:
                        store_run_files(store, run_id, origin, files)
                    except Exception as error:  # the next save, or the run's end, stores it
                        console.print(
                            f"warning: a periodic save of {run_id} was not stored "
                            f"({one_line(error)}); the run goes on"
                        )
            for ref in ready:
                run, t0 = pending.pop(ref)
                try:
                    result = ray.get(ref)
                    row = result["row"]
                    store_run_files(store, run.run_id, result["origin"], result["files"])
                except Exception as error:  # the worker died (out of memory, killed, ...)
                    row = failed_row(run, error, time.perf_counter() - t0)
                inbox.forget.remote(run.run_id)
                write_row(row)  # last: the row says the folder is whole
                done += 1
                if row["status"] == "ok":
                    summary.ok += 1
                else:
                    summary.failed += 1
                    summary.failed_ids.append(run.run_id)
                store.rebuild_csv()
                state = "ok" if row["status"] == "ok" else f"FAILED ({row['error']})"
                running = min(len(pending) + len(queue), limit)  # after the next submissions
                console.print(
                    f"[{done}/{len(todo)} done | {running} running | "
                    f"{summary.failed} failed] {run.run_id}: {state} in {row['wall_seconds']:.0f} s"
                )
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if own_ray:
            ray.shutdown()
        if local:
            (root / RAY_SESSION_FILE).unlink(missing_ok=True)


def _resumable_save(
    store: ResultsStore, run: RunSpec, console: Any
) -> tuple[str, dict[str, bytes]] | None:
    """The last save of ``run`` to continue from: a run folder a killed driver left without a
    row, made with ``run``'s own settings. Anything else in the folder (another spec's run, a
    failed or skipped attempt's files) is cleared, and an earlier failed or skipped row
    removed, so that a driver killed during this attempt resumes this attempt."""
    from sb3_robust_cl.run.remote import saved_bundle
    from sb3_robust_cl.run.training import as_saved_yaml

    row = store.read_row(run.run_id)
    saved = saved_bundle(store, run.run_id)
    if row is None and saved is not None:
        spec = saved_spec(saved[1])
        if spec == as_saved_yaml(run.to_dict()):
            return saved
        console.print(
            f"{run.run_id}: its folder holds a run of other settings (or none readable); "
            "started again from the beginning"
        )
    if row is not None:
        store.remove_row(run.run_id)
    if saved is not None:
        store.storage.replace_folder(f"runs/{run.run_id}", {})
    return None


def saved_spec(files: Mapping[str, bytes]) -> Any:
    """The sweep spec a saved run folder was made with (its ``args.yml``'s ``sweep_run``), or
    None when it has none that reads."""
    from sb3_robust_cl.config.yaml_files import load_yaml_text

    for name in sorted(files):
        if name.endswith("/" + ARGS_FILE) and name.count("/") == 3:  # ppo/<env>_1/<env>/args.yml
            try:  # bounded, as every YAML file read here
                args = load_yaml_text(files[name].decode("utf-8"), name)
            except (ValueError, UnicodeDecodeError):
                return None
            return args.get("sweep_run") if isinstance(args, dict) else None
    return None


def _start_inbox(ray: Any, inbox_class: type) -> Any:
    """The sweep's :class:`~sb3_robust_cl.run.remote.RunInbox` actor, on the driver's node
    (its saves then survive the loss of any worker node), holding no CPU."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=True)
    actor = ray.remote(num_cpus=0)(inbox_class)
    return actor.options(scheduling_strategy=here).remote()


# --------------------------------------------------------------------------- local Ray
