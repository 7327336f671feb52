import numpy as np
import pytest
from conftest import positions
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_robust_cl
from sb3_robust_cl import VecActionNoise, VecObservationNoise, VecRewardNoise, find_noise_wrappers
from sb3_robust_cl.envs.games.scripted import random_actions
from sb3_robust_cl.noise.registry import NOISE_KINDS, stack_order
from sb3_robust_cl.noise.sampling import truncated_normal_std

KINDS = {"obs": VecObservationNoise, "action": VecActionNoise, "reward": VecRewardNoise}
SPREAD = truncated_normal_std(2.0)  # std of the noise over its level at 2 sigma: 0.8796


def assert_noise_std(samples, level, rel=0.05):
    """``samples`` are truncated-normal noise of ``level``: std 0.8796 level, bounds 2 level.
    Given per step (a list of arrays, one per step), each step's draws must also be fresh: a
    stream frozen at its first draw, which pools to the same statistics, is caught."""
    steps = [np.asarray(step, dtype=np.float64).ravel() for step in samples]
    if len(steps) > 1 and all(len(step) == len(steps[0]) and len(step) > 1 for step in steps):
        for before, after in zip(steps, steps[1:]):
            assert not np.array_equal(before, after), "the same noise drawn at two steps"
        lagged = np.corrcoef(np.concatenate(steps[:-1]), np.concatenate(steps[1:]))[0, 1]
        assert abs(lagged) < 0.2, f"noise correlated from one step to the next: {lagged:.2f}"
    samples = np.asarray(samples, dtype=np.float64).ravel()
    assert np.abs(samples).max() <= 2 * level + 1e-5
    assert samples.std() == pytest.approx(SPREAD * level, rel=rel)
    assert abs(samples.mean()) < 0.05 * level


def spread_rewards(state, local_ratio=0.5):
    """Cooperative navigation's reward recomputed from the true state, (copies, agents):
    minus the sum over landmarks of the nearest agent's distance, shared, and -1 per agent
    touching this one, mixed by ``local_ratio`` (mpe2's simple_spread)."""
    to_landmarks = np.linalg.norm(
        state.agent_pos[:, :, None] - state.landmark_pos[:, None], axis=-1
    )
    shared = -to_landmarks.min(axis=1).sum(axis=1)
    between = np.linalg.norm(state.agent_pos[:, :, None] - state.agent_pos[:, None], axis=-1)
    touching = between < state.agent_size[:, None] + state.agent_size[None, :]
    n = state.agent_pos.shape[1]
    touching[:, np.arange(n), np.arange(n)] = False
    return shared[:, None] * (1 - local_ratio) - touching.sum(axis=2) * local_ratio


def rollout(venv, steps=20, seed=0):
    rng = np.random.default_rng(seed)
    out = [venv.reset().copy()]
    rewards, worlds = [], []
    for _ in range(steps):
        obs, rew, _, infos = venv.step(rng.integers(0, 5, venv.num_envs))
        out.append(obs.copy())
        rewards.append(rew.copy())
        worlds.append(positions(venv))
    return np.array(out), np.array(rewards), np.array(worlds)


def test_make_vec_env_stacks_one_wrapper_per_kind_with_noise_kind(spread):
    venv = spread(2, noise={"obs": 0.1})
    kinds = [w.noise_kind for w in find_noise_wrappers(venv)]
    assert kinds == [k.name for k in reversed(stack_order())]  # outermost first
    assert sorted(kinds) == sorted(NOISE_KINDS)
    assert [k for k in kinds if k in ("reward", "obs", "action")] == ["reward", "obs", "action"]
    assert find_noise_wrappers(venv, "obs")[0].std == 0.1


def test_zero_std_is_exact_pass_through(spread):
    clean = rollout(spread(2, seed=3, noise=None, monitor=False))
    zero = rollout(
        spread(2, seed=3, noise={"obs": 0.0, "action": 0.0, "reward": 0.0}, monitor=False)
    )
    for a, b in zip(clean, zero):
        assert np.array_equal(a, b)


def test_observation_noise_never_touches_the_true_state(spread):
    _, clean_rew, clean_pos = rollout(spread(2, seed=3))
    noisy_obs, noisy_rew, noisy_pos = rollout(spread(2, seed=3, noise={"obs": 1.0}))
    clean_obs, _, _ = rollout(spread(2, seed=3))
    assert np.array_equal(clean_pos, noisy_pos)
    assert np.array_equal(clean_rew, noisy_rew)
    state = spread(2).obs_feature_mask  # the state columns: not the 4 silent comm slots
    deviations = noisy_obs - clean_obs
    assert_noise_std(deviations[:, state], 1.0)
    assert not deviations[:, ~state].any()  # the always-zero comm slots stay exactly 0


