"""`enjoy`: a trained policy played under noise, as a GIF, alone or beside another."""

import imageio.v2 as imageio
import numpy as np
import pytest

from sb3_robust_cl.cli import main
from sb3_robust_cl.run.playback import load_policy, play

MAX_CYCLES = 6


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    logs = tmp_path_factory.mktemp("enjoy")
    code = main(
        [
            "train",
            "--env",
            "simple_spread_v3",
            "--hyperparams",
            "n_envs:2",
            "n_timesteps:384",
            "n_steps:64",
            "batch_size:64",
            "policy_kwargs:dict(net_arch=[8])",
            "--env-kwargs",
            f"max_cycles:{MAX_CYCLES}",
            "--eval-freq",
            "-1",
            "--seed",
            "0",
            "-f",
            str(logs),
            "--verbose",
            "0",
        ]
    )
    assert code == 0
    return logs / "ppo" / "simple_spread_v3_1"


def test_gif_has_a_frame_per_step_and_compare_doubles_the_width(run, tmp_path, capsys):
    one, two = tmp_path / "one.gif", tmp_path / "two.gif"
    assert (
        main(["enjoy", str(run), "--noise", "obs=0.3", "--n-episodes", "2", "--gif", str(one)]) == 0
    )
    out = capsys.readouterr().out
    assert out.count("episode ") == 2 and "true return" in out
    args = ["enjoy", str(run), "--noise", "obs=0.3", "--n-episodes", "2", "--gif", str(two)]
    assert main([*args, "--compare", str(run)]) == 0
    single, double = imageio.mimread(one), imageio.mimread(two)
    assert len(single) == len(double) == 2 * MAX_CYCLES  # one frame per step of 2 episodes
    assert double[0].shape[1] == 2 * single[0].shape[1]


def test_compared_policies_meet_the_same_layouts_and_noise_draws(run):
    policy = load_policy(run)
    first, second = (play(policy, {"obs": 0.3, "action": 0.3}, 2, seed=5) for _ in range(2))
    for a, b in zip(first, second):
        assert all(np.array_equal(x.agent_pos, y.agent_pos) for x, y in zip(a.states, b.states))
        assert all(np.array_equal(x, y) for x, y in zip(a.beliefs, b.beliefs))


def test_beliefs_are_drawn_only_under_observation_noise(run):
    policy = load_policy(run)
    clean = play(policy, {"obs": 0.0, "action": 0.2}, 1, seed=3)
    noisy = play(policy, {"obs": 0.4}, 1, seed=3)
    assert all(b is None for b in clean[0].beliefs)
    beliefs = noisy[0].beliefs
    assert all(b is not None and b.shape == (3, 3, 2) for b in beliefs)
    # the beliefs are the true landmarks plus the observation noise (in world coordinates)
    errors = np.concatenate(
        [(b - s.landmark_pos[0][None]).ravel() for b, s in zip(beliefs, noisy[0].states)]
    )
    assert 0.2 < errors.std() < 0.8 and np.abs(errors).max() <= 4 * 0.4 + 1e-6
    # the same seed gives the same layout whatever the noise
    assert np.array_equal(clean[0].states[0].landmark_pos, noisy[0].states[0].landmark_pos)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--gif", "/nonexistent/folder/x.gif"], "no folder"),
        (["--n-episodes", "0"], "--n-episodes"),
        (["--noise", "reward=1"], "reward"),
        (["--noise", "obs=-1"], "obs=-1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(run, capsys, extra, message):
    assert main(["enjoy", str(run), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_missing_model_is_one_line(tmp_path, capsys):
    assert main(["enjoy", str(tmp_path / "nothing")]) == 2
    assert "not found" in capsys.readouterr().err


def test_panels_name_the_method_and_the_last_frame_the_outcome(run):
    from sb3_robust_cl.report.frames import frame_caption
    from sb3_robust_cl.run.playback import Episode, method_label

    assert method_label(load_policy(run)) == "trained without noise"
    episode = Episode(states=[None] * 4, met=[True, True, False, False], success=True)
    assert frame_caption("t", "g", episode, 0, 1, 2).endswith("goal held 2/2")
    assert frame_caption("t", "g", episode, 0, 1, 1).endswith("goal held 2 steps (>= 1)")
    assert frame_caption("t", "g", episode, 0, 2, 2).endswith("goal not met")
    last = frame_caption("t", "g", episode, 0, 3, 2)  # goal not met now, but the episode held it
    assert last.endswith("episode SUCCESS") and "not met" not in last


def test_an_unperturbed_agent_draws_no_belief_and_the_legend_names_the_roles():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_robust_cl import make_vec_env
    from sb3_robust_cl.report.frames import _draw, _legend

    venv = make_vec_env("pd", 1, seed=0)
    venv.reset()
    state = venv.unwrapped.world_state()
    truth = np.repeat(state.landmark_pos[0][None], len(state.agent_size), axis=0)
    beliefs = truth.copy()
    beliefs[1] += 0.3  # only agent 1's observation is perturbed
    fig, ax = plt.subplots()
    _draw(ax, state, beliefs, "x")
    n_landmarks = truth.shape[1]
    assert len(ax.lines) == 2 * n_landmarks  # a line and a marker per landmark, agent 1 only
    _legend(fig, state, with_beliefs=True)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:4] == ["good agent", "adversary", "goal landmark", "landmark"]
    plt.close(fig)


def test_keep_away_reports_the_good_agents_return_and_compare_needs_the_same_game(
    run, tmp_path, capsys
):
    """The outcome and return ``enjoy`` prints are the good agent's (as ``evaluate``'s), not
    the adversary's in sub-env 0; a policy of another game cannot be drawn beside it."""
    logs = tmp_path / "ka"
    args = ["train", "--env", "simple_push_v3", "--hyperparams", "n_envs:2", "n_timesteps:128"]
    args += ["n_steps:64", "batch_size:64", "policy_kwargs:dict(net_arch=[8])", "--env-kwargs"]
    args += [f"max_cycles:{MAX_CYCLES}", "--eval-freq", "-1", "-f", str(logs), "--verbose", "0"]
    assert main(args) == 0
    keep_away = logs / "ppo" / "simple_push_v3_1"
    policy = load_policy(keep_away)
    episodes = play(policy, {}, 2, seed=8)
    venv = policy.make_env({}, 8)  # the same episodes again, reading every agent's return
    obs, returns = venv.reset(), []
    while len(returns) < 2:
        actions, _ = policy.model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        if dones[0]:
            returns.append([info["episode"]["r"] for info in infos])
    adversary, good = np.array(returns).T  # keep-away: adversary_0, then agent_0
    assert [e.true_return for e in episodes] == pytest.approx(good)
    assert not np.allclose(good, adversary)
    capsys.readouterr()
    assert main(["enjoy", str(keep_away), "--compare", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "same game" in err[0] and "simple_spread_v3" in err[0]
