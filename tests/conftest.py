import contextlib
import subprocess
import sys

import pytest

import sb3_robust_cl


@pytest.fixture
def spread():
    """A small cooperative-navigation VecEnv factory."""

    def build(n_envs=2, **kwargs):
        return sb3_robust_cl.make_vec_env("simple_spread_v3", n_envs, **kwargs)

    return build


def positions(venv):
    """True positions of every agent of every copy, (copies, agents, 2)."""
    return venv.world_state().agent_pos


#: the smallest zoo entry that trains: 2 copies of navigation, 10-step episodes, a tiny net
TINY_ENTRY = """
simple_spread_v3:
  n_envs: 2
  n_timesteps: {steps}
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 16
  batch_size: 32
  n_epochs: 1
  env_kwargs: {{max_cycles: 10}}
{extra}
"""


def write_tiny_zoo(path, extra="", steps=64):
    """Write :data:`TINY_ENTRY` (``extra``: more keys of the entry, YAML) to ``path``."""
    import textwrap

    path.write_text(TINY_ENTRY.format(steps=steps, extra=textwrap.indent(extra, "  ")))
    return path


@pytest.fixture
def tiny_zoo(tmp_path):
    """``tiny_zoo(extra="", steps=64)``: a zoo file of the tiny entry in ``tmp_path``."""

    def write(extra="", steps=64):
        return write_tiny_zoo(tmp_path / "conf.yml", extra, steps)

    return write


@pytest.fixture
def run_folder(tmp_path, tiny_zoo):
    """A run folder of the tiny entry, trained by the CLI (no evaluations)."""
    from sb3_robust_cl.cli import main

    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(tiny_zoo()), "-f", str(logs), "--eval-freq", "0"]
    assert main(args) == 0
    return logs / "ppo" / "simple_spread_v3_1"


def edit_zip_data(path, **fields):
    """Set ``fields`` in an SB3 model zip's JSON ``data`` (as an edited or crafted file would);
    returns the values they replaced."""
    import json
    import zipfile

    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    before = {key: data.get(key) for key in fields}
    data.update(fields)
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, blob in members.items():
            archive.writestr(name, blob)
    return before


#: A PPO that trains in seconds (nothing is learnt): the sweep tests' hyperparameters.
TINY_PPO = {
    "n_envs": 2,
    "policy_kwargs": "dict(net_arch=[8])",
    "n_steps": 16,
    "batch_size": 32,
    "n_epochs": 1,
}


class Quiet:
    """A console for ``run_sweep(console=...)`` that keeps what it is given to print."""

    def __init__(self):
        self.lines = []

    def print(self, text, *args, **kwargs):
        self.lines.append(str(text))


def tiny_sweep(name, methods, **top):
    """A sweep file's mapping whose runs take seconds: one seed of one-agent navigation in
    10-step episodes under the any-step rule, :data:`TINY_PPO`, threshold 0.02 (an untrained
    policy passes it); ``top`` sets or adds top-level keys."""
    return {
        "name": name,
        "games": ["simple_spread_v3"],
        "seeds": [0],
        "budget": 200,
        "threshold": 0.02,
        "eval_episodes": 10,
        "env_kwargs": {"max_cycles": 10, "N": 1, "success_rule": "any"},
        "hyperparams": TINY_PPO,
        **top,
        "methods": methods,
    }


def tiny_curriculum(**settings):
    """The tiny sweeps' curriculum block: obs up to 0.1 in one step, patience 1, evaluations
    every 64 agent-steps; ``settings`` set or add keys."""
    return {
        "kinds": ["obs"],
        "limits": {"obs": 0.1},
        "steps": {"obs": 0.1},
        "eval_freq": 64,
        "n_eval_episodes": 10,
        "patience": 1,
        "deterministic": False,
        "skip_ahead": False,
        **settings,
    }


@pytest.fixture(scope="session")
def smoke_results(tmp_path_factory):
    """The smoke sweep's runs (zoo_configs/sweeps/smoke.yml), executed in this process once
    for the session (Ray's part is tested in test_sweep): what the report tests read."""
    import shutil
    from pathlib import Path

    from sb3_robust_cl.config.sweep_file import load_sweep
    from sb3_robust_cl.run.results import ResultsStore
    from sb3_robust_cl.run.sweep_run import execute_run

    smoke = Path(__file__).resolve().parent.parent / "zoo_configs" / "sweeps" / "smoke.yml"
    root = tmp_path_factory.mktemp("smoke")
    for run in load_sweep(smoke).runs:
        row = execute_run(run, root)
        assert row["status"] == "ok", row["error"]
    ResultsStore(root).rebuild_csv()
    shutil.copy(smoke, root / "sweep.yml")
    return root


_HOLD_LOCK = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
print("locked", flush=True)
time.sleep(600)
"""


@contextlib.contextmanager
def lock_held_elsewhere(path):
    """Another process holds the sweep lock ``path`` until the block ends, then is SIGKILLed
    (no clean-up: the kernel drops the lock)."""
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD_LOCK, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
