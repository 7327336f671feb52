"""Ray faults with real processes: a worker killed mid-run, a driver stopped by SIGTERM, a
driver killed with kill -9 (whose Ray agents the next sweep stops)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from sb3_robust_cl.run.local_ray import RAY_SESSION_FILE, local_ray_processes
from sb3_robust_cl.run.results import COLUMNS, ResultsStore, load_results

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def sweep_file(tmp_path: Path, budget: int, levels: list[float]) -> Path:
    """A small grid: one game, baselines at ``levels`` of observation noise."""
    path = tmp_path / "sweep.yml"
    data = {
        "name": "faults",
        "games": ["simple_spread_v3"],
        "seeds": [0],
        "budget": budget,
        "eval_episodes": 4,
        "env_kwargs": {"N": 1, "max_cycles": 10},
        "hyperparams": {
            "n_envs": 2,
            "n_steps": 16,
            "batch_size": 32,
            "n_epochs": 1,
            "policy_kwargs": "dict(net_arch=[8])",
            "normalize": False,
        },
        "methods": {"baseline": {"levels": {"obs": levels}}},
    }
    path.write_text(yaml.safe_dump(data))
    return path


def start_sweep(path: Path, folder: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sb3_robust_cl.cli", "sweep", str(path), "-f", str(folder), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=child_env(),
    )


def wait_until(condition, proc: subprocess.Popen | None = None, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the sweep ended first: {proc.stderr.read()}")
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def running_runs(folder: Path) -> list[str]:
    """Runs with a folder but no row yet: started, not finished."""
    runs = folder / "runs"
    if not runs.is_dir():
        return []
    return [p.name for p in runs.iterdir() if not (folder / "rows" / f"{p.name}.json").exists()]


def assert_rows_whole(folder: Path, n_runs: int) -> None:
    rows = ResultsStore(folder).rows()
    assert len(rows) == n_runs
    for row in rows:
        assert set(COLUMNS) <= set(row), sorted(set(COLUMNS) - set(row))
        assert row["status"] == "ok", row["error"]
    frame = load_results(folder)
    assert len(frame) == n_runs and frame["run_id"].is_unique
    assert not list((folder / "rows").glob(".*.tmp"))
    # every run folder is the run's own, however many attempts it took
    assert all(p.name == "simple_spread_v3_1" for p in folder.glob("runs/*/ppo/*"))


@pytest.fixture(scope="module")
def ray_cluster():
    """One local Ray for the module (2 CPUs): its address and session folder."""
    context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    import ray._private.worker as ray_worker

    yield context.address_info["address"], ray_worker._global_node.get_session_dir_path()
    ray.shutdown()


def task_workers(session: str) -> list[int]:
    """Workers of this module's Ray running a sweep task (not another Ray's on the machine)."""
    info = {"session_dir": session, "raylet_pids": []}
    out = []
    for pid in local_ray_processes(info):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if cmdline.startswith(b"ray::_execute_task"):
            out.append(pid)
    return out


def test_a_worker_killed_mid_run_is_retried_and_every_row_is_whole(ray_cluster, tmp_path):
    address, session = ray_cluster
    path = sweep_file(tmp_path, budget=2000, levels=[0.0, 0.1])
    folder = tmp_path / "out"
    proc = start_sweep(path, folder, "--address", address, "--max-concurrent", "1")
    try:
        wait_until(lambda: running_runs(folder) and task_workers(session), proc)
        victim = running_runs(folder)[0]
        for pid in task_workers(session):
            os.kill(pid, signal.SIGKILL)
        assert proc.wait(timeout=300) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert_rows_whole(folder, 2)
    row = ResultsStore(folder).read_row(victim)
    assert row["status"] == "ok" and row["timesteps"] >= 2000  # run again, to the end


@pytest.mark.slow  # starts two local Rays of its own: ~55 s on the loaded 2-core machine
def test_sigterm_shuts_the_drivers_ray_down_and_kill_9_leftovers_are_stopped_next_time(
    ray_cluster, tmp_path
):
    address, _ = ray_cluster
    path = sweep_file(tmp_path, budget=1000, levels=[0.0, 0.1])

    def started(folder: Path, proc: subprocess.Popen) -> dict:
        session = folder / RAY_SESSION_FILE
        wait_until(lambda: session.is_file() and running_runs(folder), proc)
        return json.loads(session.read_text())

    # SIGTERM: the driver shuts its own local Ray down and exits 130
    folder = tmp_path / "term"
    proc = start_sweep(path, folder)
    info = started(folder, proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 130, proc.stderr.read()
    wait_until(lambda: not local_ray_processes(info), timeout=30)
    assert not (folder / RAY_SESSION_FILE).exists()

    # kill -9: Ray's agents outlive the driver; the next sweep on the folder stops them first
    folder = tmp_path / "killed"
    proc = start_sweep(path, folder)
    info = started(folder, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(2)
    try:
        leftovers = local_ray_processes(info)
        assert leftovers, "nothing of the killed driver's Ray was left to clean up"
        again = subprocess.run(
            [sys.executable, "-m", "sb3_robust_cl.cli", "sweep", str(path), "-f", str(folder)]
            + ["--address", address],
            capture_output=True,
            text=True,
            env=child_env(),
            timeout=300,
        )
        assert again.returncode == 0, again.stderr
        assert "leftover Ray process(es) of a killed sweep driver" in again.stdout
        assert not local_ray_processes(info)
    finally:  # whatever happened, leave no process of this test behind
        for pid in local_ray_processes(info):
            os.kill(pid, signal.SIGKILL)
    assert not (folder / RAY_SESSION_FILE).exists()
    assert_rows_whole(folder, 2)


def test_a_crafted_ray_session_file_stops_nothing_it_did_not_start(ray_cluster, tmp_path):
    """A sweep folder's .ray_session.json is a file someone may have crafted: naming another
    Ray's session (this module's own, alive), "/", or any pid stops nothing of theirs."""
    from sb3_robust_cl.run.local_ray import cleanup_local_ray

    _, session = ray_cluster
    # an unrelated process of the user's whose command line says "ray" and "/"
    victim = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(120)", "ray", "/", session]
    )
    try:
        folder = tmp_path / "crafted"
        folder.mkdir()
        before = sorted(local_ray_processes({"session_dir": session, "raylet_pids": []}))
        assert before  # this module's Ray is alive: what a careless cleanup would stop
        for info in (
            {"session_dir": session, "raylet_pids": [victim.pid], "pids": [victim.pid]},
            {"session_dir": "/", "raylet_pids": [victim.pid]},
            {"session_dir": str(tmp_path / "session_2026-01-01_00-00-00_1_2")},
            {"session_dir": session, "raylet_pids": "all"},
            ["not", "a", "mapping"],
        ):
            (folder / RAY_SESSION_FILE).write_text(json.dumps(info))
            assert cleanup_local_ray(folder, grace=0.5) == 0, info
            assert victim.poll() is None
        assert all(Path(f"/proc/{pid}").exists() for pid in before)  # its Ray lives on
    finally:
        victim.kill()
        victim.wait()
