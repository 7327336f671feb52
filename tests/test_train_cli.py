import json

import numpy as np
import pytest
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.vec_env import unwrap_vec_normalize
from tbparse import SummaryReader

import sb3_robust_cl.run.evaluation as evaluate_run
import sb3_robust_cl.run.saved as saved_run
from sb3_cl_callbacks.persist import read_vecnormalize
from sb3_robust_cl import find_noise_wrappers
from sb3_robust_cl.cli import main
from sb3_robust_cl.config.zoo import load_config
from sb3_robust_cl.envs.games.scripted import spread_assignment_actions
from sb3_robust_cl.noise.registry import NOISE_KINDS
from sb3_robust_cl.run.envs import build_env

TINY = """
{game}:
  n_envs: 2
  n_timesteps: 256
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[8], activation_fn=nn.Tanh)"
  n_steps: 16
  batch_size: 32
  n_epochs: 1
  learning_rate: lin_3e-4
  clip_range: lin_0.2
  env_kwargs: {{max_cycles: 10}}
  noise: {{obs: 0.1, action: 0.1, reward: 1.0}}
"""


@pytest.fixture
def tiny_conf(tmp_path):
    def write(game="simple_spread_v3", text=TINY):
        path = tmp_path / f"conf_{game}.yml"
        path.write_text(text.format(game=game))
        return path

    return write


def run_dir_of(log_folder, algo, game, n=1):
    return log_folder / algo / f"{game}_{n}"


@pytest.mark.parametrize("game", ["simple_spread_v3", "simple_push_v3", "simple_adversary_v3"])
def test_train_writes_rl_zoo_layout_and_tensorboard_tags(tmp_path, tiny_conf, game):
    logs = tmp_path / "logs"
    code = main(
        [
            "train",
            "--env",
            game,
            "-conf",
            str(tiny_conf(game)),
            "-f",
            str(logs),
            "-tb",
            str(tmp_path / "tb"),
            "--eval-freq",
            "128",
            "--eval-episodes",
            "2",
            "--seed",
            "0",
            "--verbose",
            "0",
        ]
    )
    assert code == 0
    run = run_dir_of(logs, "ppo", game)
    for name in [
        f"{game}.zip",
        "best_model.zip",
        "evaluations.npz",
        "evaluations.csv",
        "command.txt",
        f"{game}/config.yml",
        f"{game}/args.yml",
    ]:
        assert (run / name).is_file(), name
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["successes"].shape[1] == 2  # whole game episodes
    tags = set(SummaryReader(str(tmp_path / "tb" / game)).scalars.tag)
    for tag in [
        "rollout/ep_rew_mean",
        "train/learning_rate",
        "eval/success_rate",
        "eval/mean_reward",
        "noise/obs",
        "noise/action",
        "noise/reward",
        "rollout/true_return_mean",
    ]:
        assert tag in tags, tag
    scalars = SummaryReader(str(tmp_path / "tb" / game)).scalars
    assert scalars[scalars.tag == "noise/reward"].value.iloc[-1] == pytest.approx(1.0)


def test_second_run_gets_the_next_id(tmp_path, tiny_conf):
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(tiny_conf()), "-f", str(logs)]
    args += ["--eval-freq", "-1", "--verbose", "0", "-n", "96"]
    assert main(args) == 0 and main(args) == 0
    assert sorted(p.name for p in (logs / "ppo").iterdir()) == [
        "simple_spread_v3_1",
        "simple_spread_v3_2",
    ]


NORMALIZE_CONF = """
simple_spread_v3:
  n_envs: 4
  n_timesteps: 1600
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 25
  batch_size: 50
  n_epochs: 1
  normalize: true
  env_kwargs: {N: 1, max_cycles: 10, success_rule: any}
  curriculum:
    kinds: {obs: {step: 0.1, limit: 0.3}}
    threshold: 0.05
    eval_freq: 200
    n_eval_episodes: 20
    probe_episodes: 20
    patience: 2
"""


def statistics_of(path):
    """Observation means of saved VecNormalize statistics (plain arrays, no pickle)."""
    return read_vecnormalize(path)[0].mean


