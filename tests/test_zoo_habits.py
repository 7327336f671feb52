"""rl-zoo's habits, as our CLI spells them (issue 24): ``train --save-freq`` keeps numbered
checkpoints, ``enjoy --load-best / --load-checkpoint / --load-last-checkpoint /
--stochastic``, ``train -i/--trained-agent``, ``train --eval-env-kwargs``."""

import json

import numpy as np
import pytest
from conftest import write_tiny_zoo

from sb3_cl_callbacks.persist import load_weights, read_vecnormalize
from sb3_robust_cl.cli import main
from sb3_robust_cl.run.models import saved_timesteps
from sb3_robust_cl.run.playback import load_policy, play

ENV = "simple_spread_v3"
#: the tiny entry steps 2 copies x 3 agents x n_steps 16 = 96 agent-steps per rollout
ROLLOUT = 96


def train(logs, conf, *extra):
    args = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "--seed", "0"]
    return main([*args, "--verbose", "0", "--save-minutes", "0", *extra])


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory):
    """A normalised run of 4 rollouts with ``--save-freq 100`` and evaluations every 2."""
    folder = tmp_path_factory.mktemp("habits")
    conf = write_tiny_zoo(folder / "conf.yml", extra="normalize: true", steps=4 * ROLLOUT)
    args = ["--save-freq", "100", "--eval-freq", str(2 * ROLLOUT), "--eval-episodes", "2"]
    args += ["--monitor-csv"]
    assert train(folder / "logs", conf, *args) == 0
    return folder / "logs" / "ppo" / f"{ENV}_1"


def numbered(run):
    return sorted(int(p.name.split("_")[2]) for p in run.glob("rl_model_*_steps.zip"))


def test_save_freq_keeps_numbered_checkpoints_with_their_statistics(checkpointed):
    # 100, 200 and 300 are crossed after the 2nd, 3rd and 4th rollouts (the last at the end)
    assert numbered(checkpointed) == [2 * ROLLOUT, 3 * ROLLOUT, 4 * ROLLOUT]
    for steps in numbered(checkpointed):
        zip_path = checkpointed / f"rl_model_{steps}_steps.zip"
        assert saved_timesteps(zip_path) == steps  # the name counts what the model learnt
        stats = checkpointed / f"rl_model_{steps}_steps_vecnormalize.npz"
        assert read_vecnormalize(stats)[2] == steps  # its own statistics, no pickle
    assert (checkpointed / f"{ENV}.zip").is_file()
    assert not list(checkpointed.glob(".*.tmp*"))  # written atomically


def test_no_numbered_checkpoints_without_save_freq(run_folder):
    assert numbered(run_folder) == []


def test_a_resumed_run_keeps_the_checkpoint_grid(tmp_path):
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=2 * ROLLOUT)
    assert train(tmp_path / "logs", conf, "--save-freq", "100", "--eval-freq", "-1") == 0
    run = tmp_path / "logs" / "ppo" / f"{ENV}_1"
    assert numbered(run) == [2 * ROLLOUT]
    extend = ["train", "--resume", str(run), "-n", str(4 * ROLLOUT), "--verbose", "0"]
    assert main([*extend, "--save-freq", "100"]) == 0
    assert numbered(run) == [2 * ROLLOUT, 3 * ROLLOUT, 4 * ROLLOUT]


def episode_names(out):
    return {line.split(" episode ")[0] for line in out.splitlines() if " episode " in line}


@pytest.mark.parametrize(
    "flags, name",
    [
        ([], f"{ENV}_1/{ENV}"),
        (["--load-best"], f"{ENV}_1/best_model"),
        (["--load-checkpoint", str(3 * ROLLOUT)], f"{ENV}_1/rl_model_{3 * ROLLOUT}_steps"),
        (["--load-last-checkpoint"], f"{ENV}_1/rl_model_{4 * ROLLOUT}_steps"),
    ],
)
def test_enjoy_plays_the_model_rl_zoo_would_load(checkpointed, capsys, flags, name):
    assert main(["enjoy", str(checkpointed), "--n-episodes", "1", *flags]) == 0
    assert episode_names(capsys.readouterr().out) == {name}


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--load-checkpoint", "100"], f"{2 * ROLLOUT}, {3 * ROLLOUT}, {4 * ROLLOUT}"),
        (["--load-checkpoint", "x"], "must be a positive integer"),
        (["--load-best", "--load-last-checkpoint"], "not allowed with"),
        (["--deterministic", "--stochastic"], "not allowed with"),
    ],
)
def test_enjoy_bad_model_choice_is_one_line_and_exit_2(checkpointed, capsys, flags, message):
    assert main(["enjoy", str(checkpointed), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_enjoy_choices_name_what_is_missing(checkpointed, run_folder, capsys):
    cases = [
        ([str(run_folder), "--load-best"], "no best_model.zip"),
        ([str(run_folder), "--load-checkpoint", "96"], "no numbered checkpoints"),
        ([str(run_folder), "--load-last-checkpoint"], "--save-freq N"),
        ([str(checkpointed / f"{ENV}.zip"), "--load-best"], "picks a model of a run folder"),
    ]
    for argv, message in cases:
        assert main(["enjoy", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)


def test_enjoy_stochastic_samples_actions(checkpointed, monkeypatch, capsys):
    from stable_baselines3.common.base_class import BaseAlgorithm

    seen = []
    predict = BaseAlgorithm.predict

    def spy(self, obs, state=None, episode_start=None, deterministic=False):
        seen.append(deterministic)
        return predict(self, obs, state, episode_start, deterministic)

    monkeypatch.setattr(BaseAlgorithm, "predict", spy)
    assert main(["enjoy", str(checkpointed), "--n-episodes", "1", "--stochastic"]) == 0
    assert seen and not any(seen)
    seen.clear()
    assert main(["enjoy", str(checkpointed), "--n-episodes", "1"]) == 0
    assert seen and all(seen)
    # and it shows: the same seed plays another episode when actions are sampled
    monkeypatch.setattr(BaseAlgorithm, "predict", predict)
    policy = load_policy(checkpointed)
    fixed = [play(policy, {}, 1, seed=4)[0] for _ in range(2)]
    sampled = play(policy, {}, 1, seed=4, deterministic=False)[0]

    def track(episode):
        return np.stack([s.agent_pos for s in episode.states])

    assert np.array_equal(track(fixed[0]), track(fixed[1]))
    assert not np.array_equal(track(fixed[0]), track(sampled))


def test_trained_agent_starts_from_the_models_weights_and_statistics(checkpointed, tmp_path):
    source = checkpointed / f"{ENV}.zip"
    conf = write_tiny_zoo(tmp_path / "conf.yml", extra="normalize: true", steps=ROLLOUT)
    # a learning rate of ~0: what a run saves is what it started from
    tiny_lr = ["-params", "learning_rate:1e-10"]
    assert train(tmp_path / "logs", conf, "-i", str(source), *tiny_lr) == 0
    assert train(tmp_path / "logs", conf, *tiny_lr) == 0  # the same without -i
    run, fresh = (tmp_path / "logs" / "ppo" / f"{ENV}_{n}" for n in (1, 2))
    before = load_weights(source)["policy"]
    after = load_weights(run / f"{ENV}.zip")["policy"]
    control = load_weights(fresh / f"{ENV}.zip")["policy"]
    assert before.keys() == after.keys()

    def close(a, b):
        return all(np.allclose(a[k].numpy(), b[k].numpy(), atol=1e-6) for k in a)

    assert close(before, after) and not close(before, control)
    assert saved_timesteps(run / f"{ENV}.zip") == ROLLOUT  # a new run: its own step count
    source_rms = read_vecnormalize(checkpointed / ENV / "vecnormalize.npz")[0]
    new_rms = read_vecnormalize(run / ENV / "vecnormalize.npz")[0]
    assert new_rms.count >= source_rms.count + ROLLOUT  # the statistics continued
    assert str(source) in (run / ENV / "args.yml").read_text()
    # the run resumes from its own model (the recorded -i is not applied again)
    assert main(["train", "--resume", str(run), "-n", str(2 * ROLLOUT), "--verbose", "0"]) == 0
    assert saved_timesteps(run / f"{ENV}.zip") == 2 * ROLLOUT


def test_trained_agent_bad_input_is_one_line_and_exit_2(checkpointed, tmp_path, capsys):
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=ROLLOUT)
    wider = tmp_path / "wide.yml"
    wider.write_text(conf.read_text().replace("net_arch=[8]", "net_arch=[16]"))
    source = str(checkpointed / f"{ENV}.zip")
    cases = [
        ([str(conf), "-i", str(tmp_path / "none.zip")], "not found"),
        ([str(conf), "-i", str(conf)], "is not a .zip"),
        ([str(wider), "-i", source], "does not fit"),
        ([str(conf), "-i", source, "--resume", str(checkpointed)], "drop one"),
        ([str(conf), "-i", source, "-optimize"], "-optimize"),
    ]
    for argv, message in cases:
        assert train(tmp_path / "logs", *argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)
    assert not (tmp_path / "logs" / "ppo").exists()  # refused before a run folder was made


def test_eval_env_kwargs_reach_the_evaluation_env_only(tmp_path):
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=2 * ROLLOUT)
    evals = ["--eval-freq", str(ROLLOUT), "--eval-episodes", "3"]
    assert train(tmp_path / "logs", conf, *evals, "--eval-env-kwargs", "max_cycles:4") == 0
    run = tmp_path / "logs" / "ppo" / f"{ENV}_1"
    with np.load(run / "evaluations.npz") as data:
        assert data["ep_lengths"].size and np.all(data["ep_lengths"] == 4)
    assert "max_cycles: 10" in (run / ENV / "config.yml").read_text()  # training's own


def test_eval_env_kwargs_that_change_the_spaces_are_refused(tmp_path, capsys):
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=ROLLOUT)
    assert train(tmp_path / "logs", conf, "--eval-env-kwargs", "N:2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--eval-env-kwargs" in err[0] and "space" in err[0], err
    assert train(tmp_path / "logs", conf, "--eval-env-kwargs", "max_cycles") == 2
    assert "key:value" in capsys.readouterr().err
    assert train(tmp_path / "logs", conf, "--eval-env-kwargs", "max_cyclez:4") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--eval-env-kwargs: unknown env_kwargs key 'max_cyclez'" in err[0]
    assert not (tmp_path / "logs" / "ppo").exists()


def monitor_rows(run):
    import csv

    lines = (run / "monitor.csv").read_text().splitlines()
    assert lines[0].startswith("#{") and '"t_start"' in lines[0]
    return list(csv.DictReader(lines[1:]))


def test_monitor_csv_is_what_sb3s_load_results_and_rl_zoos_plot_train_read(
    checkpointed, monkeypatch
):
    import importlib
    import sys
    import types

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stable_baselines3.common.monitor import load_results

    frame = load_results(str(checkpointed))
    # 6 agents x 64 steps of 10-step episodes: 6 whole episodes each, 60 agent-steps each
    assert len(frame) == 36 and set(frame["l"]) == {10}
    assert {"r", "l", "t", "is_success", "timesteps"} <= set(frame.columns)
    assert set(frame["is_success"]) <= {0.0, 1.0}
    assert frame["timesteps"].is_monotonic_increasing and frame["timesteps"].max() <= 4 * ROLLOUT
    # rl-zoo's plot_train (seaborn only styles it) draws one curve for the run
    monkeypatch.setitem(sys.modules, "seaborn", types.SimpleNamespace(set=lambda: None))
    plot_train = importlib.import_module("rl_zoo3.plots.plot_train")
    folder = checkpointed.parent.parent
    argv = ["plot_train", "-a", "ppo", "-e", ENV, "-f", str(folder), "-w", "5"]
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.setattr(plt, "show", lambda: None)
    plot_train.plot_train()
    lines = plt.gca().get_lines()
    plt.close("all")
    assert [line.get_label() for line in lines] == [f"{ENV}_1"]
    assert lines[0].get_xdata()[-1] == frame["l"].sum()


def test_a_resume_continues_monitor_csv_without_rows_past_its_model(tmp_path):
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=2 * ROLLOUT)
    assert train(tmp_path / "logs", conf, "--eval-freq", "-1", "--monitor-csv") == 0
    run = tmp_path / "logs" / "ppo" / f"{ENV}_1"
    first = monitor_rows(run)
    assert len(first) == 18  # 6 agents x 3 whole episodes in 32 steps
    # rows a killed run wrote after its last save (the resumed run plays those steps again),
    # the last one cut short by the kill
    with (run / "monitor.csv").open("a") as handle:
        handle.write(f"-1.0,10,99.0,0.0,{2 * ROLLOUT + 1}\n-1.0,10,99")
    assert main(["train", "--resume", str(run), "-n", str(4 * ROLLOUT), "--verbose", "0"]) == 0
    rows = monitor_rows(run)
    assert rows[:18] == first and len(rows) == 36
    steps = [int(row["timesteps"]) for row in rows]
    assert steps == sorted(steps) and max(steps) <= 4 * ROLLOUT
    assert not any(row["r"] == "-1.0" for row in rows)