@pytest.mark.parametrize("mask, one_block", [(None, True), (["agent_0", "agent_2"], False)])
def test_observation_noise_has_its_spread_on_the_one_block_and_the_masked_path(
    spread, mask, one_block
):
    """Every agent perturbed: the noise is one block of columns; some agents: scattered by
    the mask. Both give truncated-normal noise on exactly the masked state entries."""
    clean_obs, _, _ = rollout(spread(8, seed=3))
    venv = VecObservationNoise(spread(8, seed=3), 0.7, mask=mask, seed=1)
    assert (venv._block is not None) == one_block
    noisy_obs, _, _ = rollout(venv)
    deviations = noisy_obs - clean_obs
    assert_noise_std(deviations[:, venv.feature_mask], 0.7)
    assert not deviations[:, ~venv.feature_mask].any()


def test_action_noise_changes_what_the_game_executes_not_the_reward_rule(spread):
    _, _, clean_pos = rollout(spread(2, seed=3))
    venv = spread(2, seed=3, noise={"action": 1.0})
    _, rewards, noisy_pos = rollout(venv)
    assert not np.allclose(clean_pos, noisy_pos)
    # the reward is the game's own rule on the true state the noisy actions led to
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, rew, _, infos = venv.step(rng.integers(0, 5, venv.num_envs))
        expected = spread_rewards(venv.world_state()).ravel()
        assert rew == pytest.approx(expected, abs=1e-5)
        assert [i["true_reward"] for i in infos] == pytest.approx(expected.tolist(), abs=1e-5)
    assert rewards.std() > 0


def test_reward_noise_changes_only_the_learners_reward(spread):
    clean = spread(2, seed=3)
    noisy = spread(2, seed=3, noise={"reward": 5.0})
    clean.reset(), noisy.reset()
    for _ in range(100):
        a = np.arange(6) % 5
        co, cr, _, ci = clean.step(a)
        no, nr, _, ni = noisy.step(a)
        assert np.array_equal(co, no)
        assert np.abs(nr - cr).max() <= 10.0 + 1e-4
        assert [i["true_reward"] for i in ni] == pytest.approx(cr.tolist(), abs=1e-5)
    assert not np.allclose(nr, cr)
    # VecMonitor sits below the noise: episode returns are the true ones
    assert ni[0]["episode"]["r"] == pytest.approx(ci[0]["episode"]["r"])


def test_level_change_takes_effect_on_the_next_step(spread):
    venv = spread(2, seed=0, noise={"obs": 0.0})
    obs_noise = find_noise_wrappers(venv, "obs")[0]
    venv.reset()
    a = np.zeros(6, dtype=int)
    base = spread(2, seed=0)
    base.reset()
    clean, _, _, _ = base.step(a)
    noisy, _, _, _ = venv.step(a)
    assert np.array_equal(clean, noisy)
    obs_noise.std = 0.5
    diffs = []
    for _ in range(20):
        clean, _, _, _ = base.step(a)
        noisy, _, _, _ = venv.step(a)
        diffs.append((noisy - clean)[venv.obs_feature_mask])
    assert_noise_std(diffs, 0.5)
    obs_noise.std = 0.0
    clean, _, _, _ = base.step(a)
    noisy, _, _, _ = venv.step(a)
    assert np.array_equal(clean, noisy)


def test_terminal_observation_is_perturbed_too(spread):
    clean, noisy = (
        spread(1, seed=0, max_cycles=3),
        spread(1, seed=0, max_cycles=3, noise={"obs": 0.5}),
    )
    clean.reset(), noisy.reset()
    for _ in range(3):
        _, _, _, ci = clean.step(np.zeros(3, dtype=int))
        _, _, _, ni = noisy.step(np.zeros(3, dtype=int))
    diff = ni[0]["terminal_observation"] - ci[0]["terminal_observation"]
    features = noisy.obs_feature_mask[0]
    assert np.all(diff[features] != 0)  # every feature of the last view is perturbed ...
    assert np.all(diff[~features] == 0)  # ... padding and constant columns never
    assert np.abs(diff).max() <= 2 * 0.5 + 1e-5  # truncated at 2 sigma of 0.5


