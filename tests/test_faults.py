"""Faults with real processes: kill -9 at seeded random moments and resume, crafted model files
that must not run code, and every bad input of issue 13 as one line and exit code 2."""

from __future__ import annotations

import base64
import contextlib
import csv
import io
import json
import os
import pickle
import shlex
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_cl_callbacks.persist import load_weights, read_vecnormalize
from sb3_robust_cl.cli import main
from sb3_robust_cl.run.models import saved_timesteps

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "zoo_configs" / "sweeps" / "smoke.yml"
ENV = "simple_spread_v3"
#: Seeds the kill moments (fractions of the uninterrupted run's training time).
KILL_SEED = 11
BUDGET = 4000

CONF = """
simple_spread_v3:
  n_envs: 4
  n_timesteps: {budget}
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 25
  batch_size: 50
  n_epochs: 1
  normalize: true
  env_kwargs: {{N: 1, max_cycles: 10, success_rule: any}}
  curriculum:
    kinds: {{obs: {{step: 0.05, limit: 1.0}}, action: {{step: 0.25, limit: 2.0}}}}
    threshold: 0.1
    eval_freq: 200
    n_eval_episodes: 20
    probe_episodes: 20
    patience: 3
    train_on: true
"""


def child_env() -> dict[str, str]:
    """This checkout first on the path of every child process."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sb3_robust_cl.cli", *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env=child_env(),
    )


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.02)


def kill_9(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def timed_run(args: list[str], run: Path) -> float:
    """Run ``args`` to the end as a process: the seconds from its first save (training has
    started) to its end, the time line the kill moments are drawn on."""
    proc = start(*args)
    wait_for(run / f"{ENV}.zip", proc)
    began = time.monotonic()
    assert proc.wait(timeout=300) == 0, proc.stderr.read().decode()
    return time.monotonic() - began


def kill_during_training(args: list[str], run: Path, fraction: float, seconds: float) -> None:
    """Start ``args`` as a process, wait until its saved model holds ``fraction`` of the
    budget (progress, not the clock: a loaded machine must not move the kill past the end),
    let it train a seeded moment more (up to a tenth of the uninterrupted run's ``seconds``)
    and kill -9 it while it still trains."""
    proc = start(*args)
    model = run / f"{ENV}.zip"
    wait_for(model, proc)
    deadline = time.monotonic() + 240
    while saved_timesteps(model) < fraction * BUDGET:
        assert proc.poll() is None, "the run ended before the kill: the moment came too late"
        assert time.monotonic() < deadline, f"{model} never reached {fraction:.2f} of the budget"
        time.sleep(0.02)
    time.sleep(0.1 * fraction * seconds)
    assert proc.poll() is None, "the run ended before the kill: the moment came too late"
    kill_9(proc)


def history(run: Path) -> list[dict]:
    path = run / "curriculum" / "curriculum_state.json"
    if not path.is_file():
        return []
    return json.loads(path.read_text())["schedule"]["state"]["history"]


def assert_whole(run: Path, *, temp_files_allowed: bool) -> None:
    """Every file of the run reads back completely; after a resume no temporary file is left."""
    temp = [p for p in run.rglob(".*.tmp")]
    assert temp_files_allowed or not temp, temp
    for path in run.rglob("*"):
        if not path.is_file() or path.name.endswith(".tmp"):
            continue
        if path.suffix == ".zip":
            with zipfile.ZipFile(path) as archive:
                assert archive.testzip() is None, path
            assert load_weights(path)["policy"], path  # weights_only: loads, no code
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.name.endswith("_vecnormalize.npz") or path.name == "vecnormalize.npz":
            read_vecnormalize(path)
        elif path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                assert len({len(data[k]) for k in data.files}) == 1, path  # rows agree
        elif path.name == "monitor.csv":  # SB3's Monitor: a #{json} header, then rows
            lines = path.read_text().splitlines()
            assert lines[0].startswith("#") and json.loads(lines[0][1:]), path
            rows = list(csv.reader(io.StringIO("\n".join(lines[1:]))))
            if temp_files_allowed and rows:  # a kill may cut the row being appended
                rows = rows[:-1] if len(rows[-1]) != len(rows[0]) else rows
            assert len({len(r) for r in rows}) == 1, path
        elif path.suffix == ".csv":
            rows = list(csv.reader(io.StringIO(path.read_text())))
            assert len({len(r) for r in rows}) == 1, path
        elif path.suffix == ".yml":
            yaml.safe_load(path.read_text())


def kill_moments(n: int) -> np.ndarray:
    return np.random.default_rng(KILL_SEED).uniform(0.05, 0.8, size=n)


def test_kill_9_a_curriculum_at_seeded_moments_then_resume_loses_nothing(tmp_path):
    """kill -9 at 3 seeded moments; each resumes to the end with the uninterrupted run's
    history up to its last save, every level and checkpoint kept, every file whole."""
    conf = tmp_path / "cl.yml"
    conf.write_text(CONF.format(budget=BUDGET))
    args = ["train", "--env", "cn", "-conf", str(conf), "--curriculum", "obs", "action"]
    args += ["--seed", "1", "--verbose", "0", "--save-freq", "300", "--save-minutes", "0"]
    seconds = timed_run([*args, "-f", str(tmp_path / "ref")], tmp_path / "ref" / "ppo" / f"{ENV}_1")
    reference = history(tmp_path / "ref" / "ppo" / f"{ENV}_1")
    assert len(reference) >= 8  # the curriculum does something to lose

    for i, fraction in enumerate(kill_moments(3)):
        logs = tmp_path / f"killed{i}"
        run = logs / "ppo" / f"{ENV}_1"
        kill_during_training([*args, "-f", str(logs)], run, fraction, seconds)
        assert_whole(run, temp_files_allowed=True)
        at_kill = history(run)
        state = json.loads((run / "curriculum" / "curriculum_state.json").read_text())
        mastered_at_kill = state["schedule"]["state"]["mastered_k"]  # steps above start

        assert main(["train", "--resume", str(run), "--verbose", "0"]) == 0
        final = history(run)
        assert at_kill == reference[: len(at_kill)], f"kill {i}: history differs before the kill"
        assert final[: len(at_kill)] == at_kill, f"kill {i}: the resume rewrote history"
        state = json.loads((run / "curriculum" / "curriculum_state.json").read_text())
        mastered_after = state["schedule"]["state"]["mastered_k"]
        assert all(  # no level lost (None: nothing mastered yet)
            before is None or (after is not None and after >= before)
            for before, after in zip(mastered_at_kill, mastered_after)
        ), (mastered_at_kill, mastered_after)
        for event in final:  # every mastered level set has its checkpoint
            if event["event"] in ("mastered", "probe_passed"):
                name = "_".join(f"{k}-{v}" for k, v in event["levels"].items())
                assert (run / "curriculum" / f"mastered_{name}.zip").is_file(), name
        assert state["last_model_path"] and Path(state["last_model_path"]).is_file()
        assert saved_timesteps(run / f"{ENV}.zip") >= BUDGET  # resumed to the end
        assert_whole(run, temp_files_allowed=False)
        assert not (logs / "ppo" / f"{ENV}_2").exists()


def test_kill_9_a_plain_run_at_seeded_moments_then_resume_loses_nothing(tmp_path):
    """The same for a run without curriculum: its evaluations up to the last save are the
    uninterrupted run's, none is repeated after the resume, and it trains to the end."""
    conf = tmp_path / "plain.yml"
    conf.write_text(CONF.format(budget=BUDGET))
    args = ["train", "--env", "cn", "-conf", str(conf), "--noise", "obs=0.1", "--seed", "2"]
    args += ["--verbose", "0", "--eval-freq", "400", "--eval-episodes", "8"]
    args += ["--save-freq", "300", "--save-minutes", "0"]
    seconds = timed_run([*args, "-f", str(tmp_path / "ref")], tmp_path / "ref" / "ppo" / f"{ENV}_1")

    def evaluations(run: Path) -> list[dict]:
        with open(run / "evaluations.csv", newline="") as handle:
            return list(csv.DictReader(handle))

    reference = evaluations(tmp_path / "ref" / "ppo" / f"{ENV}_1")
    assert len(reference) == BUDGET // 400
    for i, fraction in enumerate(kill_moments(2)):
        logs = tmp_path / f"killed{i}"
        run = logs / "ppo" / f"{ENV}_1"
        kill_during_training([*args, "-f", str(logs)], run, fraction, seconds)
        assert_whole(run, temp_files_allowed=True)
        saved = saved_timesteps(run / f"{ENV}.zip")
        assert saved < BUDGET
        assert main(["train", "--resume", str(run), "--verbose", "0"]) == 0
        rows = evaluations(run)
        steps = [int(r["timesteps"]) for r in rows]
        assert steps == sorted(set(steps)), f"kill {i}: an evaluation repeated: {steps}"
        assert steps == [400 * (k + 1) for k in range(len(steps))] and steps[-1] == BUDGET
        kept = [r for r in rows if int(r["timesteps"]) <= saved]
        assert kept == reference[: len(kept)], f"kill {i}: evaluations before the save differ"
        with np.load(run / "evaluations.npz", allow_pickle=False) as data:
            assert data["timesteps"].tolist() == steps
        assert saved_timesteps(run / f"{ENV}.zip") >= BUDGET
        assert_whole(run, temp_files_allowed=False)


# --------------------------------------------------------------------------- crafted files
class Touch:
    """Unpickling this creates ``path``: the code a crafted file would run."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny normalised curriculum run (this project's own files)."""
    root = tmp_path_factory.mktemp("trained")
    conf = root / "cl.yml"
    conf.write_text(CONF.format(budget=400))
    code = main(
        ["train", "--env", "cn", "-conf", str(conf), "-f", str(root / "logs"), "--curriculum"]
        + ["obs", "--seed", "0", "--verbose", "0"]
    )
    assert code == 0
    return root / "logs" / "ppo" / f"{ENV}_1"


def rewrite_zip(path: Path, *, data: dict | None = None, member: tuple[str, bytes] | None = None):
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    if data is not None:
        members["data"] = json.dumps(data).encode()
    if member is not None:
        members[member[0]] = member[1]
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def craft_field(path: Path, key: str, marker: Path) -> None:
    """Put a pickle that creates ``marker`` in the ``:serialized:`` field ``key`` of ``data``
    (keeping the readable parts SB3 writes beside it)."""
    data = json.loads(zipfile.ZipFile(path).read("data"))
    entry = dict(data[key]) if isinstance(data.get(key), dict) else {":type:": "<class 'x'>"}
    entry[":serialized:"] = base64.b64encode(pickle.dumps(Touch(marker))).decode()
    data[key] = entry
    rewrite_zip(path, data=data)


@pytest.fixture
def run_copy(trained, tmp_path):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    return copy


@pytest.mark.parametrize(
    "field", ["lr_schedule", "learning_rate", "policy_class", "observation_space"]
)
def test_a_crafted_known_field_is_rebuilt_from_the_config_and_never_unpickled(
    run_copy, tmp_path, capsys, field
):
    marker = tmp_path / "marker"
    craft_field(run_copy / f"{ENV}.zip", field, marker)
    code = main(["evaluate", str(run_copy), "--n-episodes", "2", "-o", str(tmp_path / "e")])
    assert code == 0, capsys.readouterr().err
    assert not marker.exists()


def test_resume_from_a_crafted_model_runs_no_code(run_copy, tmp_path, capsys):
    marker = tmp_path / "marker"
    for path in (run_copy / f"{ENV}.zip", run_copy / "curriculum" / "latest_model.zip"):
        craft_field(path, "lr_schedule", marker)
    assert main(["train", "--resume", str(run_copy), "-n", "600", "--verbose", "0"]) == 0
    assert not marker.exists()
    assert saved_timesteps(run_copy / f"{ENV}.zip") >= 600


def test_a_field_the_config_cannot_rebuild_is_refused_unless_trust_pickle(
    run_copy, tmp_path, capsys
):
    marker = tmp_path / "marker"
    craft_field(run_copy / f"{ENV}.zip", "something_else", marker)
    args = ["evaluate", str(run_copy), "--n-episodes", "2", "-o", str(tmp_path / "e")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trust-pickle" in err[0] and "something_else" in err[0]
    assert not marker.exists()
    # the control: the payload is real, and --trust-pickle does unpickle it
    assert main([*args, "--trust-pickle"]) == 0
    assert marker.exists()


def test_weights_that_are_not_only_weights_are_refused(run_copy, tmp_path, capsys):
    marker = tmp_path / "marker"
    buffer = io.BytesIO()
    import torch

    torch.save({"x": Touch(marker)}, buffer)
    rewrite_zip(run_copy / f"{ENV}.zip", member=("policy.pth", buffer.getvalue()))
    assert main(["evaluate", str(run_copy), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "more than weights" in err[0]
    assert not marker.exists()


def test_pickled_vecnormalize_statistics_are_read_only_with_trust_pickle(
    run_copy, tmp_path, capsys
):
    """An older run's ``.pkl`` statistics (here a crafted one) are never unpickled by default."""
    marker = tmp_path / "marker"
    for npz in run_copy.rglob("*vecnormalize.npz"):
        npz.unlink()
    (run_copy / ENV / "vecnormalize.pkl").write_bytes(pickle.dumps(Touch(marker)))
    args = ["evaluate", str(run_copy), "--n-episodes", "2", "-o", str(tmp_path / "e")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trust-pickle" in err[0] and "vecnormalize.pkl" in err[0]
    assert not marker.exists()
    main([*args, "--trust-pickle"])  # fails later (not VecNormalize), but did unpickle it
    assert marker.exists()


def test_the_curriculum_restores_weights_without_unpickling(run_copy, tmp_path):
    """restore_mastered reads a checkpoint with weights_only: a crafted .pth is refused."""
    from stable_baselines3 import PPO

    from sb3_cl_callbacks import CurriculumCallback

    marker = tmp_path / "marker"
    checkpoint = run_copy / "curriculum" / "latest_model.zip"  # any checkpoint of ours
    buffer = io.BytesIO()
    import torch

    torch.save({"x": Touch(marker)}, buffer)
    rewrite_zip(checkpoint, member=("policy.pth", buffer.getvalue()))
    callback = CurriculumCallback(
        None, {"obs": {"step": 0.05}}, evaluate_fn=lambda *a: 0.0, save_path=tmp_path / "cl"
    )
    callback.last_model_path = str(checkpoint)
    callback.init_callback(PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16))
    with pytest.raises(ValueError, match="more than weights"):
        callback.restore_mastered()
    assert not marker.exists()


# --------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def bad_input_dir(tmp_path_factory, trained):
    """A folder with a run, a plain file, a sweep folder and bad zoo and sweep files."""
    import shutil

    root = tmp_path_factory.mktemp("bad")
    shutil.copytree(trained, root / "run")
    (root / "afile").write_text("not a folder\n")
    (root / "sweepdir").mkdir()
    zoo = {
        "n_envs_overflow": "simple_spread_v3:\n  n_envs: 99999999999999999999\n",
        "n_timesteps_overflow": "simple_spread_v3:\n  n_timesteps: 1e400\n",
        "lr_overflow": "simple_spread_v3:\n  learning_rate: !!float 1e400\n",
        "n_timesteps_negative": "simple_spread_v3:\n  n_timesteps: -5\n",
        "noise_above_max": "simple_spread_v3:\n  noise: {obs: 1000}\n",
        "limit_above_max": "simple_spread_v3:\n  curriculum: {kinds: {obs: {limit: 500}}}\n",
    }
    for name, text in zoo.items():
        (root / f"{name}.yml").write_text(text)
    smoke = yaml.safe_load(SMOKE.read_text())
    for name, key, value in [
        ("sweep_batch", "hyperparams", {"batch_size": -1}),
        ("sweep_cycles", "env_kwargs", {"max_cycles": 0}),
    ]:
        data = dict(smoke)
        data[key] = {**(data.get(key) or {}), **value}
        (root / f"{name}.yml").write_text(yaml.safe_dump(data))
    return root


S = str(SMOKE)
#: (arguments, text the one line must hold). The issue's cases first, then ours.
BAD_INPUT = [
    ("train --env cn --hyperparams batch_size:-1", "`batch_size` must be an integer in [1,"),
    ("train --env cn --hyperparams n_steps:0", "`n_steps` must be an integer in [1,"),
    ("train --env cn --hyperparams gamma:'\"x\"'", "`gamma` must be a number, got 'x'"),
    ("train --env cn --hyperparams \"policy_kwargs:dict(net_arch='abc')\"", "net_arch"),
    ("train --env cn --env-kwargs N:2.5", "`env_kwargs.N` must be an integer, got 2.5"),
    ("train --env cn -f afile", "is a file, not a folder"),
    ("train --env cn -f /proc/nope", "cannot make a folder in '/proc'"),
    ("train --env cn -tb afile", "is a file, not a folder"),
    ("train --env cn -tb /proc/nope", "cannot make a folder in '/proc'"),
    ("evaluate run -o afile", "is a file, not a folder"),
    ("evaluate run -o /proc/nope", "cannot make a folder in '/proc'"),
    ("report sweepdir -o afile", "is a file, not a folder"),
    ("report sweepdir -o /proc/nope", "cannot make a folder in '/proc'"),
    ("demo -f afile", "is a file, not a folder"),
    ("demo -f /proc/nope", "cannot make a folder in '/proc'"),
    (f"sweep {S} -f afile", "is a file, not a folder"),
    (f"sweep {S} -f afile --dry-run", "is a file, not a folder"),
    (f"sweep {S} -f /proc/nope", "cannot make a folder in '/proc'"),
    (f"sweep {S} -f /proc/nope --dry-run", "cannot make a folder in '/proc'"),
    ("train --env cn -conf n_envs_overflow.yml", "`n_envs` must be an integer in [1, 10000]"),
    ("train --env cn -conf n_timesteps_overflow.yml", "`n_timesteps` must be an integer"),
    ("train --env cn --noise obs=1e308", "the highest obs level is 100"),
    ("evaluate run --noise obs=1e308", "the highest obs level is 100"),
    ("train --env cn -conf lr_overflow.yml", "`learning_rate` must be a finite number"),
    ("train --env cn -n 0", "must be a positive integer, got '0'"),
    ("train --env cn -n -5", "must be a positive integer, got '-5'"),
    ("train --env cn -conf n_timesteps_negative.yml", "`n_timesteps` must be an integer"),
    ("train --env cn --noise obs=0.1 obs=0.3", "gives obs twice"),
    ("evaluate run --n-envs 0", "must be a positive integer, got '0'"),
    ("train --env cn --env-kwargs N:100000", "in [1, 8], got 100000 (success tries"),
    ("demo -n -5", "must be a positive integer, got '-5'"),
    ("train --resume run --curriculum action", "--curriculum action (the run has obs)"),
    ("sweep sweep_batch.yml -f out --dry-run", "`batch_size` must be an integer"),
    ("sweep sweep_cycles.yml -f out --dry-run", "`env_kwargs.max_cycles` must be an integer"),
    # ours
    ("sweep sweep_batch.yml -f out", "`batch_size` must be an integer"),
    ("train --env cn --env-kwargs N:9", "in [1, 8], got 9"),
    ("train --env pd --env-kwargs N:65", "in [1, 64], got 65"),
    ("train --env cn --env-kwargs agent_ids:1", "`env_kwargs.agent_ids` must be true or false"),
    ("train --env cn --hyperparams seed:3", "`seed` is set by the command: use --seed"),
    ("train --env cn --hyperparams gamma:1.5", "`gamma` must be in [0, 1]"),
    ("train --env cn --hyperparams policy:CnnPolicyy", "did you mean 'CnnPolicy'"),
    ("train --env cn --seed -1", "must be in [0, 2**31 - 1]"),
    ("train --env cn --eval-episodes 0", "must be a positive integer"),
    ("train --env cn --save-minutes nan", "must be a finite number"),
    ("train --env cn --curriculum obs obs", "lists 'obs' twice"),
    ("train --env cn -conf noise_above_max.yml", "the highest obs level is 100"),
    ("train --env cn -conf limit_above_max.yml --curriculum obs", "curriculum.kinds.obs.limit"),
    ("train --resume run --seed 5", "--seed 5 (the run has 0)"),
    ("train --resume afile", "not a run folder"),
    ("evaluate run --noise obs=0,0.1 obs=0.2", "gives obs twice"),
    ("evaluate run --noise action=500", "the highest action level is 100"),
    (f"sweep {S} -f out --max-concurrent 0", "must be a positive integer"),
    ("enjoy run --fps 0", "must be a positive integer"),
]


def snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[a for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_exit_2_and_creates_nothing(
    bad_input_dir, monkeypatch, capsys, argv, message
):
    monkeypatch.chdir(bad_input_dir)
    before = snapshot(bad_input_dir)
    code = main(shlex.split(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1, err
    assert message in err[0] and "Traceback" not in err[0], err[0]
    assert snapshot(bad_input_dir) == before  # nothing made, not even a log folder


@pytest.mark.parametrize(
    "argv",
    [
        "train --env cn --hyperparams batch_size:1",  # SB3's own assert, turned into one line
        "sweep sweep_batch.yml -f out --dry-run",
        "train --env cn -conf lr_overflow.yml",
    ],
)
def test_bad_input_in_a_real_process_prints_exactly_one_line(bad_input_dir, argv):
    """The console script end to end: stderr is one line (no warning, no traceback)."""
    result = subprocess.run(
        [sys.executable, "-m", "sb3_robust_cl.cli", *shlex.split(argv)],
        capture_output=True,
        text=True,
        cwd=bad_input_dir,
        env=child_env(),
        timeout=120,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr
