"""The curriculum wired into the plugin: real MPE training, levels the env sees, resume."""

import json

import pytest
from stable_baselines3.common.callbacks import BaseCallback
from tbparse import SummaryReader

from sb3_robust_cl.cli import main

CONF = """
simple_spread_v3:
  n_envs: 4
  n_timesteps: {steps}
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 25
  batch_size: 50
  n_epochs: 1
  env_kwargs: {{N: 1, max_cycles: 10, success_rule: any}}
  callback: {callback}
  curriculum:
    kinds:
      obs: {{step: 0.1, limit: 0.3}}
      action: {{step: 0.5, limit: 1.0}}
    threshold: 0.124  # 3 successes in 20 episodes beat it
    eval_freq: 200
    n_eval_episodes: 20
    probe_episodes: 20
    patience: 2
"""


class InterruptAt(BaseCallback):
    """Simulates Ctrl-C after ``timesteps`` agent-steps."""

    def __init__(self, timesteps: int) -> None:
        super().__init__()
        self.timesteps = timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.timesteps:
            raise KeyboardInterrupt
        return True


def write_conf(tmp_path, steps=1600, callback="null"):
    path = tmp_path / "cl.yml"
    path.write_text(CONF.format(steps=steps, callback=callback))
    return path


def state_of(run):
    return json.loads((run / "curriculum" / "curriculum_state.json").read_text())