def record_evaluated_envs(monkeypatch):
    """The envs ``evaluate`` runs on: each one's noise levels and observation statistics."""
    seen, evaluate_games = [], evaluate_run.evaluate_games

    def record(model, venv, n_episodes, **kwargs):
        norm = unwrap_vec_normalize(venv)
        seen.append(
            {
                "levels": {w.noise_kind: w.std for w in find_noise_wrappers(venv)},
                "obs_mean": None if norm is None else norm.obs_rms.mean.copy(),
                "training": None if norm is None else norm.training,
            }
        )
        return evaluate_games(model, venv, n_episodes, **kwargs)

    monkeypatch.setattr(evaluate_run, "evaluate_games", record)
    return seen


@pytest.mark.parametrize("curriculum", [False, True])
def test_normalize_with_evaluations_then_evaluate_uses_the_models_own_statistics(
    tmp_path, monkeypatch, curriculum
):
    """Statistics are saved beside every model (final, best, curriculum checkpoints) and
    `evaluate` loads the ones that go with the model it evaluates."""
    conf = tmp_path / "norm.yml"
    conf.write_text(NORMALIZE_CONF)
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "--seed", "0"]
    args += ["--eval-freq", "200", "--eval-episodes", "4", "--verbose", "0"]  # the block's cadence
    assert main(args + (["--curriculum", "obs"] if curriculum else [])) == 0
    run = run_dir_of(logs, "ppo", "simple_spread_v3")
    final = run / "simple_spread_v3" / "vecnormalize.npz"
    assert np.load(run / "evaluations.npz")["timesteps"].size >= 2  # evaluations ran
    models = {run / "simple_spread_v3.zip": final}
    if curriculum:
        assert not (run / "best_model.zip").exists()  # successes at other levels do not compare
        first = sorted((run / "curriculum").glob("mastered_obs-*.zip"))[0]  # level 0
        models[first] = run / "curriculum" / f"{first.stem}_vecnormalize.npz"
        models[run / "curriculum" / "latest_model.zip"] = (
            run / "curriculum" / "latest_model_vecnormalize.npz"
        )
    else:
        models[run / "best_model.zip"] = run / "best_model_vecnormalize.npz"
    assert not list(run.rglob("*.pkl"))  # nothing of a run is a pickle
    means = [statistics_of(stats) for stats in models.values()]
    assert not np.allclose(means[0], means[1])  # the checks below can tell them apart
    seen = record_evaluated_envs(monkeypatch)
    for model, stats in models.items():
        assert main(["evaluate", str(model), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 0
        assert seen[-1]["obs_mean"] == pytest.approx(statistics_of(stats)), model.name
        assert seen[-1]["training"] is False


def test_evaluate_table_csv_json_and_whole_episodes(tmp_path, tiny_conf, capsys):
    logs = tmp_path / "logs"
    assert (
        main(
            [
                "train",
                "--env",
                "simple_spread_v3",
                "-conf",
                str(tiny_conf()),
                "-f",
                str(logs),
                "--eval-freq",
                "-1",
                "--verbose",
                "0",
            ]
        )
        == 0
    )
    run = run_dir_of(logs, "ppo", "simple_spread_v3")
    capsys.readouterr()
    code = main(
        [
            "evaluate",
            str(run),
            "--n-episodes",
            "7",
            "--noise",
            "obs=0,0.5",
            "action=0.2",
            "--n-envs",
            "3",
            "--stochastic",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    for column in ["noise_obs", "noise_action", "success", "true return", "episodes"]:
        assert column in out
    rows = json.loads((run / "evaluation.json").read_text())["rows"]
    assert [(r["noise_obs"], r["noise_action"]) for r in rows] == [(0.0, 0.2), (0.5, 0.2)]
    assert [r["episodes"] for r in rows] == [7, 7]
    assert (run / "evaluation.csv").read_text().startswith("noise_obs,noise_action,success_mean")
    # a .zip inside its run folder works too
    assert (
        main(
            [
                "evaluate",
                str(run / "simple_spread_v3.zip"),
                "--n-episodes",
                "2",
                "-o",
                str(tmp_path / "e"),
            ]
        )
        == 0
    )
    meta = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    # what says which episodes were evaluated: the seed and the copies stepped at once
    assert meta["seed"] == 0 and meta["n_envs"] == 2 and meta["n_episodes"] == 2
    assert meta["versions"]["mpe2"] and meta["versions"]["stable-baselines3"]


class ScriptedModel:
    """Stands in for a loaded model: the scripted assignment policy, which reads the true
    world of the env being evaluated (the latest one ``build_env`` made)."""

    venv = None

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return spread_assignment_actions(self.venv), state


def test_evaluate_applies_every_noise_level_and_counts_a_succeeding_policy(
    tmp_path, tiny_conf, monkeypatch
):
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(tiny_conf()), "-f", str(logs), "-n", "64"]
    assert main(args + ["--eval-freq", "-1", "--verbose", "0"]) == 0
    run = run_dir_of(logs, "ppo", "simple_spread_v3")
    scripted, build_env = ScriptedModel(), saved_run.build_env

    def build(*args, **kwargs):
        scripted.venv = build_env(*args, **kwargs)
        return scripted.venv

    monkeypatch.setattr(saved_run, "build_env", build)
    monkeypatch.setattr(PPO, "load", lambda *args, **kwargs: scripted)
    seen = record_evaluated_envs(monkeypatch)
    noise = ["--noise", "obs=0,0.5", "action=0,3"]
    longer = ["--env-kwargs", "max_cycles:50"]  # time to hold the landmarks for 10 steps
    code = main(["evaluate", str(run), "--n-episodes", "7", "--n-envs", "3", *noise, *longer])
    assert code == 0
    # every row was evaluated at its own levels; reward noise stays at 0
    grid = [(0.0, 0.0), (0.0, 3.0), (0.5, 0.0), (0.5, 3.0)]
    at_zero = dict.fromkeys(NOISE_KINDS, 0.0)  # every kind of the registry has a wrapper
    assert [s["levels"] for s in seen] == [{**at_zero, "obs": o, "action": a} for o, a in grid]
    rows = json.loads((run / "evaluation.json").read_text())["rows"]
    assert [(r["noise_obs"], r["noise_action"]) for r in rows] == grid
    success = {(r["noise_obs"], r["noise_action"]): r["success_mean"] * 7 for r in rows}
    assert all(count == pytest.approx(round(count)) for count in success.values())  # whole episodes
    # the scripted policy reads the true world: observation noise does not touch it, a large
    # action noise throws it off the landmarks
    assert success[(0.0, 0.0)] == success[(0.5, 0.0)] == 7
    assert success[(0.0, 3.0)] <= 1 and success[(0.5, 3.0)] <= 1


def test_zoo_entry_means_what_rl_zoo_means(tmp_path, tiny_conf):
    rl_utils = pytest.importorskip("rl_zoo3.utils")
    config = load_config("ppo", "simple_spread_v3", tiny_conf())
    import torch.nn as nn

    assert config.algo_kwargs["policy_kwargs"] == {"net_arch": [8], "activation_fn": nn.Tanh}
    for key, initial in [("learning_rate", 3e-4), ("clip_range", 0.2)]:
        ours, theirs = config.algo_kwargs[key], rl_utils.linear_schedule(initial)
        for progress in (1.0, 0.5, 0.1, 0.0):
            assert ours(progress) == pytest.approx(theirs(progress))
    assert config.n_envs == 2 and config.n_timesteps == 256 and config.noise["reward"] == 1.0


def test_noise_truncate_and_agents_from_yaml_reach_every_wrapper(tmp_path):
    path = tmp_path / "noise.yml"
    path.write_text(
        "simple_push_v3:\n  noise: {obs: 0.4, action: 0.4, reward: 1.0, truncate: 0.5, "
        "agents: adversary}\n"
    )
    config = load_config("ppo", "simple_push_v3", path)
    assert (config.truncate, config.noise_agents) == (0.5, "adversary")
    venv = build_env(config, seed=0)
    wrappers = find_noise_wrappers(venv)
    assert sorted(w.noise_kind for w in wrappers) == sorted(NOISE_KINDS)
    for wrapper in wrappers:
        assert wrapper.truncate == 0.5
        assert {n for n, m in zip(venv.agent_names, wrapper.agent_mask) if m} == {"adversary_0"}
    # the observation noise is bounded by 0.5 sigma: 0.2 here (2 sigma would be 0.8)
    noisy, clean = (
        build_env(config, seed=0, noise={"obs": 0.4}),
        build_env(config, seed=0, noise={}),
    )
    draws = [noisy.reset() - clean.reset()]
    for _ in range(30):
        actions = np.zeros(noisy.num_envs, dtype=int)
        draws.append(noisy.step(actions)[0] - clean.step(actions)[0])
    draws = np.array(draws)
    assert 0.19 < np.abs(draws).max() <= 0.2 + 1e-6
    assert not draws[:, 1::2].any()  # the good agents are not perturbed


@pytest.mark.parametrize("game", ["simple_spread_v3", "simple_push_v3", "simple_adversary_v3"])
def test_shipped_a2c_entries_train(tmp_path, game):
    """zoo_configs/a2c.yml: every entry is valid for A2C and trains (here on a tiny budget)."""
    config = load_config("a2c", game)
    assert config.algo_class is A2C and config.algo_kwargs["n_steps"] == 8
    assert set(config.curriculum["kinds"]) == {"obs", "action", "reward"}
    logs = tmp_path / "logs"
    small = ["n_envs:1", "policy_kwargs:dict(net_arch=[8])"]
    code = main(
        ["train", "--algo", "a2c", "--env", game, "-f", str(logs), "-n", "64", "--seed", "0"]
        + ["--hyperparams", *small, "--eval-freq", "32", "--eval-episodes", "1", "--verbose", "0"]
    )
    assert code == 0
    run = run_dir_of(logs, "a2c", game)
    assert A2C.load(run / f"{game}.zip").num_timesteps >= 64
    assert np.load(run / "evaluations.npz")["timesteps"].size >= 1


def test_rl_zoo_vec_env_wrapper_and_callback_format(tmp_path):
    text = """
simple_spread_v3:
  n_timesteps: 64
  n_envs: 1
  n_steps: 16
  batch_size: 16
  policy_kwargs: "dict(net_arch=[4])"
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  gamma: 0.9
  vec_env_wrapper:
    - stable_baselines3.common.vec_env.VecFrameStack: {n_stack: 2}
  callback:
    - stable_baselines3.common.callbacks.CheckpointCallback: {save_freq: 1000, save_path: /tmp/x}
"""
    path = tmp_path / "z.yml"
    path.write_text(text)
    config = load_config("ppo", "simple_spread_v3", path)
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.vec_env import VecFrameStack

    assert config.vec_env_wrappers == [(VecFrameStack, {"n_stack": 2})]
    assert config.callbacks == [(CheckpointCallback, {"save_freq": 1000, "save_path": "/tmp/x"})]
    assert config.normalize and config.normalize_kwargs == {
        "norm_obs": True,
        "norm_reward": False,
        "gamma": 0.9,
    }


BAD_CONF = {
    "unknown key": ("simple_spread_v3:\n  n_stepz: 8\n", "did you mean 'n_steps'"),
    "malformed yaml": ("simple_spread_v3: [1, 2\n", "not valid YAML"),
    "eval in policy_kwargs": (
        "simple_spread_v3:\n  policy_kwargs: \"__import__('os')\"\n",
        "unsupported expression",
    ),
    "bad schedule": ("simple_spread_v3:\n  learning_rate: cos_1e-3\n", "lin_<initial value>"),
    "unknown env kwarg": (
        "simple_spread_v3:\n  env_kwargs: {max_cycle: 5}\n",
        "did you mean 'max_cycles'",
    ),
    "zero truncate": ("simple_spread_v3:\n  noise: {truncate: 0}\n", "`truncate` must be"),
}


@pytest.mark.parametrize("case", list(BAD_CONF))
def test_bad_config_files_exit_2_with_one_line(tmp_path, capsys, case):
    text, message = BAD_CONF[case]
    path = tmp_path / "bad.yml"
    path.write_text(text)
    assert (
        main(["train", "--env", "simple_spread_v3", "-conf", str(path), "-f", str(tmp_path)]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "ppo").exists()  # refused before a run folder was made


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--env", "simple_spred_v3"], "did you mean 'simple_spread_v3'"),
        (["train", "--env", "cn", "--algo", "ppp"], "invalid choice: 'ppp'"),
        (["train", "--env", "cn", "--noise", "obs=-0.5"], "obs=-0.5"),
        (["train", "--env", "cn", "--noise", "obs"], "kind=level"),
        (["train", "--env", "cn", "--noise", "state=1"], "unknown noise kind 'state'"),
        (["train", "--env", "cn", "-conf", "/nonexistent.yml"], "not found"),
        (["train", "--env", "cn", "--hyperparams", "gamma"], "key:value"),
        (["evaluate", "/nonexistent"], "not found"),
        (["evaluate", "x.zip", "--noise", "reward=1"], "never applied at evaluation"),
        (["train"], "--env is required"),
    ],
)
def test_bad_cli_input_exits_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message in err


def test_console_script_is_installed():
    import subprocess

    result = subprocess.run(
        ["sb3-robust-cl", "train", "--env", "nope"], capture_output=True, text=True
    )
    assert result.returncode == 2 and "unknown game 'nope'" in result.stderr


def test_saved_config_records_cli_env_kwargs(tmp_path, tiny_conf):
    logs = tmp_path / "logs"
    assert (
        main(
            [
                "train",
                "--env",
                "cn",
                "-conf",
                str(tiny_conf()),
                "-f",
                str(logs),
                "--eval-freq",
                "-1",
                "--verbose",
                "0",
                "--env-kwargs",
                "N:2",
                "agent_ids:True",
            ]
        )
        == 0
    )
    run = run_dir_of(logs, "ppo", "simple_spread_v3")
    import yaml

    saved = yaml.safe_load((run / "simple_spread_v3" / "config.yml").read_text())
    assert saved["env_kwargs"] == {"max_cycles": 10, "N": 2, "agent_ids": True}
    assert main(["evaluate", str(run), "--n-episodes", "2"]) == 0  # rebuilt with N=2


def test_a_torch_class_from_hyperparams_is_saved_so_the_run_evaluates(tmp_path, tiny_conf):
    """``--hyperparams 'policy_kwargs:dict(activation_fn=nn.ReLU)'`` parses to a class, which
    config.yml keeps as rl-zoo's text; evaluate rebuilds the same network from it."""
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(tiny_conf()), "-f", str(logs)]
    kwargs = "policy_kwargs:dict(activation_fn=nn.ReLU, net_arch=[8], optimizer_class=th.optim.SGD)"
    assert main([*args, "--eval-freq", "-1", "--verbose", "0", "--hyperparams", kwargs]) == 0
    run = run_dir_of(logs, "ppo", "simple_spread_v3")
    import yaml

    saved = yaml.safe_load((run / "simple_spread_v3" / "config.yml").read_text())
    assert saved["policy_kwargs"] == (
        "dict(activation_fn=nn.ReLU, net_arch=[8], optimizer_class=th.optim.SGD)"
    )
    import torch

    policy = saved_run.open_run(run).model.policy
    assert isinstance(policy.optimizer, torch.optim.SGD)
    assert any(isinstance(layer, torch.nn.ReLU) for layer in policy.mlp_extractor.modules())
    assert main(["evaluate", str(run), "--n-episodes", "2"]) == 0


def test_keep_away_with_normalize_evaluates_its_good_agent(tmp_path):
    """VecNormalize above the noise hid `copy_index` and `agent_names` (SB3's recursive getattr
    refuses an attribute two layers hold), so the evaluation found no good agent in a copy."""
    logs = tmp_path / "logs"
    args = [
        "train",
        "--env",
        "ka",
        "--hyperparams",
        "normalize:True",
        "n_envs:2",
        "n_steps:16",
        "batch_size:64",
        "n_epochs:1",
        "-n",
        "1000",
        "--eval-freq",
        "500",
        "--eval-episodes",
        "4",
        "-f",
        str(logs),
        "--verbose",
        "0",
    ]
    assert main(args) == 0
    run = logs / "ppo" / "simple_push_v3_1"
    with np.load(run / "evaluations.npz") as data:
        assert len(data["timesteps"]) >= 1 and data["successes"].shape[1] == 4
    from sb3_cl_callbacks import nearest_attr

    config = load_config("ppo", "ka", hyperparams={"normalize": True, "n_envs": 2})
    env = build_env(config, seed=0, evaluation=True)
    assert list(nearest_attr(env, "copy_index")) == [0, 0, 1, 1]
    assert nearest_attr(env, "agent_names") == ["adversary_0", "agent_0"] * 2


def test_hyperparams_take_yaml_words_and_rl_zoos_params_spelling():
    from sb3_robust_cl.cli import build_parser
    from sb3_robust_cl.commands.arguments import key_values

    assert key_values(["normalize:true", "x:false", "y:null", "z:True"], "-params") == {
        "normalize": True,
        "x": False,
        "y": None,
        "z": True,
    }
    args = build_parser().parse_args(["train", "--env", "ka", "-params", "normalize:true"])
    assert args.hyperparams == ["normalize:true"]


def test_resume_logs_to_its_own_tensorboard_folder_not_the_newest(tmp_path, tiny_conf):
    logs, tb = tmp_path / "logs", tmp_path / "tb"
    base = ["train", "--env", "cn", "-conf", str(tiny_conf()), "-f", str(logs), "-tb", str(tb)]
    base += ["--eval-freq", "0", "--verbose", "0"]
    assert main(base) == 0 and main(base) == 0  # runs 1 and 2: PPO_1 and PPO_2
    first = logs / "ppo" / "simple_spread_v3_1"
    recorded = (first / "simple_spread_v3" / "tensorboard_run.txt").read_text().strip()
    assert recorded == str(tb / "simple_spread_v3" / "PPO_1")
    before = {p.name: len(list(p.iterdir())) for p in (tb / "simple_spread_v3").iterdir()}
    assert main(["train", "--resume", str(first), "-n", "512", "--verbose", "0"]) == 0
    after = {p.name: len(list(p.iterdir())) for p in (tb / "simple_spread_v3").iterdir()}
    assert set(after) == {"PPO_1", "PPO_2"}  # no PPO_3, and ...
    assert after["PPO_2"] == before["PPO_2"]  # ... nothing written into run 2's folder
    assert after["PPO_1"] == before["PPO_1"] + 1  # the resumed run's events, in its own


def test_resume_says_when_the_entry_changed_and_survives_a_moved_conf_file(
    tmp_path, tiny_conf, capsys
):
    """An edited -conf entry trains on (as rl-zoo's -i), said out loud with the keys that
    changed; a conf file gone since is no reason to fail: the run's own config.yml is used."""
    logs, conf = tmp_path / "logs", tiny_conf()
    base = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "--eval-freq", "-1"]
    assert main([*base, "--verbose", "0"]) == 0
    run = logs / "ppo" / "simple_spread_v3_1"
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "-n", "384", "--verbose", "0"]) == 0
    assert "changed since the run started" not in capsys.readouterr().out  # the same entry
    conf.write_text(conf.read_text().replace("learning_rate: lin_3e-4", "learning_rate: 0.01"))
    assert main(["train", "--resume", str(run), "-n", "512", "--verbose", "0"]) == 0
    out = capsys.readouterr().out
    assert "the entry for simple_spread_v3 changed since the run started (learning_rate;" in out
    conf.rename(tmp_path / "elsewhere.yml")
    assert main(["train", "--resume", str(run), "-n", "640", "--verbose", "0"]) == 0
    assert "is gone; resuming with the settings it trained with" in capsys.readouterr().out
    assert saved_run.open_run(run).model.num_timesteps >= 640