def test_monitor_csv_by_default_as_rl_zoo_and_not_with_no_monitor_csv(run_folder, tmp_path):
    assert len(monitor_rows(run_folder)) > 0  # the plain CLI run wrote it
    conf = write_tiny_zoo(tmp_path / "conf.yml", steps=ROLLOUT)
    assert train(tmp_path / "off", conf, "--eval-freq", "-1", "--no-monitor-csv") == 0
    run = tmp_path / "off" / "ppo" / f"{ENV}_1"
    assert (run / f"{ENV}.zip").is_file() and not (run / "monitor.csv").exists()


def test_evaluate_picks_the_best_model_or_a_checkpoint_as_enjoy_does(checkpointed, capsys):
    run = checkpointed
    args = ["evaluate", str(run), "--n-episodes", "2", "--n-envs", "2", "--verbose", "0"]
    assert main([*args, "--load-best"]) == 0
    assert json.loads((run / "evaluation_best_model.json").read_text())["rows"]
    assert main([*args, "--load-checkpoint", str(3 * ROLLOUT)]) == 0
    assert (run / f"evaluation_rl_model_{3 * ROLLOUT}_steps.json").is_file()
    assert main([*args, "--load-last-checkpoint"]) == 0
    assert (run / f"evaluation_rl_model_{4 * ROLLOUT}_steps.json").is_file()
    assert not (run / "evaluation.json").exists()  # the run's own model was not evaluated
    capsys.readouterr()
    assert main([*args, "--load-checkpoint", "7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--load-checkpoint 7: no rl_model_7_steps.zip" in err[0]
    assert f"{2 * ROLLOUT}, {3 * ROLLOUT}, {4 * ROLLOUT}" in err[0]