def test_curriculum_drives_real_training_envs(tmp_path, capsys):
    logs = tmp_path / "logs"
    code = main(
        [
            "train",
            "--env",
            "simple_spread_v3",
            "-conf",
            str(write_conf(tmp_path)),
            "-f",
            str(logs),
            "-tb",
            str(tmp_path / "tb"),
            "--curriculum",
            "obs",
            "action",
            "--no-skip-ahead",  # raised step by step: every level is trained at
            "--seed",
            "0",
            "--eval-freq",
            "-1",
            "--verbose",
            "0",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "levels mastered: obs" in out
    run = logs / "ppo" / "simple_spread_v3_1"
    state = state_of(run)
    history = state["schedule"]["state"]["history"]
    # seed 0: the first evaluation (200 agent-steps) does not beat the threshold, the second
    # (400) masters the noise-free level
    assert [
        (e["event"], e["kind"], e["levels"], e["timesteps"], e["success"]) for e in history[:2]
    ] == [
        ("not_mastered", None, {"obs": 0.0, "action": 0.0}, 200, 0.05),
        ("mastered", None, {"obs": 0.0, "action": 0.0}, 400, 0.15),
    ]
    checkpoints = sorted(p.name for p in (run / "curriculum").glob("mastered_obs-*_action-*.zip"))
    assert checkpoints, "a checkpoint per mastered level set"

    def training_levels(step):
        """The levels the schedule had set by ``step`` (a failed probe's are not trained at)."""
        levels = {"obs": 0.0, "action": 0.0}
        for event in history:
            if event["timesteps"] <= step and event["event"] != "probe_failed":
                levels = event["levels"]
        return levels

    # the training env really ran at the schedule's levels: TensorBoard's noise/<kind>, logged
    # at every rollout end, follows them
    scalars = SummaryReader(str(tmp_path / "tb" / "simple_spread_v3")).scalars
    for kind in ("obs", "action"):
        logged = scalars[scalars.tag == f"noise/{kind}"]
        assert len(logged) >= 3
        for step, value in zip(logged.step, logged.value):
            assert value == pytest.approx(training_levels(step)[kind]), (kind, step)
    seen_obs = set(scalars[scalars.tag == "noise/obs"].value.round(6))
    raised = {round(e["levels"]["obs"], 6) for e in history if e["event"] == "raised"}
    assert raised and raised <= seen_obs  # every obs level a raise set was trained at
    assert max(seen_obs) <= 0.3 + 1e-9  # the limit holds
    assert {"curriculum/level/obs", "curriculum/success_rate", "curriculum/stage"} <= set(
        scalars.tag
    )


def test_interrupted_run_saves_and_resumes_with_the_same_state(tmp_path, capsys):
    logs = tmp_path / "logs"
    conf = write_conf(
        tmp_path, steps=1600, callback="[{test_curriculum_cli.InterruptAt: {timesteps: 700}}]"
    )
    args = [
        "train",
        "--env",
        "simple_spread_v3",
        "-conf",
        str(conf),
        "-f",
        str(logs),
        "--curriculum",
        "obs",
        "action",
        "--seed",
        "1",
        "--eval-freq",
        "-1",
        "--verbose",
        "0",
        "--trust-code",
        "test_curriculum_cli",  # the interrupting callback lives in this test module
    ]
    assert main(args) == 130  # Ctrl-C: the model is saved, the state is on disk
    run = logs / "ppo" / "simple_spread_v3_1"
    assert (run / "simple_spread_v3.zip").is_file()
    before = state_of(run)
    # resume without the interrupting callback
    conf.write_text(
        conf.read_text().replace("[{test_curriculum_cli.InterruptAt: {timesteps: 700}}]", "null")
    )
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--verbose", "0"]) == 0
    after = state_of(run)
    n_before = len(before["schedule"]["state"]["history"])
    assert (
        after["schedule"]["state"]["history"][:n_before] == before["schedule"]["state"]["history"]
    )
    assert after["num_timesteps"] > before["num_timesteps"]
    assert not (logs / "ppo" / "simple_spread_v3_2").exists()  # same folder, no new run
    from stable_baselines3 import PPO

    trained = PPO.load(run / "simple_spread_v3.zip").num_timesteps
    assert trained > 700
    assert trained >= 1600 or after["schedule"]["state"]["done"]  # budget spent, or curriculum over


def test_a_curriculum_block_alone_does_not_make_a_baseline_run_a_curriculum(tmp_path):
    """The zoo entries carry curriculum settings; only --curriculum turns the curriculum on."""
    logs = tmp_path / "logs"
    conf = write_conf(tmp_path, steps=300)
    assert (
        main(
            [
                "train",
                "--env",
                "cn",
                "-conf",
                str(conf),
                "-f",
                str(logs),
                "--noise",
                "obs=0.2",
                "--eval-freq",
                "-1",
                "--verbose",
                "0",
                "-tb",
                str(tmp_path / "tb"),
            ]
        )
        == 0
    )
    run = logs / "ppo" / "simple_spread_v3_1"
    assert not (run / "curriculum").exists()
    scalars = SummaryReader(str(tmp_path / "tb" / "simple_spread_v3")).scalars
    assert set(scalars[scalars.tag == "noise/obs"].value.round(6)) == {0.2}  # the fixed level held


@pytest.mark.parametrize("kind, message", [("state", "unknown curriculum kind 'state'")])
def test_unknown_curriculum_kind(tmp_path, capsys, kind, message):
    assert (
        main(
            [
                "train",
                "--env",
                "cn",
                "-conf",
                str(write_conf(tmp_path)),
                "-f",
                str(tmp_path),
                "--curriculum",
                kind,
            ]
        )
        == 2
    )
    assert message in capsys.readouterr().err


def test_masteries_are_videos_and_the_run_setup_is_in_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    conf = tmp_path / "cl.yml"
    conf.write_text(
        CONF.format(steps=800, callback="null").replace(
            "    patience: 2\n", "    patience: 2\n    video_steps: 4\n"
        )
    )
    args = ["train", "--env", "simple_spread_v3", "-conf", str(conf), "-f", str(tmp_path / "l")]
    args += ["-tb", str(tmp_path / "tb"), "--curriculum", "obs", "--seed", "0", "--verbose", "0"]
    assert main([*args, "--eval-freq", "-1"]) == 0
    state = state_of(tmp_path / "l" / "ppo" / "simple_spread_v3_1")
    masteries = [e for e in state["schedule"]["state"]["history"] if e["event"] in ("mastered",)]
    assert masteries  # the curriculum mastered something, so there is a video to see
    (run_dir,) = (tmp_path / "tb" / "simple_spread_v3").iterdir()
    events = EventAccumulator(str(run_dir), size_guidance={"images": 0, "tensors": 0}).Reload()
    videos = events.Images("curriculum/mastery_video")
    assert len(videos) == len(masteries)
    assert videos[0].encoded_image_string[:6] == b"GIF89a"  # 4 frames of the world
    assert videos[0].width <= 240 and videos[0].height <= 240
    tags = events.Tags()["tensors"]
    assert "run/config/text_summary" in tags
    text = events.Tensors("run/config/text_summary")[0].tensor_proto.string_val[0].decode()
    assert "n_steps: 25" in text and "video_steps: 4" in text


def test_the_linear_ramp_is_selected_from_the_entry_and_drives_the_training_env(tmp_path):
    """`algorithm: ramp` in the curriculum block (merged into the entry's lookahead block,
    whose lookahead-only keys it ignores): the training env's obs level rises linearly to
    the target over ramp_steps, evaluations never move it, and the state names the ramp."""
    logs = tmp_path / "logs"
    block = "curriculum:{'algorithm':'ramp','ramp_steps':800,'kinds':{'obs':{'target':0.4}}}"
    args = ["train", "--env", "cn", "-conf", str(write_conf(tmp_path, steps=1200)), "-f"]
    args += [str(logs), "-tb", str(tmp_path / "tb"), "--curriculum", "obs", "--seed", "0"]
    args += ["--eval-freq", "-1", "--verbose", "0", "--hyperparams", block]
    assert main(args) == 0
    run = logs / "ppo" / "simple_spread_v3_1"
    state = state_of(run)
    assert state["algorithm"] == "ramp"
    events = {e["event"] for e in state["schedule"]["state"]["history"]}
    assert events <= {"mastered", "not_mastered", "done"} and events
    scalars = SummaryReader(str(tmp_path / "tb" / "simple_spread_v3")).scalars
    logged = scalars[scalars.tag == "noise/obs"]
    assert len(logged) >= 5
    for step, value in zip(logged.step, logged.value):
        assert value == pytest.approx(0.4 * min(step, 800) / 800, abs=0.4 * 100 / 800), step
    assert 0.3 - 1e-6 <= logged.value.max() <= 0.4 + 1e-6  # rose; never past the target
    assert "done" in events  # the evaluation at 800 agent-steps, at the target, ends it


def test_a_ramp_kind_without_target_is_one_line_and_exit_2(tmp_path, capsys):
    block = "curriculum:{'algorithm':'ramp','ramp_steps':800}"
    args = ["train", "--env", "cn", "-conf", str(write_conf(tmp_path)), "-f", str(tmp_path)]
    assert main([*args, "--curriculum", "obs", "--hyperparams", block]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "curriculum.kinds.obs.target" in err, err


def test_confirm_z_reaches_the_schedule_and_needs_confirm_episodes(tmp_path, capsys):
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(write_conf(tmp_path, steps=400)), "-f", str(logs)]
    args += ["--curriculum", "obs", "--seed", "0", "--eval-freq", "-1", "--verbose", "0"]
    block = "curriculum:{'confirm_episodes':20,'confirm_z':1.0}"
    assert main([*args, "--hyperparams", block]) == 0
    state = state_of(logs / "ppo" / "simple_spread_v3_1")
    assert state["schedule"]["config"]["confirm_z"] == 1.0
    for event in state["schedule"]["state"]["history"]:  # a confirmation passes only when
        if event["event"] == "mastered" and event["levels"] != {"obs": 0.0}:
            n, p = 20, event["success"]  # its lower bound beats the threshold, 0.124
            assert (p + 1 / (2 * n) - (p * (1 - p) / n + 1 / (4 * n * n)) ** 0.5) / (
                1 + 1 / n
            ) > 0.124
    assert main([*args, "--hyperparams", "curriculum:{'confirm_z':1.0}"]) == 2
    assert "set `confirm_episodes` too" in capsys.readouterr().err


def test_a_ramp_is_continuous_unless_it_says_staircase():
    """The entry's lookahead `step` (0.1 here) does not leak into a ramp as its staircase."""
    from sb3_robust_cl.config.curriculum import curriculum_settings
    from sb3_robust_cl.config.zoo import build_config

    entry = {
        "curriculum": {"kinds": {"obs": {"step": 0.1, "limit": 0.3}}, "patience": 2},
        "env_kwargs": {"N": 1},
    }
    ramp = {"algorithm": "ramp", "ramp_steps": 100, "kinds": {"obs": {"target": 0.3}}}
    config = build_config("ppo", "cn", entry, hyperparams={"curriculum": ramp})
    block = curriculum_settings(config, ["obs"], None)
    assert block["kinds"] == {"obs": {"target": 0.3}} and "patience" not in block
    ramp["kinds"]["obs"]["staircase"] = 0.05
    config = build_config("ppo", "cn", entry, hyperparams={"curriculum": ramp})
    assert curriculum_settings(config, ["obs"], None)["kinds"] == {
        "obs": {"target": 0.3, "step": 0.05}
    }


def _stop_on_call(monkeypatch, owner, name, call):
    """Make ``owner.name`` raise KeyboardInterrupt (a Ctrl-C) on its ``call``-th call."""
    inner, calls = getattr(owner, name), []

    def stopping(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return inner(*args, **kwargs)

    monkeypatch.setattr(owner, name, stopping)


def _train(tmp_path, *extra):
    logs = tmp_path / "logs"
    args = ["train", "--env", "simple_spread_v3", "-conf", str(write_conf(tmp_path)), "-f"]
    return main([*args, str(logs), "--seed", "1", "--verbose", "0", *extra])


def test_a_stop_inside_a_curriculum_evaluation_saves_the_state_before_it_and_makes_it_again(
    tmp_path, monkeypatch
):
    from sb3_cl_callbacks import CurriculumCallback

    curriculum = ["--curriculum", "obs", "action", "--eval-freq", "-1"]
    # the third evaluation (600 agent-steps) stops after the schedule took its result, before
    # the state was saved: a half-made update
    _stop_on_call(monkeypatch, CurriculumCallback, "_record", 3)
    assert _train(tmp_path, *curriculum) == 130
    monkeypatch.undo()
    run = tmp_path / "logs" / "ppo" / "simple_spread_v3_1"
    stopped = state_of(run)
    assert stopped["n_evaluations"] == 2 and stopped["evaluated_timesteps"] == 400
    assert max(e["timesteps"] for e in stopped["schedule"]["state"]["history"]) == 400
    assert main(["train", "--resume", str(run), "--verbose", "0"]) == 0
    history = state_of(run)["schedule"]["state"]["history"]
    assert (
        history[: len(stopped["schedule"]["state"]["history"])]
        == (stopped["schedule"]["state"]["history"])
    )
    # the cut evaluation is made at the resumed run's first step (4 sub-envs), not skipped
    assert sorted({e["timesteps"] for e in history})[2] == 604


def test_a_stop_inside_an_evaluation_leaves_no_hole_in_the_evaluation_history(
    tmp_path, monkeypatch
):
    import csv

    import numpy as np

    from sb3_robust_cl.run import callbacks

    plain = ["--eval-freq", "200", "--eval-episodes", "4"]
    grid = list(range(200, 1601, 200))
    # a Ctrl-C inside the second evaluation, and one between its two files' writes
    for owner, name in ((callbacks, "evaluate_games"), (callbacks.GameEvalCallback, "_write_csv")):
        _stop_on_call(monkeypatch, owner, name, 2)
        assert _train(tmp_path, *plain) == 130
        monkeypatch.undo()
        run = sorted((tmp_path / "logs" / "ppo").iterdir())[-1]
        assert main(["train", "--resume", str(run), "--verbose", "0"]) == 0
        with (run / "evaluations.csv").open() as handle:
            rows = [int(r["timesteps"]) for r in csv.DictReader(handle)]
        assert rows == grid, name
        assert np.load(run / "evaluations.npz")["timesteps"].tolist() == grid, name