def test_last_views_in_one_block_equal_the_per_column_draw():
    # the common mask (every sub-env, one run of columns) perturbs the last views as one block;
    # the same stream state must give what the general per-column path gives, bit for bit
    fast = sb3_robust_cl.make_vec_env("simple_spread_v3", 2, seed=4, noise={"obs": 0.5})
    general = sb3_robust_cl.make_vec_env("simple_spread_v3", 2, seed=4, noise={"obs": 0.5})
    (fast_noise,) = find_noise_wrappers(fast, "obs")
    (general_noise,) = find_noise_wrappers(general, "obs")
    assert fast_noise._columns is not None
    general_noise._columns = None  # force the per-column path
    rows = np.array([0, 2, 5])
    last = np.random.default_rng(0).normal(size=(3, 18)).astype(np.float32)
    for _ in range(3):  # across a level change too
        expected = general_noise._perturb_rows(rows, last)
        got = fast_noise._perturb_rows(rows, last)
        assert got.dtype == expected.dtype and np.array_equal(got, expected)
        assert not np.array_equal(got, last)
        fast_noise.std = general_noise.std = 0.25


def test_mask_leaves_unperturbed_agents_bitwise_untouched():
    def build(noise):
        return sb3_robust_cl.make_vec_env("simple_push_v3", 2, seed=1, noise=noise)

    clean_obs, clean_rew, _ = rollout(build(None))
    noisy_obs, noisy_rew, _ = rollout(build({"obs": 1.0, "reward": 3.0}))
    adversary = np.array([n.startswith("adversary") for n in build(None).agent_names])
    assert np.array_equal(clean_obs[:, adversary], noisy_obs[:, adversary])
    assert np.array_equal(clean_rew[:, adversary], noisy_rew[:, adversary])
    assert not np.allclose(clean_obs[:, ~adversary], noisy_obs[:, ~adversary])
    # padding and role indicator of the good agent are never perturbed
    assert np.array_equal(clean_obs[:, ~adversary, 19:], noisy_obs[:, ~adversary, 19:])


def test_action_mask_by_agent_name(spread):
    inner = spread(2, seed=0)
    wrapper = find_noise_wrappers(inner, "action")[0]
    seen = []
    wrapper.venv.step_async = lambda actions: seen.append(np.array(actions))
    masked = VecActionNoise(wrapper, 2.0, mask=["agent_1"], seed=0)
    masked.step_async(np.array([0, 1, 2, 3, 4, 0]))
    executed = seen[-1]
    one_hot = np.eye(5, dtype=np.float32)[[0, 1, 2, 3, 4, 0]]
    rows = np.array(inner.agent_names) == "agent_1"
    assert np.array_equal(executed[~rows], one_hot[~rows])
    assert np.abs(executed[rows] - one_hot[rows]).max() > 0


def test_default_noise_agents_follow_the_paper():
    for game, perturbed in [
        ("simple_spread_v3", {"agent_0", "agent_1", "agent_2"}),
        ("simple_push_v3", {"agent_0"}),
        ("simple_adversary_v3", {"agent_0", "agent_1"}),
    ]:
        venv = sb3_robust_cl.make_vec_env(game, 1)
        wrapper = find_noise_wrappers(venv, "obs")[0]
        assert {n for n, m in zip(venv.agent_names, wrapper.agent_mask) if m} == perturbed


NOISE_AGENTS = {  # game -> choice -> the agents perturbed
    "simple_spread_v3": {
        "all": {"agent_0", "agent_1", "agent_2"},
        "good": {"agent_0", "agent_1", "agent_2"},
        "agent_1": {"agent_1"},  # "adversary" is refused: the game has none (test_envs)
    },
    "simple_push_v3": {
        "all": {"adversary_0", "agent_0"},
        "good": {"agent_0"},
        "adversary": {"adversary_0"},
        "agent_0": {"agent_0"},
    },
    "simple_adversary_v3": {
        "all": {"adversary_0", "agent_0", "agent_1"},
        "good": {"agent_0", "agent_1"},
        "adversary": {"adversary_0"},
        "adversary_0": {"adversary_0"},
    },
}


