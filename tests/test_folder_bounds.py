"""Nothing outside the folder given is written or read: a link inside a run folder, rows that
name paths elsewhere, and two trainings of one run folder at once are refused."""

import os
import subprocess
import sys
import time

import pytest

from sb3_robust_cl.cli import main
from sb3_robust_cl.run.results import ResultsStore, load_results


def test_a_link_inside_a_run_folder_stops_a_resume_before_it_writes(run_folder, tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    inner = run_folder / "simple_spread_v3"
    inner.rename(outside / "simple_spread_v3")
    os.symlink(outside / "simple_spread_v3", inner)
    before = {p.name: p.stat().st_mtime_ns for p in (outside / "simple_spread_v3").iterdir()}
    capsys.readouterr()
    assert main(["train", "--resume", str(run_folder), "-n", "128"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "symbolic link" in err[0], err
    after = {p.name: p.stat().st_mtime_ns for p in (outside / "simple_spread_v3").iterdir()}
    assert before == after  # nothing written through the link


def holds_flock(pid, path):
    """Whether process ``pid`` holds a flock on ``path`` (Linux's /proc/locks)."""
    if not path.exists():
        return False
    inode = str(os.stat(path).st_ino)
    with open("/proc/locks") as locks:
        for line in locks:
            fields = line.split()
            if "FLOCK" in fields and str(pid) in fields:
                if any(f.split(":")[-1] == inode for f in fields if f.count(":") == 2):
                    return True
    return False


def test_a_second_training_of_one_run_folder_is_refused(run_folder, tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    first = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sb3_robust_cl.cli",
            "train",
            "--resume",
            str(run_folder),
            "-n",
            "200000",
            "--eval-freq",
            "0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 120
        lock = run_folder / ".train.lock"
        while time.monotonic() < deadline and first.poll() is None:
            if holds_flock(first.pid, lock):  # read from /proc/locks: probing by taking the
                break  # lock would race the first process for it
            time.sleep(0.2)
        assert first.poll() is None, first.stderr.read()
        second = subprocess.run(
            [
                sys.executable,
                "-m",
                "sb3_robust_cl.cli",
                "train",
                "--resume",
                str(run_folder),
                "-n",
                "200000",
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
        )
        assert second.returncode == 2, second.stderr
        assert "another process is training in" in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    finally:
        first.terminate()
        first.wait(timeout=120)
    # once the first has ended, a resume proceeds again
    assert main(["train", "--resume", str(run_folder), "-n", "64"]) == 0


@pytest.mark.parametrize(
    "field, value",
    [
        ("run_dir", "/proc/self/cwd"),
        ("run_dir", "../elsewhere/runs/x"),
        ("tensorboard_dir", "/etc"),
        ("model", "runs/../../secret.zip"),
        ("run_dir", ["a", "list"]),
    ],
)
def test_rows_that_name_paths_outside_the_sweep_folder_are_refused(tmp_path, field, value):
    store = ResultsStore(tmp_path / "sweep")
    row = {"run_id": "r", "game": "simple_spread_v3", "method": "baseline", "status": "failed"}
    row[field] = value
    store.write_row(row)
    why = "must be str" if isinstance(value, list) else "not a path inside the sweep folder"
    with pytest.raises(ValueError, match=f"`{field}`.*{why}"):
        load_results(tmp_path / "sweep")
    with pytest.raises(ValueError, match=f"r.json.*`{field}`"):
        store.read_row("r")


def test_a_link_out_of_the_sweep_folder_is_refused_and_csv_rows_too(tmp_path):
    root = tmp_path / "sweep"
    store = ResultsStore(root)
    (root / "runs").mkdir(parents=True)
    os.symlink(tmp_path, root / "runs" / "escape")
    store.write_row(
        {
            "run_id": "r",
            "game": "g",
            "method": "baseline",
            "status": "failed",
            "run_dir": "runs/escape",
        }
    )
    with pytest.raises(ValueError, match="not a path inside"):
        load_results(root)
    store.row_path("r").unlink()
    (root / "results.csv").write_text("run_id,game,method,status,run_dir\nr,g,m,ok,/tmp\n")
    with pytest.raises(ValueError, match=r"results.csv.*`run_dir` '/tmp'"):
        load_results(root)
    (root / "results.csv").write_text("run_id,game,method,status,run_dir\nr,g,m,ok,runs/r\n")
    assert list(load_results(root)["run_dir"]) == ["runs/r"]


def test_a_resume_follows_a_saved_tensorboard_folder_only_where_the_run_logged(
    run_folder, tmp_path, capsys
):
    import yaml

    args_path = run_folder / "simple_spread_v3" / "args.yml"
    saved = yaml.safe_load(args_path.read_text())
    saved["tensorboard_log"] = str(tmp_path / "elsewhere")  # never a log of this run
    (tmp_path / "elsewhere").mkdir()
    args_path.write_text(yaml.safe_dump(saved))
    capsys.readouterr()
    assert main(["train", "--resume", str(run_folder), "-n", "128"]) == 2
    assert "holds no logs of this run" in capsys.readouterr().err
    assert list((tmp_path / "elsewhere").iterdir()) == []
    tb = tmp_path / "tb"  # given on the command line, it is the user's choice
    assert main(["train", "--resume", str(run_folder), "-n", "128", "-tb", str(tb)]) == 0
    assert (tb / "simple_spread_v3").is_dir()


def test_a_sweep_folder_whose_runs_or_rows_are_links_is_refused(tmp_path):
    from sb3_robust_cl.config.sweep_file import load_sweep
    from sb3_robust_cl.run.sweep_driver import run_sweep

    sweep = load_sweep("zoo_configs/sweeps/smoke.yml")
    for name in ("runs", "rows"):
        root = tmp_path / name / "sweep"
        root.mkdir(parents=True)
        (tmp_path / name / "victim").mkdir()
        os.symlink(tmp_path / name / "victim", root / name)
        with pytest.raises(ValueError, match="is a symbolic link"):
            run_sweep(sweep, root)
        assert list((tmp_path / name / "victim").iterdir()) == []


def test_a_model_zip_that_unpacks_to_more_than_a_model_is_refused(run_folder, monkeypatch):
    import sb3_cl_callbacks.persist as persist

    model = run_folder / "simple_spread_v3.zip"
    assert persist.read_zip_data(model)  # a real model reads
    monkeypatch.setattr(persist, "MAX_UNPACKED", 1000)  # as a zip bomb would exceed 2 GiB
    with pytest.raises(ValueError, match="unpacks to .* MiB.*refused"):
        persist.read_zip_data(model)
    with pytest.raises(ValueError, match="refused"):
        persist.load_weights(model)


@pytest.mark.parametrize("flag", ["-f", "-tb"])
def test_a_link_below_the_given_folder_is_refused_before_anything_is_written(
    tmp_path, tiny_zoo, capsys, flag
):
    # -f logs with logs/ppo a link (or -tb tb with tb/simple_spread_v3 one) would have put the
    # run in the link's target, outside the folder given
    given, outside = tmp_path / "given", tmp_path / "OUTSIDE"
    given.mkdir(), outside.mkdir()
    os.symlink(outside, given / ("ppo" if flag == "-f" else "simple_spread_v3"))
    args = ["train", "--env", "cn", "-conf", str(tiny_zoo()), "--eval-freq", "0"]
    args += (
        ["-f", str(given)] if flag == "-f" else ["-f", str(tmp_path / "logs"), "-tb", str(given)]
    )
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "symbolic link" in err[0] and "OUTSIDE" in err[0], err
    assert list(outside.iterdir()) == []


def test_a_resume_follows_a_saved_tensorboard_folder_only_to_its_own_run(tmp_path, tiny_zoo):
    logs, tb = tmp_path / "logs", tmp_path / "tb"
    base = ["train", "--env", "cn", "-conf", str(tiny_zoo()), "-f", str(logs), "-tb", str(tb)]
    base += ["--eval-freq", "0", "--verbose", "0"]
    assert main(base) == 0 and main(base) == 0
    own, other = logs / "ppo" / "simple_spread_v3_1", logs / "ppo" / "simple_spread_v3_2"
    assert main(["train", "--resume", str(own), "-n", "512", "--verbose", "0"]) == 0
    # a folder crafted to name run 1's TensorBoard folder as its own is refused ...
    crafted = tmp_path / "crafted"
    subprocess.run(["cp", "-r", str(other), str(crafted)], check=True)
    (crafted / "simple_spread_v3" / "tensorboard_run.txt").write_text(
        str(tb / "simple_spread_v3" / "PPO_1") + "\n"
    )
    before = sorted(p.name for p in (tb / "simple_spread_v3" / "PPO_1").iterdir())
    assert main(["train", "--resume", str(crafted), "-n", "512", "--verbose", "0"]) == 2
    assert sorted(p.name for p in (tb / "simple_spread_v3" / "PPO_1").iterdir()) == before
