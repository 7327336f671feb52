import numpy as np
import pytest
from conftest import positions
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env import VecEnv

import sb3_robust_cl
from sb3_robust_cl.envs.games.scripted import (
    random_actions,
    spread_assignment_actions,
    still_actions,
)

GAME_SHAPES = {  # game -> (agents per copy, obs dim after padding + role indicator)
    "simple_spread_v3": (3, 18),
    "simple_push_v3": (2, 21),
    "simple_adversary_v3": (3, 12),
}


@pytest.mark.parametrize("game", list(GAME_SHAPES))
def test_every_agent_is_a_sub_env_and_episodes_report_success(game):
    n_agents, obs_dim = GAME_SHAPES[game]
    venv = sb3_robust_cl.make_vec_env(
        game, 2, seed=0, max_cycles=12, noise={"obs": 0.3, "action": 0.3, "reward": 1.0}
    )
    assert isinstance(venv, VecEnv)
    assert venv.num_envs == 2 * n_agents
    obs = venv.reset()
    assert obs.shape == (2 * n_agents, obs_dim)
    rng = np.random.default_rng(0)
    for step in range(1, 25):
        obs, rewards, dones, infos = venv.step(random_actions(venv, rng))
        assert dones.all() == (step % 12 == 0)
        assert not (dones.any() and not dones.all())
        for info in infos:
            assert "true_reward" in info
            if step % 12 == 0:
                assert isinstance(info["is_success"], bool)
                assert {"success_any", "success_held", "success_final"} <= set(info)
                assert info["TimeLimit.truncated"] is True
                assert info["terminal_observation"].shape == (obs_dim,)
            else:
                assert "is_success" not in info


def test_role_indicator_and_padding_in_keep_away():
    venv = sb3_robust_cl.make_vec_env("simple_push_v3", 1, seed=0)
    obs = venv.reset()
    assert venv.agent_names == ["adversary_0", "agent_0"]
    assert obs[0, 8:19].tolist() == [0.0] * 11  # adversary: 8 features then padding
    assert obs[0, 19:].tolist() == [1.0, 0.0] and obs[1, 19:].tolist() == [0.0, 1.0]
    assert venv.obs_feature_mask[0].sum() == 8
    # the good agent's 19 features, less the 6 landmark-colour columns (the same in every state)
    assert venv.obs_feature_mask[1].sum() == 13 and not venv.obs_feature_mask[1, 11:17].any()


@pytest.mark.parametrize("alias", ["cooperative_navigation", "Keep-Away", "pd", "simple_spread"])
def test_paper_aliases(alias):
    assert sb3_robust_cl.resolve_game(alias) in sb3_robust_cl.GAMES


def test_unknown_game_suggests_closest():
    with pytest.raises(ValueError, match="did you mean 'simple_spread_v3'"):
        sb3_robust_cl.make_vec_env("simple_spred_v3")


def test_time_limit_is_a_truncation_with_terminal_observation(spread):
    venv = spread(1, seed=0, max_cycles=5)
    venv.reset()
    for _ in range(5):
        obs, _, dones, infos = venv.step(still_actions(venv))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] for info in infos)
    # the observation returned is the new episode's first one, the terminal one differs
    assert not np.allclose(infos[0]["terminal_observation"], obs[0])


def test_termination_on_success_is_not_a_truncation(spread):
    venv = spread(1, seed=0, terminate_on_success=True)
    venv.reset()
    for _ in range(100):
        _, _, dones, infos = venv.step(spread_assignment_actions(venv))
        if dones.any():
            break
    assert dones.all() and infos[0]["is_success"] is False  # ended before 10 held steps
    assert infos[0]["success_any"] is True
    assert infos[0]["TimeLimit.truncated"] is False