@pytest.mark.parametrize(
    "game, choice", [(g, c) for g, choices in NOISE_AGENTS.items() for c in choices]
)
def test_noise_agents_choose_who_is_perturbed(game, choice):
    def build(noise):
        return sb3_robust_cl.make_vec_env(game, 2, seed=4, noise=noise, noise_agents=choice)

    noise = {"obs": 0.5, "action": 0.5, "reward": 2.0}
    venv = build(noise)
    perturbed = NOISE_AGENTS[game][choice]
    for wrapper in find_noise_wrappers(venv):
        assert {n for n, m in zip(venv.agent_names, wrapper.agent_mask) if m} == perturbed
    # observation and reward noise leave the world alone: a clean twin has the true values
    clean, noisy = build(None), build({"obs": 0.5, "reward": 2.0})
    clean_obs, noisy_obs = clean.reset(), noisy.reset()
    rows = np.isin(venv.agent_names, list(perturbed))
    assert np.array_equal(clean_obs[~rows], noisy_obs[~rows])
    if rows.any():
        assert not np.allclose(clean_obs[rows], noisy_obs[rows])
    actions = np.zeros(venv.num_envs, dtype=int)
    _, clean_rew, _, _ = clean.step(actions)
    _, noisy_rew, _, _ = noisy.step(actions)
    assert np.array_equal(clean_rew[~rows], noisy_rew[~rows])
    assert (clean_rew[rows] != noisy_rew[rows]).all()
    executed = record_executed(venv)
    venv.reset()
    venv.step(actions)
    one_hot = np.eye(5, dtype=np.float32)[actions]
    assert np.array_equal(executed[-1][~rows], one_hot[~rows])
    assert (executed[-1][rows] != one_hot[rows]).any(axis=1).all()


def test_seeding_through_sb3_reseeds_the_noise(spread):
    a = spread(2, noise={"obs": 0.5, "reward": 1.0})
    b = spread(2, noise={"obs": 0.5, "reward": 1.0})
    a.seed(9), b.seed(9)
    for x, y in zip(rollout(a), rollout(b)):
        assert np.array_equal(x, y)


def record_executed(venv):
    """The action rows the wrapper below ``venv``'s action noise receives, step by step."""
    below = find_noise_wrappers(venv, "action")[0].venv
    executed, step_async = [], below.step_async
    below.step_async = lambda actions: (executed.append(np.array(actions)), step_async(actions))
    return executed


@pytest.mark.parametrize("backend", ["batched", "pettingzoo"])
def test_large_action_noise_is_executed_unclipped_without_warnings(recwarn, capsys, backend):
    # one agent per copy (no contacts): from rest, one step gives the velocity
    # 0.5 * (a[2] - a[1], a[4] - a[3]), so a clipped component would show as a smaller speed
    venv = sb3_robust_cl.make_vec_env(
        "simple_spread_v3", 200, seed=0, N=1, noise={"action": 3.0}, backend=backend
    )
    executed = record_executed(venv)
    venv.reset()
    venv.step(random_actions(venv, np.random.default_rng(0)))
    rows = executed[-1]
    assert (rows > 1).any() and (rows < 0).any()  # out of [0, 1]
    force = np.stack([rows[:, 2] - rows[:, 1], rows[:, 4] - rows[:, 3]], axis=1)
    assert venv.world_state().agent_vel[:, 0] == pytest.approx(0.5 * force, abs=1e-5)
    assert np.abs(force).max() > 2.0
    for _ in range(20):
        venv.step(random_actions(venv, np.random.default_rng(0)))
    assert not [w for w in recwarn if "clip" in str(w.message).lower()]
    assert "clip" not in capsys.readouterr().err.lower()


def test_continuous_actions_get_action_noise_on_the_policys_vector(spread):
    venv = spread(200, seed=0, N=1, continuous_actions=True, noise={"action": 0.4})
    assert venv.action_space.shape == (5,)
    executed = record_executed(venv)
    venv.reset()
    actions = np.random.default_rng(1).uniform(0, 1, (venv.num_envs, 5)).astype(np.float32)
    venv.step(actions)
    rows = executed[-1]
    assert_noise_std(rows - actions, 0.4)
    # the game moves by what was executed (one agent, from rest: 0.5 * force)
    force = np.stack([rows[:, 2] - rows[:, 1], rows[:, 4] - rows[:, 3]], axis=1)
    assert venv.world_state().agent_vel[:, 0] == pytest.approx(0.5 * force, abs=1e-5)
    # PPO acts on the continuous, noisy game (SB3 clips its actions to [0, 1] first)
    from stable_baselines3 import PPO

    model = PPO(
        "MlpPolicy",
        spread(4, seed=0, continuous_actions=True, noise={"action": 0.4}),
        n_steps=8,
        batch_size=48,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [8]},
        device="cpu",
    )
    model.learn(400)
    assert model.num_timesteps >= 400


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"std": -0.1}, r"`std` must be a finite number >= 0, got -0.1"),
        ({"std": float("nan")}, r"`std`.*nan"),
        ({"truncate": 0}, r"`truncate`.*got 0"),
        ({"mask": ["agent_7"]}, r"unknown agent name\(s\) \['agent_7'\]"),
        ({"mask": np.ones(2, dtype=bool)}, r"shape \(6,\)"),
    ],
)
def test_bad_wrapper_parameters(spread, kind, kwargs, match):
    venv = spread(2, noise=None, monitor=False)
    while hasattr(venv, "venv"):
        venv = venv.venv
    with pytest.raises(ValueError, match=match):
        KINDS[kind](venv, **kwargs)


