"""Sweeps on a real two-node Ray cluster with no shared folder: each node is its own
``ray start`` (own --temp-dir, own ports, own TMPDIR for the runs' scratch folders), started
and stopped here. Runs train in their node's scratch folder, their folders and shared models
travel through Ray, a worker killed mid-run continues from its last shipped save, a driver
killed mid-run is resumed from the save it stored, and results go to a storage URI."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from conftest import TINY_PPO, Quiet, tiny_curriculum, tiny_sweep

from sb3_robust_cl.config.sweep_file import parse_sweep
from sb3_robust_cl.run.local_ray import local_ray_processes
from sb3_robust_cl.run.models import saved_timesteps
from sb3_robust_cl.run.results import COLUMNS, ResultsStore, load_results
from sb3_robust_cl.run.storage import Storage
from sb3_robust_cl.run.sweep_driver import run_sweep

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]
ENV = "simple_spread_v3"
CLUSTER_PPO = {**TINY_PPO, "normalize": True}  # statistics travel with the models and saves

#: a seed's shared model, a baseline and a curriculum continuing it
SHARED = tiny_sweep(
    "cluster",
    {
        "baseline": {"levels": {"obs": [0.2]}},
        "curriculum": tiny_curriculum(confirm_episodes=10),
    },
    hyperparams=CLUSTER_PPO,
    pretrain={"budget": 200},
)

#: two baselines long enough to be killed mid-run, saving every 160 agent-steps
LONG = {
    "name": "long",
    "games": [ENV],
    "seeds": [0],
    "budget": 6000,
    "eval_episodes": 4,
    "env_kwargs": {"max_cycles": 10, "N": 1},
    "hyperparams": CLUSTER_PPO,
    "methods": {"baseline": {"levels": {"obs": [0.0, 0.1]}}},
}
SAVE_FREQ = 160


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def node_flags(worker_ports: int) -> list[str]:
    """Ports of one node, all its own (another Ray may run on the machine)."""
    flags = ["--num-cpus", "1", "--disable-usage-stats"]
    for flag in (
        "--node-manager-port",
        "--object-manager-port",
        "--dashboard-agent-listen-port",
        "--dashboard-agent-grpc-port",
        "--metrics-export-port",
        "--runtime-env-agent-port",
    ):
        flags += [flag, str(free_port())]
    return [
        *flags,
        "--min-worker-port",
        str(worker_ports),
        "--max-worker-port",
        str(worker_ports + 199),
    ]


def cluster_processes(base: Path) -> list[int]:
    """Processes of this module's cluster only: those naming or holding its session folders."""
    pids: set[int] = set()
    for session in base.glob("*/session_2*"):
        info = {"session_dir": str(session.resolve()), "raylet_pids": []}
        pids |= set(local_ray_processes(info))
    return sorted(pids)


def child_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


@pytest.fixture(scope="module")
def cluster():
    """Two nodes of one CPU each: ``ray start --head`` with --temp-dir A, and ``ray start
    --address`` with --temp-dir B; each node's runs get scratch folders in its own TMPDIR.
    Yields (address, base folder, [scratch A, scratch B]); stopped by pid at the end."""
    base = Path(tempfile.mkdtemp(prefix="sb3c", dir="/tmp"))  # short: Ray's socket paths
    scratch = [base / "a" / "scratch", base / "b" / "scratch"]
    for folder in scratch:
        folder.mkdir(parents=True)
    port = free_port()
    address = f"127.0.0.1:{port}"
    head = ["--head", "--port", str(port), "--include-dashboard", "false"]
    head += ["--ray-client-server-port", str(free_port())]
    commands = [
        [*head, "--temp-dir", str(base / "a"), *node_flags(31000)],
        ["--address", address, "--temp-dir", str(base / "b"), *node_flags(31200)],
    ]
    try:
        for args, tmp in zip(commands, scratch):
            subprocess.run(
                ["ray", "start", *args],
                env=child_env(TMPDIR=str(tmp)),
                check=True,
                capture_output=True,
                timeout=180,
            )
        yield address, base, scratch
    finally:
        with contextlib.suppress(Exception):
            ray.shutdown()
        pids = cluster_processes(base)
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and cluster_processes(base):
            time.sleep(0.2)
        for pid in cluster_processes(base):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        subprocess.run(["rm", "-rf", str(base)], check=False)


