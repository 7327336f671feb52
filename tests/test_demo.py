"""The README's main command (`sb3-robust-cl demo`), on a tiny budget."""

import json

import pytest

from sb3_cl_callbacks import CurriculumSchedule
from sb3_robust_cl.cli import main


def demo_results(folder):
    """The run folder, its curriculum state (with the schedule's ``mastered``) and evaluation."""
    run = folder / "ppo" / "simple_spread_v3_1"
    state = json.loads((run / "curriculum" / "curriculum_state.json").read_text())
    state["mastered"] = CurriculumSchedule.from_dict(state["schedule"]).mastered
    evaluation = json.loads((run / "evaluation.json").read_text())
    return run, state, evaluation


def test_demo_prints_levels_and_where_things_are(tmp_path, capsys):
    assert main(["demo", "-f", str(tmp_path), "-n", "1200"]) == 0
    out = capsys.readouterr().out
    run, state, evaluation = demo_results(tmp_path)
    # 1200 agent-steps come before the first curriculum evaluation: nothing is mastered, and
    # the final model is evaluated noise-free and 0.2 above
    assert state["mastered"] == {"obs": None}
    assert "levels mastered: obs none (level 0 not yet mastered)" in out
    assert evaluation["model"] == str(run / "simple_spread_v3.zip")
    assert [(r["noise_obs"], r["episodes"]) for r in evaluation["rows"]] == [(0.0, 100), (0.2, 100)]
    assert "noise_obs" in out and "written:" in out  # the evaluation table
    assert f"model: {run / 'simple_spread_v3.zip'}" in out
    assert f"TensorBoard: tensorboard --logdir {tmp_path / 'tensorboard'}" in out
    assert (run / "evaluation.csv").is_file()
    assert any((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))


def test_demo_evaluates_the_checkpoint_that_mastered_the_printed_level(
    tmp_path, capsys, monkeypatch
):
    """The demo's settings made easy to master (one landmark, the any rule, a low threshold,
    an evaluation every rollout), so that a tiny budget masters levels."""
    from sb3_robust_cl.config import zoo

    load_config = zoo.load_config  # the demo imports it when it runs

    def easy(*args, hyperparams, env_kwargs, **kwargs):
        curriculum = {
            **hyperparams["curriculum"],
            "eval_freq": 4096,
            "threshold": 0.02,
            "deterministic": False,
            "patience": 1,
        }
        return load_config(
            *args,
            hyperparams={**hyperparams, "curriculum": curriculum},
            env_kwargs={**env_kwargs, "N": 1, "success_rule": "any"},
            **kwargs,
        )

    monkeypatch.setattr(zoo, "load_config", easy)
    assert main(["demo", "-f", str(tmp_path), "-n", "8192"]) == 0
    out = capsys.readouterr().out
    run, state, evaluation = demo_results(tmp_path)
    mastered = state["mastered"]["obs"]
    assert mastered is not None and mastered > 0  # SkipAhead probes passed
    assert f"levels mastered: obs {mastered}\n" in out
    assert evaluation["model"] == state["last_model_path"]
    assert "mastered_obs-" in evaluation["model"]
    levels = [r["noise_obs"] for r in evaluation["rows"]]
    assert levels == [0.0, mastered, pytest.approx(mastered + 0.2)]
