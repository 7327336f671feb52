"""Slow learning checks (`make test-slow`, i.e. `pytest -m slow`): the plugin's pieces learn.

The default test run leaves them out (`addopts = "-m 'not slow'"` in pyproject.toml); each takes
well under a minute on 2 cores.
"""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

from sb3_robust_cl.cli import main

pytestmark = pytest.mark.slow

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "single_agent_curriculum.py"

ONE_LANDMARK = """
simple_spread_v3:
  n_envs: 16
  n_timesteps: 100000
  policy_kwargs: "dict(net_arch=[64, 64])"
  n_steps: 64
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  env_kwargs: {N: 1, max_cycles: 25}
"""


def test_shared_policy_ppo_masters_one_landmark_navigation(tmp_path):
    """`train` then `evaluate`: PPO reaches 0.9 success under the held rule (goal kept for 10
    consecutive steps) within 100k agent-steps (0.94 at 40k with seed 0)."""
    conf = tmp_path / "one.yml"
    conf.write_text(ONE_LANDMARK)
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "--seed", "0"]
    assert main(args + ["--eval-freq", "25000", "--eval-episodes", "100", "--verbose", "0"]) == 0
    run = logs / "ppo" / "simple_spread_v3_1"
    successes = np.load(run / "evaluations.npz")["successes"].mean(axis=1)
    assert successes[-1] >= 0.9, successes
    assert main(["evaluate", str(run), "--n-episodes", "200", "--noise", "obs=0,1"]) == 0
    rows = json.loads((run / "evaluation.json").read_text())["rows"]
    clean, noisy = (row["success_mean"] for row in rows)
    assert clean >= 0.9
    assert noisy < clean  # trained without noise: observation noise 1.0 costs success


def test_single_agent_example_runs_its_curriculum_to_the_end_with_its_defaults(tmp_path, capsys):
    """docs/examples/single_agent_curriculum.py as docs/callbacks.md runs it: the default
    budget takes the curriculum until no higher level is mastered (seed 0: obs 0.4)."""
    example = runpy.run_path(str(EXAMPLE), run_name="docs_example")["main"]
    callback = example(["--save-path", str(tmp_path)])
    assert callback.done
    assert callback.mastered["obs"] >= 0.3
    assert "done=True" in capsys.readouterr().out
