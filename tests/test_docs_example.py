"""The examples in docs/callbacks.md run, and the doc shows the example file verbatim."""

from __future__ import annotations

import json
import re
import runpy
from pathlib import Path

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