def run_episodes(venv, policy, episodes):
    venv.reset()
    verdicts = {"any": [], "held": [], "final": []}
    for _ in range(episodes):
        for _ in range(100):
            _, _, dones, infos = venv.step(policy(venv))
        assert dones.all()
        for i in range(0, venv.num_envs, venv.n_agents):  # one agent per game copy
            for rule in verdicts:
                verdicts[rule].append(infos[i][f"success_{rule}"])
    return {rule: float(np.mean(v)) for rule, v in verdicts.items()}


def test_scripted_policy_succeeds_and_standing_still_or_random_fails(spread):
    rng = np.random.default_rng(0)
    solved = run_episodes(spread(10, seed=3), spread_assignment_actions, 2)
    still = run_episodes(spread(10, seed=3), still_actions, 2)
    random = run_episodes(spread(10, seed=3), lambda venv: random_actions(venv, rng), 2)
    assert min(solved.values()) >= 0.9, solved
    assert max(still.values()) == 0.0, still
    assert max(random.values()) == 0.0, random


@pytest.mark.parametrize("backend", ["batched", "pettingzoo"])
def test_reaching_the_goal_then_leaving_it_is_any_and_held_but_not_final(backend):
    """The scripted policy holds the landmarks for 30+ steps, then every agent drives off."""
    verdicts = {}
    for rule in ("any", "held", "final"):
        venv = sb3_robust_cl.make_vec_env(
            "simple_spread_v3", 6, seed=5, max_cycles=60, success_rule=rule, backend=backend
        )
        venv.reset()
        spec = sb3_robust_cl.get_game("simple_spread_v3")
        for step in range(60):
            leave = step >= 45
            actions = (
                np.ones(venv.num_envs, dtype=int) if leave else spread_assignment_actions(venv)
            )
            _, _, dones, infos = venv.step(actions)
            if step == 44:
                assert spec.goal_met(venv.world_state()).all()  # all held the goal here
            if step == 58:
                assert not spec.goal_met(venv.world_state()).any()  # and all left it
        assert dones.all()
        verdicts[rule] = {info["is_success"] for info in infos}
        for info in infos:
            assert (info["success_any"], info["success_held"], info["success_final"]) == (
                True,
                True,
                False,
            )
    assert verdicts == {"any": {True}, "held": {True}, "final": {False}}


# met at each step -> (any, held, final) with hold_steps=3
TRACKED = [
    ("FFFF", (False, False, False)),
    ("FTFF", (True, False, False)),  # passed through
    ("TTFTT", (True, False, True)),  # met at the end, never 3 in a row
    ("FTTTF", (True, True, False)),  # held, then left
    ("TTTTT", (True, True, True)),
    ("TTFTTTF", (True, True, False)),  # the run that counts is the second
]


@pytest.mark.parametrize("steps, expected", TRACKED)
def test_success_tracker_rules_on_a_scripted_goal_sequence(steps, expected):
    from sb3_robust_cl.envs.games.success import SuccessTracker

    tracker = SuccessTracker(2, success_rule="final", hold_steps=3)
    for step in steps:
        tracker.update(np.array([step == "T", False]))
    verdicts = tracker.verdicts(0)
    assert (verdicts["success_any"], verdicts["success_held"], verdicts["success_final"]) == (
        expected
    )
    assert verdicts["is_success"] == expected[2]
    assert not any(v for k, v in tracker.verdicts(1).items())  # the other copy never met it
    tracker.reset([0])
    assert not any(tracker.verdicts(0).values())


@pytest.mark.parametrize("rule", ["any", "held", "final"])
def test_success_rule_selects_is_success(spread, rule):
    venv = spread(4, seed=5, success_rule=rule, max_cycles=30)
    venv.reset()
    for _ in range(30):
        _, _, _, infos = venv.step(spread_assignment_actions(venv))
    assert all(info["is_success"] == info[f"success_{rule}"] for info in infos)


