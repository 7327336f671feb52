"""Every bad input of issue 13 as one line and exit code 2, with nothing created."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sb3_robust_cl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "zoo_configs" / "sweeps" / "smoke.yml"
ENV = "simple_spread_v3"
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


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny normalised curriculum run."""
    root = tmp_path_factory.mktemp("trained")
    conf = root / "cl.yml"
    conf.write_text(CONF.format(budget=400))
    code = main(
        ["train", "--env", "cn", "-conf", str(conf), "-f", str(root / "logs"), "--curriculum"]
        + ["obs", "--seed", "0", "--verbose", "0"]
    )
    assert code == 0
    return root / "logs" / "ppo" / f"{ENV}_1"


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
    ("train --env cn --curriculum obs obs", "lists 'obs' twice"),
    ("train --env cn -conf noise_above_max.yml", "above the highest obs level 100"),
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