def task_workers(base: Path) -> list[int]:
    """This cluster's workers running a sweep task (never another Ray's)."""
    out = []
    for pid in cluster_processes(base):
        with contextlib.suppress(OSError):
            if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(b"ray::_execute_task"):
                out.append(pid)
    return out


def write_sweep(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / f"{data['name']}.yml"
    path.write_text(yaml.safe_dump(data))
    return path


def start_driver(path: Path, folder: Path, address: str) -> subprocess.Popen:
    """The sweep CLI, joined to the cluster; saves every SAVE_FREQ agent-steps (a tiny run's
    periodic saves, set through the Python API the CLI calls)."""
    code = (
        "import sys; from sb3_robust_cl.run.sweep_driver import run_sweep; "
        "from sb3_robust_cl.config.sweep_file import load_sweep; "
        f"s = run_sweep(load_sweep(sys.argv[1]), sys.argv[2], address=sys.argv[3], "
        f"save_freq={SAVE_FREQ}); sys.exit(1 if s.failed else 0)"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code, str(path), str(folder), address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=child_env(),
        start_new_session=True,
    )


def shipped_save(folder: Path) -> tuple[str, int] | None:
    """A run the driver holds a mid-run save of (a model past step 0, no row yet)."""
    for zip_path in sorted(folder.glob(f"runs/*/ppo/{ENV}_1/{ENV}.zip")):
        run_id = zip_path.parts[-4]
        if run_id.startswith(".") or (folder / "rows" / f"{run_id}.json").exists():
            continue
        with contextlib.suppress(Exception):
            steps = saved_timesteps(zip_path)
            if steps > 0:
                return run_id, steps
    return None


def in_scratch(found: tuple[str, int] | None, scratch: list[Path]) -> tuple[str, int] | None:
    """``found`` when its run is training in a scratch folder of one of the nodes."""
    if found and any(list(s.glob(f"sb3-robust-cl-run-*/runs/{found[0]}")) for s in scratch):
        return found
    return None


def wait_for(condition, proc: subprocess.Popen, timeout: float = 300):
    deadline = time.monotonic() + timeout
    while True:
        found = condition()
        if found:
            return found
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended first: {proc.stderr.read()[-2000:]}")
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def assert_complete(folder: Path, ids: list[str]) -> None:
    """Every row ok with every column, and every run folder whole on the driver's side."""
    rows = {row["run_id"]: row for row in ResultsStore(folder).rows()}
    assert sorted(rows) == sorted(ids)
    for row in rows.values():
        assert row["status"] == "ok", row["error"]
        assert set(COLUMNS) <= set(row)
        run_dir = folder / row["run_dir"]
        assert (run_dir / f"{ENV}.zip").is_file()
        assert (run_dir / ENV / "config.yml").is_file()
        assert (run_dir / ENV / "vecnormalize.npz").is_file()
        assert (run_dir / "eval" / "evaluation.json").is_file()
        assert list((folder / row["tensorboard_dir"]).rglob("events.out.tfevents.*"))
        assert not list(run_dir.rglob(".train.lock")) and not list(folder.rglob("*.tmp"))
    assert len(load_results(folder)) == len(ids)


def test_a_worker_killed_mid_run_continues_from_its_last_shipped_save(cluster, tmp_path):
    address, base, scratch = cluster
    path = write_sweep(tmp_path, LONG)
    folder = tmp_path / "out"
    proc = start_driver(path, folder, address)
    try:
        # a mid-run save has reached the driver, from a run training in a scratch folder of
        # its node (not in the driver's folder)
        victim, shipped = wait_for(lambda: in_scratch(shipped_save(folder), scratch), proc)
        workers = task_workers(base)
        assert workers
        for pid in workers:
            os.kill(pid, signal.SIGKILL)
        assert proc.wait(timeout=300) == 0, proc.stderr.read()[-2000:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    ids = [f"{ENV}-baseline-obs0-seed0", f"{ENV}-baseline-obs0.1-seed0"]
    assert_complete(folder, ids)
    row = ResultsStore(folder).read_row(victim)
    # retried by Ray from the save shipped before the kill (or a later one), not from zero
    assert row["resumed_at"] >= shipped > 0
    assert row["timesteps"] >= LONG["budget"]
    # the resumed run logs to its own TensorBoard folder, relocated to the driver's copy
    recorded = (folder / row["run_dir"] / ENV / "tensorboard_run.txt").read_text().strip()
    assert recorded == str(folder / row["tensorboard_dir"] / ENV / "PPO_1")
    # no scratch folder is left on either node: the retries removed the killed ones'
    left = [p for s in scratch for p in s.glob("sb3-robust-cl-run-*")]
    assert not left, [sorted(str(q) for q in p.rglob("*"))[:5] for p in left]


@pytest.mark.slow  # a third sweep on the cluster: ~60 s on the loaded 2-core machine
def test_a_killed_driver_is_resumed_from_the_save_it_stored(cluster, tmp_path):
    address, base, _ = cluster
    path = write_sweep(tmp_path, LONG)
    folder = tmp_path / "out"
    proc = start_driver(path, folder, address)
    try:
        victim, shipped = wait_for(lambda: shipped_save(folder), proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 60  # Ray stops the dead driver's tasks
    while task_workers(base) and time.monotonic() < deadline:
        time.sleep(0.2)
    ray.init(address=address, log_to_driver=False)
    try:
        summary = run_sweep(parse_sweep(LONG), folder, console=Quiet(), save_freq=SAVE_FREQ)
    finally:
        ray.shutdown()
    assert (summary.ok, summary.failed) == (2 - summary.skipped, 0)
    assert_complete(folder, [f"{ENV}-baseline-obs0-seed0", f"{ENV}-baseline-obs0.1-seed0"])
    row = ResultsStore(folder).read_row(victim)
    assert row["resumed_at"] >= shipped > 0 and row["timesteps"] >= LONG["budget"]


def test_shared_models_and_results_travel_through_ray_to_a_memory_storage(cluster, tmp_path):
    """``memory://`` lives in the driver's process only: no worker can read or write it, so
    the shared model must reach the runs continuing it through Ray, and every file and row
    the driver's storage holds came back through Ray."""
    address, _, _ = cluster
    uri = f"memory://sweeps/{tmp_path.name}"
    ray.init(address=address, log_to_driver=False)
    try:
        summary = run_sweep(parse_sweep(SHARED), tmp_path / "driver", storage=uri, console=Quiet())
    finally:
        ray.shutdown()
    assert (summary.ok, summary.failed) == (3, 0)
    store = ResultsStore(uri)
    rows = {row["run_id"]: row for row in store.rows()}
    pre = f"{ENV}-pretrain-seed0"
    assert set(rows) == {pre, f"{ENV}-baseline-obs0.2-seed0", f"{ENV}-curriculum-obs-noskip-seed0"}
    storage = Storage(uri)
    for row in rows.values():
        assert row["status"] == "ok", row["error"]
        assert storage.read_bytes(row["model"]) is not None
        names = storage.read_folder(row["run_dir"])
        assert {f"{ENV}/config.yml", f"{ENV}/vecnormalize.npz", "eval/evaluation.json"} <= set(
            names
        )
        assert any("events.out.tfevents" in n for n in storage.read_folder(row["tensorboard_dir"]))
        if row["init_run"]:  # the continuing runs started from the shared model
            assert row["init_run"] == pre
    # the results table is in the storage, the driver's folder holds none of the results
    assert storage.read_bytes("results.csv").startswith(b"run_id,")
    assert not (tmp_path / "driver" / "rows").exists()
    assert not (tmp_path / "driver" / "runs").exists()
    # the curriculum's paths name the storage's copy, not the worker's scratch folder
    cl = rows[f"{ENV}-curriculum-obs-noskip-seed0"]
    state = json.loads(storage.read_bytes(f"{cl['run_dir']}/curriculum/curriculum_state.json"))
    assert state["latest_model_path"].startswith(f"{storage.display('runs')}/")
    # a resumed sweep reads its finished rows from the storage
    summary = run_sweep(parse_sweep(SHARED), tmp_path / "driver", storage=uri, console=Quiet())
    assert summary.skipped == 3 and summary.ok == 0
    # and `report` reads the storage URI
    from sb3_robust_cl.report.writer import write_report

    report = write_report([uri], tmp_path / "report")
    assert "baseline" in report.read_text()