def test_same_seed_same_episode_and_copies_differ(spread):
    first = spread(3, seed=11, noise={"obs": 0.2, "action": 0.2, "reward": 2.0})
    second = spread(3, seed=11, noise={"obs": 0.2, "action": 0.2, "reward": 2.0})
    other = spread(3, seed=12)
    o1, o2, o3 = first.reset(), second.reset(), other.reset()
    assert np.array_equal(o1, o2) and not np.allclose(o1[:3], o3[:3])
    starts = positions(first)
    assert not np.allclose(starts[0], starts[1])  # copies are not clones
    for _ in range(30):
        a = np.arange(first.num_envs) % 5
        s1, s2 = first.step(a), second.step(a)
        assert np.array_equal(s1[0], s2[0]) and np.array_equal(s1[1], s2[1])
    assert np.array_equal(positions(first), positions(second))


def test_unseeded_copies_are_distinct(spread):
    venv, again = spread(3), spread(3)
    venv.reset(), again.reset()
    starts = positions(venv)
    assert starts.shape[0] == 3 and np.abs(starts).max() <= 1.0  # mpe2's uniform(-1, 1)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.abs(starts[i] - starts[j]).min() > 0, (i, j)  # no shared coordinate
    assert np.abs(starts - positions(again)).min() > 0  # unseeded: another draw each time


def test_discrete_action_equals_its_one_hot_row(spread):
    a, b = spread(2, seed=4), spread(2, seed=4)
    a.reset(), b.reset()
    actions = np.array([0, 1, 2, 3, 4, 2])
    for _ in range(10):
        a.step(actions)
        b.step(np.eye(5, dtype=np.float32)[actions])
    assert np.array_equal(positions(a), positions(b))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_envs": 0}, "n_envs"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"success_rule": "sometimes"}, "success_rule"),
        ({"hold_steps": 0}, "hold_steps"),
        ({"noise": {"state": 0.1}}, "unknown noise kind 'state'"),
        ({"noise": {"obs": -0.5}}, "-0.5"),
        ({"noise_agents": ["agent_9"]}, "agent_9"),
        ({"continuous_actions": True, "truncate": 0}, "truncate"),
        ({"noise_agents": 3}, "`noise_agents` must be"),
        ({"noise_agents": "adversary"}, "no adversary_"),
        ({"agent_ids": "no"}, "`agent_ids` must be true or false, got 'no'"),
        ({"monitor": "no"}, "`monitor` must be true or false"),
        ({"seed": -1}, "`seed` must be None or an integer >= 0, got -1"),
        ({"seed": 1.5}, "`seed`"),
    ],
)
def test_bad_parameters(kwargs, match):
    kwargs = dict(kwargs)
    n_envs = kwargs.pop("n_envs", 1)
    with pytest.raises(ValueError, match=match):
        sb3_robust_cl.make_vec_env("simple_spread_v3", n_envs, **kwargs)


def test_later_resets_continue_the_seeded_streams(spread):
    a, b = spread(2, seed=21, noise={"obs": 0.3}), spread(2, seed=21, noise={"obs": 0.3})
    for _ in range(3):
        assert np.array_equal(a.reset(), b.reset())
        assert np.array_equal(positions(a), positions(b))


@pytest.mark.parametrize(
    "game, radius",
    [("simple_spread_v3", 0.20), ("simple_push_v3", 0.10), ("simple_adversary_v3", 0.23)],
)
def test_goal_distance_is_the_sum_of_entity_sizes(game, radius):
    venv = sb3_robust_cl.make_vec_env(game, 1, seed=0)
    venv.reset()
    state = venv.world_state()
    spec = sb3_robust_cl.get_game(game)
    good = np.flatnonzero(~state.is_adversary)
    if game == "simple_spread_v3":
        targets = state.landmark_pos[0]
    else:
        targets = state.landmark_pos[0, state.goal[:1]]

    def place(offset):
        state.agent_pos[0] = 5.0  # far from everything
        for agent, target in zip(good, targets):
            state.agent_pos[0, agent] = target + np.array([offset, 0.0])

    place(radius - 0.005)
    assert spec.goal_met(state).tolist() == [True]
    place(radius + 0.005)
    assert spec.goal_met(state).tolist() == [False]
    if game != "simple_spread_v3":
        # the adversary on the goal, every good agent away: not the good team's success
        adversary = np.flatnonzero(state.is_adversary)
        state.agent_pos[0] = 5.0
        state.agent_pos[0, adversary] = targets[0]
        assert spec.goal_met(state).tolist() == [False]