def test_evaluating_another_zip_of_a_run_keeps_the_runs_evaluation(tmp_path, tiny_conf, capsys):
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(tiny_conf()), "-f", str(logs), "--eval-freq"]
    assert main([*args, "64", "--eval-episodes", "2", "--verbose", "0"]) == 0
    run = logs / "ppo" / "simple_spread_v3_1"
    assert main(["evaluate", str(run), "--n-episodes", "4"]) == 0
    own = (run / "evaluation.json").read_text()
    capsys.readouterr()
    assert main(["evaluate", str(run / "best_model.zip"), "--n-episodes", "4", "--stochastic"]) == 0
    out = capsys.readouterr().out
    assert (run / "evaluation.json").read_text() == own  # not overwritten
    assert json.loads((run / "evaluation_best_model.json").read_text())["deterministic"] is False
    title = " ".join(out.split())
    assert "best_model.zip" in title and "stochastic actions" in title  # says what it is


@pytest.mark.parametrize("game", ["cn", "ka"])
def test_true_return_mean_averages_the_last_100_game_episodes(game):
    """One entry per game episode (copies that end together count one each), the good agents'
    mean return of each: the window SB3 keeps for ``ep_rew_mean``, not 100 steps of endings."""
    from sb3_robust_cl import make_vec_env
    from sb3_robust_cl.run.callbacks import NoiseLoggerCallback
    from sb3_robust_cl.run.episodes import good_agent_rows

    venv = make_vec_env(game, 8, seed=0, max_cycles=5)
    model = PPO("MlpPolicy", venv, n_steps=8, policy_kwargs={"net_arch": [8]}, seed=0)
    callback = NoiseLoggerCallback()
    callback.init_callback(model)
    callback.on_training_start({}, {})
    good = good_agent_rows(venv)
    copy = np.repeat(np.arange(8), venv.num_envs // 8)
    episodes: list[float] = []
    rng = np.random.default_rng(0)
    venv.reset()
    for _ in range(5 * 20):  # 20 episodes per copy, all 8 copies ending together
        _, _, dones, infos = venv.step(rng.integers(0, 5, venv.num_envs))
        for c in np.unique(copy[dones & good]):
            rows = np.flatnonzero((copy == c) & good)
            episodes.append(float(np.mean([infos[i]["episode"]["r"] for i in rows])))
        callback.update_locals({"dones": dones, "infos": infos})
        callback.on_step()
    assert len(episodes) == 160
    assert len(callback._returns) == 100
    assert np.isclose(np.mean(callback._returns), np.mean(episodes[-100:]))


def test_train_console_says_what_runs_and_prints_one_curriculum_evaluation(tmp_path):
    """A real process: a first line with the run folder, seed and budget; curriculum events
    without dict reprs, repeats of an unmastered level not printed, no second evaluation
    line per checkpoint; the progress bar stops at the budget."""
    import subprocess
    import sys

    args = ["train", "--env", "cn", "--curriculum", "obs", "--progress", "--seed", "3"]
    args += ["--hyperparams", "n_envs:2", "n_timesteps:3000", "n_steps:64", "batch_size:64"]
    args += ["policy_kwargs:dict(net_arch=[8])", "--env-kwargs", "max_cycles:10"]
    args += ["--eval-freq", "600", "-f", str(tmp_path)]
    done = subprocess.run(
        [sys.executable, "-m", "sb3_robust_cl.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**__import__("os").environ, "COLUMNS": "120"},
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("train: ppo on simple_spread_v3 (central critic), 3,000 agent-steps")
    assert "seed 3" in lines[0] and str(tmp_path / "ppo" / "simple_spread_v3_1") in lines[0]
    events = [line for line in lines if line.startswith("Curriculum:")]
    assert events and not any("{" in line for line in events)
    assert not any(line.startswith("eval at") for line in lines)
    # 5 evaluations at obs 0 that never master: the first is shown, equal ones are not
    unmastered = [line for line in events if "not mastered at obs 0," in line]
    assert 1 <= len(unmastered) < 5
    output = done.stdout + done.stderr
    assert "3,000/3,000" in output and "3,072/3,000" not in output


def test_train_closes_its_envs_when_learning_fails_with_any_error(tmp_path, monkeypatch):
    import dataclasses

    from conftest import write_tiny_zoo
    from stable_baselines3.common.callbacks import BaseCallback

    import sb3_robust_cl.run.training as training

    class Boom(BaseCallback):
        def _on_step(self):
            raise RuntimeError("boom in the middle of learn")

    built = []

    def recorded_build_env(*args, **kwargs):  # the real envs, with their close() counted
        env = build_env(*args, **kwargs)
        closes = []
        original = env.close
        env.close = lambda: (closes.append(1), original())[1]
        built.append(closes)
        return env

    monkeypatch.setattr(training, "build_env", recorded_build_env)
    config = load_config("ppo", "cn", write_tiny_zoo(tmp_path / "conf.yml"))
    config = dataclasses.replace(config, callbacks=[(Boom, {})])
    with pytest.raises(RuntimeError, match="boom"):
        training.train(config, log_folder=tmp_path / "logs", seed=0, eval_freq=0, verbose=0)
    assert len(built) == 2 and all(closes == [1] for closes in built)  # training and eval env
    run = tmp_path / "logs" / "ppo" / "simple_spread_v3_1"
    assert (run / "simple_spread_v3.zip").is_file()  # and the model was saved on the way out
