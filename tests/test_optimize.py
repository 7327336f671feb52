"""`train -optimize`: an Optuna search that resumes from its storage and writes a zoo entry."""

import optuna
import pytest
import yaml

from sb3_robust_cl.cli import main
from sb3_robust_cl.config.zoo import load_config

BASE = ["train", "--env", "simple_spread_v3", "-optimize", "-n", "1024"]
BASE += ["--env-kwargs", "N:1", "max_cycles:10", "success_rule:any", "--eval-episodes", "10"]
BASE += ["--n-startup-trials", "1", "--n-evaluations", "2", "--verbose", "0"]


def test_two_trials_then_a_third_resumed_from_the_storage(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    args = [*BASE, "--storage", storage, "--study-name", "s", "-f", str(tmp_path)]
    assert main([*args, "--n-trials", "2"]) == 0
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 2
    assert main([*args, "--n-trials", "1"]) == 0
    trials = optuna.load_study(study_name="s", storage=storage).trials
    assert [t.number for t in trials] == [0, 1, 2]  # the first two kept, one more run
    best = tmp_path / "optimize" / "s" / "best.yml"
    config = load_config("ppo", "simple_spread_v3", best)  # a ready zoo entry
    rollout = config.n_envs * 1 * config.algo_kwargs["n_steps"]
    assert rollout % config.algo_kwargs["batch_size"] == 0
    assert config.env_kwargs["N"] == 1
    assert "success" in best.read_text().splitlines()[0]
    # best.yml holds the best trial: its number in the header, its sampled values in the entry
    study = optuna.load_study(study_name="s", storage=storage)
    winner = study.best_trial
    assert f"trial {winner.number}," in best.read_text().splitlines()[0]
    assert f"success {winner.user_attrs['success']:.3f}" in best.read_text().splitlines()[0]
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert winner.value == max(t.value for t in complete)  # pruned trials are not candidates
    written = yaml.safe_load(best.read_text())["simple_spread_v3"]
    for key in ("n_envs", "n_steps", "n_epochs", "gamma", "gae_lambda", "clip_range"):
        assert written[key] == winner.params[key], key


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--n-trials", "0"], "--n-trials"),
        (["--sampler", "grid"], "--sampler"),
        (["--storage", "sqlite:////nonexistent/dir/x.db"], "no folder"),
    ],
)
def test_bad_search_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    assert main([*BASE, "-f", str(tmp_path), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_resumed_study_draws_new_values_and_writes_rl_zoos_report(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    args = [*BASE, "--storage", storage, "--study-name", "r", "-f", str(tmp_path)]
    args += ["--sampler", "random", "--pruner", "none", "--seed", "3"]
    assert main([*args, "--n-trials", "1"]) == 0
    assert main([*args, "--n-trials", "1"]) == 0  # the same seed, resumed
    first, second = optuna.load_study(study_name="r", storage=storage).trials
    assert first.params != second.params
    out = tmp_path / "optimize" / "r"
    rows = (out / "trials.csv").read_text().splitlines()
    assert len(rows) == 3 and "success" in rows[0] and "params_n_envs" in rows[0]
    for name in ("optimization_history.png", "param_importances.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    from stable_baselines3 import PPO

    for trial in (first, second):
        assert PPO.load(out / "trials" / f"trial_{trial.number}.zip").num_timesteps >= 1024
    # best.yml trains what the entry trains: its budget and its curriculum block, not -n's
    written = yaml.safe_load((out / "best.yml").read_text())["simple_spread_v3"]
    shipped = load_config("ppo", "simple_spread_v3")
    assert written["n_timesteps"] == shipped.n_timesteps
    assert written["curriculum"] == shipped.raw["curriculum"]