BACKENDS = ["batched", "pettingzoo"]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("game", list(GAME_SHAPES))
def test_vec_env_contract_on_both_backends(game, backend):
    n_agents, obs_dim = GAME_SHAPES[game]
    venv = sb3_robust_cl.make_vec_env(game, 2, seed=0, max_cycles=6, backend=backend)
    obs = venv.reset()
    assert obs.shape == (2 * n_agents, obs_dim) and obs.dtype == np.float32
    assert venv.get_attr("max_cycles") == [6] * venv.num_envs
    venv.set_attr("max_cycles", 4)  # takes effect at once: this episode ends after 4 steps
    rng = np.random.default_rng(0)
    for step in range(1, 5):
        _, rewards, dones, infos = venv.step(random_actions(venv, rng))
        assert dones.all() == (step == 4)
    assert rewards.dtype == np.float32
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (obs_dim,)
        assert {"is_success", "success_any", "success_held", "success_final"} <= set(info)
        assert "episode" in info  # VecMonitor on top
    for _ in range(4):
        _, _, dones, _ = venv.step(random_actions(venv, rng))
    assert dones.all()
    assert venv.render("rgb_array").shape == (700, 700, 3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_vecnormalize_and_framestack_on_top(backend):
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    venv = sb3_robust_cl.make_vec_env("simple_spread_v3", 2, seed=0, backend=backend)
    stacked = VecFrameStack(VecNormalize(venv), n_stack=3)
    obs = stacked.reset()
    assert obs.shape == (6, 18 * 3)
    for _ in range(5):
        obs, _, _, _ = stacked.step(np.zeros(6, dtype=np.int64))
    assert np.isfinite(obs).all()


def test_unknown_backend_names_the_choices():
    with pytest.raises(ValueError, match="unknown backend 'jax'.*batched, pettingzoo"):
        sb3_robust_cl.make_vec_env("simple_spread_v3", 1, backend="jax")


def test_batched_engine_refuses_kwargs_it_does_not_have():
    with pytest.raises(ValueError, match=r"\['curriculum'\].*backend='pettingzoo'"):
        sb3_robust_cl.make_vec_env("simple_spread_v3", 1, curriculum=True)
    # mpe2 itself takes it
    sb3_robust_cl.make_vec_env("simple_spread_v3", 1, backend="pettingzoo", curriculum=True)


def test_a_game_the_engine_does_not_have_points_to_a_factory():
    with pytest.raises(ValueError, match="unknown game 'simple_tag_v3'.*factory"):
        sb3_robust_cl.make_vec_env("simple_tag_v3", 1, backend="batched")


def test_a_users_own_pettingzoo_game_through_a_factory():
    from stable_baselines3 import PPO

    from sb3_robust_cl.envs.games.mpe2_versions import import_game

    simple_tag = import_game("simple_tag_v4")  # the installed release's tag (v3 on mpe2 1.1)

    def tag():
        return simple_tag.parallel_env(max_cycles=5)

    venv = sb3_robust_cl.make_vec_env(tag, 2, seed=3, noise={"obs": 0.1})
    again = sb3_robust_cl.make_vec_env(tag, 2, seed=3, noise={"obs": 0.1})
    n_agents = 4  # three adversaries, one good agent
    assert venv.num_envs == 2 * n_agents
    obs = venv.reset()
    assert np.array_equal(obs, again.reset())
    assert obs.shape == (8, 16 + 2)  # padded to the adversaries' 16, plus the role indicator
    assert venv.obs_feature_mask[3].sum() == 14  # the good agent's own features
    for _ in range(5):
        actions = np.arange(8) % 5
        obs, rewards, dones, infos = venv.step(actions)
        obs2, rewards2, _, _ = again.step(actions)
        assert np.array_equal(obs, obs2) and np.array_equal(rewards, rewards2)
        assert all("true_reward" in info for info in infos)
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=16,
        batch_size=32,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [8]},
        device="cpu",
    )
    model.learn(64)
    assert model.num_timesteps >= 64


