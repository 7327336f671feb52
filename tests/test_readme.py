"""Every Python example in the README runs."""

import re
from pathlib import Path

import numpy as np
import pytest

from sb3_robust_cl.noise.sampling import truncated_normal_std

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["model"].num_timesteps >= 10_000
    # the level the snippet set acts on the next step: the noise seen is TN(0, 0.3)
    env = namespace["env"]
    obs_noise = namespace["sb3_robust_cl"].find_noise_wrappers(env, "obs")[0]
    clean, step_wait = [], obs_noise.venv.step_wait
    obs_noise.venv.step_wait = lambda: (out := step_wait(), clean.append(out[0].copy()))[0]
    env.reset()
    noise = []
    for _ in range(10):
        obs, _, _, _ = env.step(np.zeros(env.num_envs, dtype=int))
        noise.append((obs - clean[-1])[obs_noise.feature_mask])
    noise = np.concatenate(noise)
    assert np.abs(noise).max() <= 0.6 + 1e-5
    assert noise.std() == pytest.approx(truncated_normal_std(2.0) * 0.3, rel=0.05)
    assert not (obs - clean[-1])[~obs_noise.feature_mask].any()  # agent ids stay clean


def test_readme_names_the_two_setup_commands_and_ci_runs_the_second():
    text = README.read_text()
    assert "make demo" in text and "make test" in text
    assert "make test" in (README.parent / ".ci" / "run").read_text()
