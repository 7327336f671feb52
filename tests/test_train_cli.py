import json

import numpy as np
import pytest
from tbparse import SummaryReader

from sb3_robust_cl.cli import main
from sb3_robust_cl.config import load_config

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


def test_second_run_gets_the_next_id_and_normalize_saves_statistics(tmp_path, tiny_conf):
    logs = tmp_path / "logs"
    args = [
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
        "--hyperparams",
        "normalize:True",
        "n_timesteps:96",
    ]
    assert main(args) == 0 and main(args) == 0
    run = run_dir_of(logs, "ppo", "simple_spread_v3", 2)
    assert (run / "simple_spread_v3" / "vecnormalize.pkl").is_file()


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
    for row in rows:
        assert row["episodes"] == 7
        assert row["success_mean"] * 7 == pytest.approx(round(row["success_mean"] * 7))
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
    assert (tmp_path / "e" / "evaluation.json").is_file()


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


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--env", "simple_spred_v3"], "did you mean 'simple_spread_v3'"),
        (["train", "--env", "cn", "--algo", "ppp"], "invalid choice: 'ppp'"),
        (["train", "--env", "cn", "--noise", "obs=-0.5"], "obs=-0.5"),
        (["train", "--env", "cn", "--noise", "obs"], "kind=level"),
        (["train", "--env", "cn", "--noise", "state=1"], "unknown kind 'state'"),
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