def test_a_users_own_v4_spread_through_a_factory_matches_the_engine():
    """mpe2 1.2's renamed spread, handed over as a user's own game, is the built-in game."""
    from sb3_robust_cl.envs.games.mpe2_versions import import_game

    spread = import_game("simple_spread_v4")
    own = sb3_robust_cl.make_vec_env(
        lambda: spread.parallel_env(N=2, max_cycles=6), 2, seed=5, monitor=False
    )
    built_in = sb3_robust_cl.make_vec_env(
        "simple_spread_v4", 2, seed=5, N=2, max_cycles=6, monitor=False, noise_kinds=()
    )
    assert own.num_envs == built_in.num_envs == 4
    obs_own, obs_built_in = own.reset(), built_in.reset()
    assert np.array_equal(obs_own[:, : obs_built_in.shape[1]], obs_built_in)
    for _ in range(6):
        actions = np.arange(4) % 5
        out_own, out_built_in = own.step(actions), built_in.step(actions)
        assert np.array_equal(out_own[1], out_built_in[1])
    assert out_own[2].all() and out_built_in[2].all()


def _layout(agents, landmarks):
    from sb3_robust_cl.envs.games.state import WorldState

    n, m = len(agents), len(landmarks)
    return WorldState(
        agent_pos=np.array([agents], dtype=float),
        agent_vel=np.zeros((1, n, 2)),
        landmark_pos=np.array([landmarks], dtype=float),
        goal=np.array([-1]),
        agent_size=np.full(n, 0.15),
        landmark_size=np.full(m, 0.05),
        is_adversary=np.zeros(n, dtype=bool),
    )


@pytest.mark.parametrize(
    "agents, landmarks, covered, occupied",
    [
        # one agent between two close landmarks covers both; the other agent is far away
        ([[0.0, 0.0], [3.0, 3.0]], [[0.1, 0.0], [-0.1, 0.0]], True, False),
        # two agents, one on each landmark
        ([[0.1, 0.0], [-0.1, 0.05]], [[0.1, 0.0], [-0.1, 0.0]], True, True),
        # both agents near landmark 0 only: landmark 1 has nobody
        ([[0.0, 0.0], [0.05, 0.0]], [[0.0, 0.1], [2.0, 2.0]], False, False),
        # three agents, three landmarks: a matching exists only through a non-greedy pairing
        # (agent 0 is nearest landmark 0 but must take landmark 1, which only it reaches)
        (
            [[0.0, 0.0], [0.25, 0.0], [2.0, 2.0]],
            [[0.1, 0.0], [-0.15, 0.0], [2.0, 2.1]],
            True,
            True,
        ),
        ([[0.0, 0.0], [3.0, 0.0], [2.0, 2.0]], [[0.1, 0.0], [-0.15, 0.0], [2.0, 2.1]], True, False),
    ],
)
def test_navigation_needs_distinct_agents_on_the_landmarks(agents, landmarks, covered, occupied):
    from sb3_robust_cl.envs.games.success import spread_covered, spread_occupied

    state = _layout(agents, landmarks)
    assert spread_covered(state).tolist() == [covered]
    assert spread_occupied(state).tolist() == [occupied]
    assert sb3_robust_cl.get_game("cn").goal_met(state).tolist() == [occupied]


