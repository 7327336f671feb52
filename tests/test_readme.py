"""Every Python example in the README runs."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["model"].num_timesteps >= 10_000
    assert namespace["sb3_robust_cl"].find_noise_wrappers(namespace["env"], "obs")[0].std == 0.3


def test_readme_names_the_two_setup_commands_and_ci_runs_the_second():
    text = README.read_text()
    assert "make demo" in text and "make test" in text
    assert "make test" in (README.parent / ".ci" / "run").read_text()
