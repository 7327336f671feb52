"""The examples in docs/callbacks.md run, and the doc shows the example file verbatim."""

from __future__ import annotations

import json
import re
import runpy
from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv

DOCS = Path(__file__).resolve().parents[1] / "docs"
EXAMPLE = DOCS / "examples" / "single_agent_curriculum.py"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (DOCS / "callbacks.md").read_text(), re.S)


def test_doc_shows_the_example_file_verbatim():
    assert EXAMPLE.read_text() in python_blocks()


def test_pure_schedule_snippet_runs():
    (snippet,) = [b for b in python_blocks() if "schedule = CurriculumSchedule(" in b]
    namespace: dict = {}
    exec(compile(snippet, "docs/callbacks.md", "exec"), namespace)
    assert namespace["schedule"].levels == {"obs": 0.1}
    assert namespace["saved"]["state"]["k"] == [1]


def run_snippet(marker: str) -> dict:
    """Run the docs block containing ``marker``, with ``eval_env`` (the reader's) given."""
    (snippet,) = [b for b in python_blocks() if marker in b]
    namespace: dict = {"eval_env": DummyVecEnv([lambda: gym.make("CartPole-v1")])}
    exec(compile(snippet, "docs/callbacks.md", "exec"), namespace)
    return namespace


def test_own_algorithm_snippet_plugs_in_and_behaves_as_it_says():
    namespace = run_snippet("class RaiseTogether:")
    schedule, callback = namespace["schedule"], namespace["callback"]
    assert callback.schedule is schedule
    assert schedule.report(0.9, timesteps=10) == "mastered"
    assert schedule.levels == {"obs": 0.05, "action": 0.1}
    assert schedule.mastered == {"obs": 0.0, "action": 0.0}
    assert [schedule.report(0.5, timesteps=t) for t in (20, 30)] == ["not_mastered"] * 2
    again = type(schedule).from_dict(json.loads(json.dumps(schedule.to_dict())))
    for s in (schedule, again):
        assert s.report(0.1, timesteps=40) == "saturated"
        assert s.done and s.levels == s.mastered == {"obs": 0.0, "action": 0.0}
    assert again.to_dict() == schedule.to_dict()


def test_ramp_snippet_runs():
    namespace = run_snippet("ramp = LinearRampSchedule(")
    assert namespace["callback"].schedule is namespace["ramp"]
    assert namespace["callback"].update_freq == 100


def test_single_agent_example_masters_observation_noise(tmp_path, capsys):
    main = runpy.run_path(str(EXAMPLE), run_name="docs_example")["main"]
    callback = main(["--timesteps", "8192", "--save-path", str(tmp_path)])
    out = capsys.readouterr().out

    mastered = callback.mastered["obs"]
    assert mastered is not None and mastered >= 0.2  # seed 0: 0.35 (a level above 0 at all)
    passed = [e for e in callback.history if e["event"] in ("mastered", "probe_passed")]
    assert mastered == max(e["levels"]["obs"] for e in passed)
    assert f"mastered: {callback.mastered}" in out
    assert callback.model.num_timesteps <= 8192
    state = json.loads((tmp_path / "curriculum_state.json").read_text())
    assert state["schedule"]["state"]["history"] == callback.history
    assert Path(state["last_model_path"]).name == f"mastered_obs-{callback.mastered['obs']}.zip"
    assert Path(state["last_model_path"]).exists()
    assert (tmp_path / "latest_model.zip").exists()
