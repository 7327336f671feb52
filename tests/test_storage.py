"""A sweep's storage (a folder, ``file://``, ``memory://`` and ``s3://`` on a real S3 server,
moto's, started here) and the bundles a run folder travels as."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sb3_robust_cl.run.results import ResultsStore, load_results
from sb3_robust_cl.run.shipping import SaveWatcher, pack_folder, relocate, unpack_folder
from sb3_robust_cl.run.storage import Storage

ENV = "simple_spread_v3"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def s3_server():
    """moto's S3 server on a free port, its endpoint and test credentials in the environment
    (as a user's would be: the storage reads nothing else); yields a bucket name."""
    pytest.importorskip("s3fs")
    pytest.importorskip("moto.server")
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    saved = {k: os.environ.get(k) for k in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY")}
    saved.update({k: os.environ.get(k) for k in ("AWS_DEFAULT_REGION", "AWS_ENDPOINT_URL")})
    os.environ.update(
        AWS_ACCESS_KEY_ID="testing",
        AWS_SECRET_ACCESS_KEY="testing",
        AWS_DEFAULT_REGION="us-east-1",
        AWS_ENDPOINT_URL=f"http://127.0.0.1:{port}",
    )
    try:
        import s3fs

        deadline = time.monotonic() + 60
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                assert time.monotonic() < deadline, "moto's server did not start"
                time.sleep(0.1)
        s3fs.S3FileSystem(skip_instance_cache=True).mkdir("sweeps")
        yield "sweeps"
    finally:
        server.terminate()
        server.wait(timeout=30)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture(params=["path", "file", "memory", "s3"])
def location(request, tmp_path):
    if request.param == "path":
        return str(tmp_path / "sweep")
    if request.param == "file":
        return f"file://{tmp_path / 'sweep'}"
    if request.param == "memory":
        return f"memory://sweeps/{tmp_path.name}"
    bucket = request.getfixturevalue("s3_server")
    return f"s3://{bucket}/{tmp_path.name}"


def test_a_storage_reads_what_it_wrote_and_replaces_folders_whole(location, tmp_path):
    storage = Storage(location)
    assert storage.read_bytes("rows/a.json") is None and storage.names("rows") == []
    storage.write_bytes("rows/a.json", b"{}")
    storage.write_text("rows/b.json", "[]")
    storage.write_bytes("rows/notes.txt", b"x")
    assert storage.names("rows", ".json") == ["a.json", "b.json"]
    assert storage.read_bytes("rows/b.json") == b"[]" and storage.exists("rows/a.json")
    storage.replace_folder("runs/r1", {"ppo/m.zip": b"1", "tb/e": b"2"})
    assert storage.read_folder("runs/r1") == {"ppo/m.zip": b"1", "tb/e": b"2"}
    storage.replace_folder("runs/r1", {"ppo/m.zip": b"3", "eval/x.json": b"4"})
    assert storage.read_folder("runs/r1") == {"ppo/m.zip": b"3", "eval/x.json": b"4"}
    assert storage.names("runs") == []  # folders only: no staging folder beside the runs
    copy = storage.download(tmp_path / "copy")
    assert (copy / "runs" / "r1" / "eval" / "x.json").read_bytes() == b"4"
    assert (copy / "rows" / "a.json").read_bytes() == b"{}"
    if storage.local is not None:  # a folder: the files of atomic writes are gone
        assert not [p for p in storage.local.rglob("*") if p.name.endswith(".tmp")]


def test_rows_and_the_results_table_live_in_the_storage(location):
    store = ResultsStore(location)
    for run_id, success in (("b", 0.5), ("a", 1.0)):
        row = {"run_id": run_id, "game": ENV, "method": "baseline", "status": "ok"}
        store.write_row({**row, "threshold": 0.8, "evaluations": [], "success_mean": success})
    assert [row["run_id"] for row in store.rows()] == ["a", "b"]
    assert store.read_row("a")["success_mean"] == 1.0 and store.read_row("zz") is None
    assert {row["run_id"] for row in store.rows() if row["status"] == "ok"} == {"a", "b"}
    store.rebuild_csv()
    assert Storage(location).read_bytes("results.csv").startswith(b"run_id,game,")
    frame = load_results(location)
    assert sorted(frame["run_id"]) == ["a", "b"]


def test_a_row_naming_a_path_out_of_the_storage_is_refused(location):
    store = ResultsStore(location)
    row = {"run_id": "a", "game": ENV, "method": "baseline", "status": "failed"}
    store.write_row({**row, "run_dir": "../elsewhere"})
    with pytest.raises(ValueError, match="is not a path inside the sweep folder"):
        store.read_row("a")


@pytest.mark.parametrize(
    "location, message",
    [
        ("nosuchscheme://bucket/x", "fsspec cannot open nosuchscheme://"),
    ],
)
def test_an_unknown_storage_is_one_line_with_the_fix(location, message):
    with pytest.raises(ValueError, match=message) as error:
        Storage(location)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("rel", ["../x", "/abs/x", "a/../../x"])
def test_a_storage_writes_only_inside_itself(rel):
    with pytest.raises(ValueError, match="is not a path inside the sweep storage"):
        Storage("memory://sweeps/inside").write_bytes(rel, b"")


# --------------------------------------------------------------------------- bundles
def test_a_bundle_holds_the_run_folder_without_its_lock_and_temporary_files(tmp_path):
    run = tmp_path / "runs" / "r1"
    (run / "ppo" / f"{ENV}_1").mkdir(parents=True)
    (run / "ppo" / f"{ENV}_1" / f"{ENV}.zip").write_bytes(b"model")
    (run / "ppo" / f"{ENV}_1" / ".train.lock").write_text("")
    (run / "ppo" / f"{ENV}_1" / f".{ENV}.zip.123.tmp").write_bytes(b"half")
    (run / "tb" / ENV / "PPO_1").mkdir(parents=True)
    (run / "tb" / ENV / "PPO_1" / "events.out.tfevents.1").write_bytes(b"events")
    files = pack_folder(run)
    assert files == {
        f"ppo/{ENV}_1/{ENV}.zip": b"model",
        f"tb/{ENV}/PPO_1/events.out.tfevents.1": b"events",
    }
    assert pack_folder(tmp_path / "missing") == {}
    again = unpack_folder(files, tmp_path / "elsewhere")
    assert pack_folder(again) == files


@pytest.mark.parametrize(
    "size, caps, message",
    [
        (11, {"max_file_bytes": 10}, "is 11 bytes, above the 10 a run may ship"),
        (6, {"max_bundle_bytes": 10}, "is above the 10 bytes a run may ship"),
    ],
)
def test_a_bundle_above_its_caps_is_refused_with_the_file_and_the_cap(
    tmp_path, size, caps, message
):
    for name in ("a", "b"):
        (tmp_path / name).write_bytes(b"x" * size)
    with pytest.raises(ValueError, match=message):
        pack_folder(tmp_path, **caps)


def test_a_bundle_refuses_links_and_names_out_of_its_folder(tmp_path):
    (tmp_path / "real").write_bytes(b"x")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(ValueError, match="is a symbolic link"):
        pack_folder(tmp_path)
    for name in ("../x", "/x"):
        with pytest.raises(ValueError, match="is not a path inside its run folder"):
            unpack_folder({name: b""}, tmp_path / "out")


def test_relocate_moves_the_run_s_own_absolute_paths_only():
    state = {"last_model_path": None, "latest_model_path": "/w/runs/r/ppo/c/latest_model.zip"}
    files = {
        f"ppo/{ENV}_1/{ENV}/tensorboard_run.txt": b"/w/runs/r/tb/simple_spread_v3/PPO_1\n",
        f"ppo/{ENV}_1/curriculum/curriculum_state.json": json.dumps(state).encode(),
        "other.txt": b"/w/runs/r/tb",
    }
    out = relocate(files, "/w/runs/r", "/d/runs/r")
    assert out[f"ppo/{ENV}_1/{ENV}/tensorboard_run.txt"] == b"/d/runs/r/tb/simple_spread_v3/PPO_1\n"
    moved = json.loads(out[f"ppo/{ENV}_1/curriculum/curriculum_state.json"])
    assert moved == {**state, "latest_model_path": "/d/runs/r/ppo/c/latest_model.zip"}
    assert out["other.txt"] == files["other.txt"]
    assert relocate(files, "/elsewhere", "/d") == files


def test_the_save_watcher_ships_each_save_once(tmp_path):
    run = tmp_path / "r1"
    folder = run / "ppo" / f"{ENV}_1"
    folder.mkdir(parents=True)
    sent = []
    with SaveWatcher(run, sent.append, poll=0.05, settle=0.0) as watcher:
        (folder / f"{ENV}.zip").write_bytes(b"1")
        deadline = time.monotonic() + 30
        while not sent and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)  # unchanged: nothing more is sent
        count = len(sent)
        os.utime(folder / f"{ENV}.zip", ns=(1, 10**18))
        (folder / f"{ENV}.zip").write_bytes(b"2")
        while len(sent) == count and time.monotonic() < deadline:
            time.sleep(0.05)
    assert count == 1 and sent[0] == {f"ppo/{ENV}_1/{ENV}.zip": b"1"}
    assert sent[-1] == {f"ppo/{ENV}_1/{ENV}.zip": b"2"} and watcher.sent == len(sent)


# --------------------------------------------------------------------------- a sweep on S3
def test_a_sweep_writes_to_s3_resumes_from_it_and_report_reads_it(s3_server, tmp_path):
    ray = pytest.importorskip("ray")
    from sb3_robust_cl.config.sweep_file import parse_sweep
    from sb3_robust_cl.report.writer import write_report
    from sb3_robust_cl.run.sweep_driver import run_sweep

    sweep = parse_sweep(
        {
            "name": "s3",
            "games": [ENV],
            "seeds": [0],
            "budget": 200,
            "eval_episodes": 4,
            "env_kwargs": {"max_cycles": 10, "N": 1},
            "hyperparams": {
                "n_envs": 2,
                "policy_kwargs": "dict(net_arch=[8])",
                "n_steps": 16,
                "batch_size": 32,
                "n_epochs": 1,
            },
            "methods": {"baseline": {"levels": {"obs": [0.0]}}},
        }
    )
    uri = f"s3://{s3_server}/{tmp_path.name}/cn"

    class Quiet:
        def print(self, *args, **kwargs):
            pass

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_sweep(sweep, tmp_path / "driver", storage=uri, console=Quiet())
        assert (summary.ok, summary.failed) == (1, 0)
        again = run_sweep(sweep, tmp_path / "driver", storage=uri, console=Quiet())
        assert again.skipped == 1 and again.ok == 0  # its finished row, read from S3
    finally:
        ray.shutdown()
    storage = Storage(uri)
    (row,) = ResultsStore(uri).rows()
    assert row["status"] == "ok" and storage.read_bytes(row["model"])
    assert any("tfevents" in name for name in storage.read_folder(row["tensorboard_dir"]))
    assert not (tmp_path / "driver" / "runs").exists()
    report = write_report([uri], tmp_path / "report")
    assert "baseline" in report.read_text()


# --------------------------------------------------------------------------- the CLI flag
SMOKE = "zoo_configs/sweeps/smoke.yml"


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", SMOKE, "-f", "{tmp}/d", "--storage", "nosuchscheme://b/x", "--dry-run"],
        ["report", "nosuchscheme://b/x", "-o", "{tmp}/out"],
    ],
)
def test_a_storage_fsspec_cannot_open_exits_2_with_one_line(argv, tmp_path, capsys, monkeypatch):
    from sb3_robust_cl.cli import main

    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and "fsspec cannot open nosuchscheme://" in err
    assert len(err.strip().splitlines()) == 1


def test_a_dry_run_reads_the_plan_from_the_storage(tmp_path, capsys, monkeypatch):
    from sb3_robust_cl.cli import main
    from sb3_robust_cl.config.sweep_file import load_sweep
    from sb3_robust_cl.run.sweep_run import base_row

    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    uri = f"memory://sweeps/{tmp_path.name}"
    first = load_sweep(SMOKE).runs[0]
    ResultsStore(uri).write_row({**base_row(first), "status": "ok"})
    assert main(["sweep", SMOKE, "-f", str(tmp_path / "d"), "--storage", uri, "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"finished {first.run_id}")
    assert all(line.startswith("todo") for line in lines[1:]) and len(lines) == 6


@pytest.mark.parametrize(
    "storage, message",
    [("file://", "names no folder"), ("file://{tmp}/afile.txt", "afile.txt")],
)
def test_a_file_uri_storage_is_checked_as_the_folder_it_names(
    storage, message, tmp_path, capsys, monkeypatch
):
    from sb3_robust_cl.cli import main

    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    (tmp_path / "afile.txt").write_text("not a folder")
    argv = ["sweep", str(SMOKE), "-f", str(tmp_path / "d"), "--storage"]
    assert main([*argv, storage.replace("{tmp}", str(tmp_path)), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