def test_setting_a_bad_level_at_run_time_is_rejected(spread):
    wrapper = find_noise_wrappers(spread(1), "obs")[0]
    with pytest.raises(ValueError, match="-1"):
        wrapper.std = -1


def test_names_need_agent_names_and_discrete_needs_one_hot():
    import gymnasium as gym

    plain = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    with pytest.raises(ValueError, match="no `agent_names`"):
        VecObservationNoise(plain, 0.1, mask=["agent_0"])
    with pytest.raises(ValueError, match="one-hot"):
        VecActionNoise(plain, 0.1)
    noisy = VecObservationNoise(plain, 0.1, seed=0)  # generic VecEnvs work
    assert noisy.reset().shape == (1, 4)


def test_a_level_range_draws_one_level_per_copy_at_episode_starts_only():
    from scipy import stats

    n_copies, length = 200, 4
    venv = sb3_robust_cl.make_vec_env(
        "simple_spread_v3", n_copies, seed=0, max_cycles=length, noise={"obs": (0.0, 0.5)}
    )
    clean = sb3_robust_cl.make_vec_env("simple_spread_v3", n_copies, seed=0, max_cycles=length)
    (wrapper,) = find_noise_wrappers(venv, "obs")
    assert wrapper.std == (0.0, 0.5)
    noisy_obs, clean_obs = venv.reset(), clean.reset()
    drawn = [wrapper.copy_levels.copy()]
    deviations = [noisy_obs - clean_obs]
    for step in range(1, 3 * length + 1):
        actions = np.zeros(venv.num_envs, dtype=np.int64)
        noisy_obs, _, dones, _ = venv.step(actions)
        clean_obs, _, _, _ = clean.step(actions)
        if step % length:  # no episode ended: every copy keeps its level
            assert not dones.any() and np.array_equal(wrapper.copy_levels, drawn[-1])
            deviations.append(noisy_obs - clean_obs)
        else:
            assert dones.all() and not np.array_equal(wrapper.copy_levels, drawn[-1])
            drawn.append(wrapper.copy_levels.copy())
    levels = np.concatenate(drawn)  # 4 episodes x 200 copies
    assert stats.kstest(levels, stats.uniform(0.0, 0.5).cdf).pvalue > 0.01
    # the noise of a copy's rows follows that copy's level: std 0.8796 x level
    first = np.array(deviations[: length - 1])  # the first episode's steps before its end
    features = wrapper.feature_mask
    per_copy = [
        first[:, c * 3 : (c + 1) * 3][:, features[c * 3 : (c + 1) * 3]].std()
        for c in range(n_copies)
    ]
    ratio = np.array(per_copy)[drawn[0] > 0.05] / drawn[0][drawn[0] > 0.05]
    assert abs(np.median(ratio) - 0.8796) < 0.05
    assert np.corrcoef(per_copy, drawn[0])[0, 1] > 0.95


@pytest.mark.parametrize(
    "level, match",
    [((0.5, 0.1), "low <= high"), ((0.1, 0.2, 0.3), r"\(low, high\)"), ((-0.1, 0.2), "low")],
)
def test_bad_level_ranges(level, match):
    venv = sb3_robust_cl.make_vec_env("simple_spread_v3", 1, seed=0)
    (wrapper,) = find_noise_wrappers(venv, "obs")
    with pytest.raises(ValueError, match=match):
        wrapper.std = level


def test_a_level_set_while_training_is_checked_as_any_level_is():
    """The setter takes what ``noise:`` takes (numpy's 0-d arrays too) and refuses what it
    refuses: above the kind's highest level, by name."""
    venv = sb3_robust_cl.make_vec_env("simple_spread_v3", 1, seed=0)
    obs, reward = (find_noise_wrappers(venv, kind)[0] for kind in ("obs", "reward"))
    obs.std = np.array(0.3)
    assert obs.std == 0.3 and isinstance(obs.std, float)
    reward.std = np.float32(200.0)  # above obs's highest, within reward's
    with pytest.raises(ValueError, match="`obs std` is 1000000000.0: the highest obs level is 100"):
        obs.std = 1e9
    with pytest.raises(ValueError, match="`obs high` is 500"):
        obs.std = (0.1, 500)
    assert obs.std == 0.3  # a refused level leaves the level as it was