def test_numpy_numbers_are_numbers():
    """Levels, copies and seeds that come out of numpy (np.float32, np.int64) are accepted as
    the numbers they are, with the same run as their Python twins."""
    kwargs = {"max_cycles": 4, "noise": {"obs": 0.2, "reward": 1}}
    plain = sb3_robust_cl.make_vec_env("simple_spread_v3", 2, seed=3, **kwargs)
    numpy_kwargs = {
        "max_cycles": np.int64(4),
        "noise": {"obs": np.float32(0.2), "reward": np.int64(1)},
    }
    numpy = sb3_robust_cl.make_vec_env(
        "simple_spread_v3", np.int64(2), seed=np.int64(3), **numpy_kwargs
    )
    assert np.array_equal(plain.reset(), numpy.reset())
    actions = np.arange(6) % 5
    assert np.array_equal(plain.step(actions)[1], numpy.step(actions)[1])


class _ImageGame(ParallelEnv):
    """A two-agent parallel game with image observations (2x2 pixels) of its own."""

    possible_agents = ["a", "b"]
    metadata = {"name": "image_game_v0", "is_parallelizable": True}
    render_mode = None

    def __init__(self):
        from gymnasium import spaces

        self.agents = list(self.possible_agents)
        self._obs = spaces.Box(0.0, 1.0, (2, 2), np.float32)
        self._act = spaces.Discrete(2)
        self._t = 0

    def observation_space(self, agent):
        return self._obs

    def action_space(self, agent):
        return self._act

    def _views(self):
        return {a: np.full((2, 2), self._t / 4, np.float32) for a in self.agents}

    def reset(self, seed=None, options=None):
        self.agents, self._t = list(self.possible_agents), 0
        return self._views(), {a: {} for a in self.agents}

    def step(self, actions):
        self._t += 1
        done = self._t >= 3
        views = self._views()
        rewards = {a: float(actions[a]) for a in self.agents}
        flags = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        if done:
            self.agents = []
        return views, rewards, flags, truncations, {a: {} for a in views}

    def render(self):
        return None

    def close(self):
        pass


def test_a_game_with_image_observations_runs_without_observation_noise():
    venv = sb3_robust_cl.make_vec_env(_ImageGame, 2, seed=0, noise={"reward": 1.0})
    assert venv.reset().shape == (4, 2, 2)
    assert [w.noise_kind for w in sb3_robust_cl.find_noise_wrappers(venv)] == ["reward"]
    _, rewards, _, _ = venv.step(np.ones(4, dtype=int))
    assert not np.array_equal(rewards, np.ones(4))  # the reward noise acts
    with pytest.raises(ValueError, match="observation noise needs flat Box observations"):
        sb3_robust_cl.make_vec_env(_ImageGame, 2, noise={"obs": 0.1})


def test_a_factory_refuses_what_only_the_mpe_games_have():
    from sb3_robust_cl.envs.games.mpe2_versions import import_game

    spread = import_game("simple_spread_v4")
    with pytest.raises(ValueError, match=r"max_cycles=5 act on the MPE games only"):
        sb3_robust_cl.make_vec_env(lambda: spread.parallel_env(), 1, max_cycles=5)
    with pytest.raises(ValueError, match=r"success_rule='any', hold_steps=3 act"):
        sb3_robust_cl.make_vec_env(
            lambda: spread.parallel_env(), 1, success_rule="any", hold_steps=3
        )
    with pytest.raises(ValueError, match="not a PettingZoo ParallelEnv.*aec_to_parallel"):
        sb3_robust_cl.make_vec_env(lambda: spread.env(), 1)  # the AEC form of the game


def test_evaluating_a_game_that_reports_no_success_says_so():
    from stable_baselines3 import PPO

    from sb3_robust_cl.run.episodes import evaluate_games

    venv = sb3_robust_cl.make_vec_env(_ImageGame, 1, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [4]})
    with pytest.warns(UserWarning, match=r"no episode's last info had `is_success`"):
        stats = evaluate_games(model, venv, 2)
    assert len(stats.success) == 2 and not stats.success.any()
    spread = sb3_robust_cl.make_vec_env("simple_spread_v3", 1, seed=0, max_cycles=3)
    model = PPO("MlpPolicy", spread, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [4]})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the MPE games report it: no warning
        evaluate_games(model, spread, 2)
