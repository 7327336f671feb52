"""The dynamics noise kind: each episode, the masked agents' mass and control gain are scaled
by ``max(1 + x, floor)``, ``x`` truncated normal at the copy's level, in the batched engine."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from tbparse import SummaryReader

import sb3_robust_cl
from sb3_robust_cl import find_noise_wrappers
from sb3_robust_cl.cli import main
from sb3_robust_cl.envs.games.scripted import spread_assignment_actions
from sb3_robust_cl.noise.registry import NOISE_KINDS, get_kind
from sb3_robust_cl.noise.sampling import truncated_normal_std
from sb3_robust_cl.noise.wrappers.dynamics import VecDynamicsNoise

WITHOUT = tuple(k for k in NOISE_KINDS if k != "dynamics")
NOISE_MD = Path(__file__).resolve().parents[1] / "docs" / "noise.md"


def make(game="cn", n_envs=3, **kwargs):
    kwargs = {"seed": 7, "max_cycles": 25, **kwargs}
    return sb3_robust_cl.make_vec_env(game, n_envs, **kwargs)


def dynamics_of(venv) -> VecDynamicsNoise:
    (wrapper,) = find_noise_wrappers(venv, "dynamics")
    return wrapper


def rollout(venv, steps, seed=0):
    rng = np.random.default_rng(seed)
    out = [venv.reset().copy()]
    rewards, worlds = [], []
    for _ in range(steps):
        obs, rew, dones, _ = venv.step(rng.integers(0, 5, venv.num_envs))
        out.append(obs.copy())
        rewards.append(rew.copy())
        worlds.append(venv.world_state().agent_vel.copy())
    return np.array(out), np.array(rewards), np.array(worlds)


# --- level 0, and the other kinds' streams ----------------------------------------------------
@pytest.mark.parametrize("game, kwargs", [("cn", {}), ("cn", {"N": 5}), ("ka", {}), ("pd", {})])
def test_level_0_is_bit_identical_to_no_dynamics_wrapper(game, kwargs):
    """Over 300 steps (12 episodes, auto-resets) and an explicit reset, with every other kind
    active: the same observations, rewards and velocities, value for value."""
    others = {"obs": 0.3, "action": 0.5, "reward": 2.0}
    with_kind = make(game, noise={**others, "dynamics": 0.0}, **kwargs)
    without = make(game, noise=others, noise_kinds=WITHOUT, **kwargs)
    assert dynamics_of(with_kind).std == 0.0 and not find_noise_wrappers(without, "dynamics")
    for a, b in zip(rollout(with_kind, 300), rollout(without, 300)):
        assert np.array_equal(a, b)
    for a, b in zip(rollout(with_kind, 30, seed=1), rollout(without, 30, seed=1)):
        assert np.array_equal(a, b)
    assert (dynamics_of(with_kind).multipliers == 1.0).all()


def test_dynamics_leaves_the_other_kinds_noise_streams_as_they_were():
    """The dynamics wrapper draws from a stream of its own: at level 0.4 the other wrappers'
    generators have drawn exactly what they draw without it."""
    others = {"obs": 0.3, "action": 0.5, "reward": 2.0}
    a = make(noise={**others, "dynamics": 0.4})
    b = make(noise=others, noise_kinds=WITHOUT)
    rollout(a, 60), rollout(b, 60)
    for kind in WITHOUT:
        (wa,), (wb,) = find_noise_wrappers(a, kind), find_noise_wrappers(b, kind)
        assert wa.rng.bit_generator.state == wb.rng.bit_generator.state, kind
        assert wa._stream._next == wb._stream._next, kind
    assert not (dynamics_of(a).multipliers == 1.0).any()


# --- the draws ------------------------------------------------------------------------------
def test_multipliers_have_the_truncated_normal_statistics():
    level = 0.2
    venv = make(n_envs=2000, noise={"dynamics": level}, seed=0)
    venv.reset()
    m = dynamics_of(venv).multipliers  # (2000, 3, 2)
    assert m.shape == (2000, 3, 2)
    x = (m - 1).reshape(-1)
    assert abs(x.mean()) < 0.005
    assert x.std() == pytest.approx(truncated_normal_std(2.0) * level, rel=0.03)
    assert x.std() == pytest.approx(0.8796 * level, rel=0.03)
    assert np.abs(x).max() <= 2 * level + 1e-12 and np.abs(x).max() > 1.9 * level
    assert stats.kstest(x / level, stats.truncnorm(-2, 2).cdf).pvalue > 0.01
    # per copy and per agent, mass and gain independently: hardly two values alike (the draws
    # are float32, so among 12,000 a coincidence or two is expected), no correlation
    assert len(np.unique(m)) >= m.size - 10
    assert abs(np.corrcoef(m[..., 0].ravel(), m[..., 1].ravel())[0, 1]) < 0.05
    assert abs(np.corrcoef(m[:, 0, 0], m[:, 1, 0])[0, 1]) < 0.05
    engine = venv.unwrapped.engine  # the engine's own arrays hold them
    assert np.array_equal(engine.mass_scale, m[..., 0])
    assert np.array_equal(engine.gain_scale, m[..., 1])


def test_the_floor_keeps_every_multiplier_positive():
    venv = make(n_envs=500, noise={"dynamics": 0.8}, seed=0)  # 1 + x spans [-0.6, 2.6]
    venv.reset()
    m = dynamics_of(venv).multipliers
    assert m.min() == 0.1 and (m == 0.1).mean() > 0.05
    assert m.max() <= 1 + 2 * 0.8
    low = VecDynamicsNoise(make(n_envs=500, noise_kinds=()), 0.8, floor=0.5, seed=0)
    low.reset()
    assert low.multipliers.min() == 0.5


def test_new_multipliers_at_each_episode_start_only_for_the_copies_that_ended():
    """Copies end at different steps (terminate_on_success): only an ended copy gets new
    factors, and they hold for its whole episode."""
    venv = make(n_envs=6, noise={"dynamics": 0.3}, max_cycles=40, terminate_on_success=True)
    wrapper = dynamics_of(venv)
    venv.reset()
    before = wrapper.multipliers.copy()
    ended_at, n = [], 3
    for step in range(80):
        _, _, dones, _ = venv.step(spread_assignment_actions(venv))
        now = wrapper.multipliers
        ended = dones.reshape(-1, n)[:, 0]
        assert np.array_equal(now[~ended], before[~ended]), step  # same episode, same physics
        assert not np.isin(now[ended], before).any(), step  # every factor of an ended copy new
        ended_at.append(ended)
        before = now.copy()
    ended_at = np.array(ended_at)
    assert (ended_at.any(axis=1) & ~ended_at.all(axis=1)).sum() >= 2  # copies apart, twice
    first = before.copy()
    venv.reset()  # an explicit reset draws for every copy
    assert not np.isin(wrapper.multipliers, first).any()


@pytest.mark.parametrize(
    "game, agents, perturbed",
    [
        ("ka", "default", [False, True]),  # keep-away: the good agent only
        ("pd", "default", [False, True, True]),  # deception: the good agents only
        ("ka", "adversary", [True, False]),
        ("cn", "default", [True, True, True]),
    ],
)
def test_only_the_masked_agents_are_perturbed(game, agents, perturbed):
    venv = make(game, n_envs=50, noise={"dynamics": 0.3}, noise_agents=agents, max_cycles=5)
    wrapper = dynamics_of(venv)
    venv.reset()
    for _ in range(12):  # over auto-resets too
        m = wrapper.multipliers
        perturbed = np.asarray(perturbed)
        assert (m[:, ~perturbed] == 1.0).all()
        assert (m[:, perturbed] != 1.0).all()
        venv.step(np.zeros(venv.num_envs, dtype=int))


def test_a_level_range_draws_a_level_per_copy_at_each_episode_start():
    venv = make(n_envs=400, noise={"dynamics": (0.0, 0.4)}, max_cycles=5, seed=1)
    wrapper = dynamics_of(venv)
    venv.reset()
    scaled, levels = [], []
    for _ in range(15):
        copy_levels = wrapper.copy_levels.copy()
        x = wrapper.multipliers - 1
        assert (np.abs(x) <= 2 * copy_levels[:, None, None] + 1e-12).all()
        scaled.append(x / copy_levels[:, None, None])
        levels.append(copy_levels)
        _, _, dones, _ = venv.step(np.zeros(venv.num_envs, dtype=int))
        if not dones.any():
            assert np.array_equal(wrapper.copy_levels, copy_levels)
    levels = np.concatenate(levels)
    assert 0 <= levels.min() < 0.01 and 0.39 < levels.max() <= 0.4
    assert len(np.unique(levels)) == 3 * 400  # a level per copy, redrawn at the 2 resets
    # each copy's draws are at its own level: scaled back they are one unit truncated normal
    assert np.concatenate(scaled).std() == pytest.approx(truncated_normal_std(2.0), rel=0.03)


def test_the_same_seed_gives_the_same_draws():
    def draws(seed, reseed=None):
        venv = make(noise={"dynamics": 0.3}, max_cycles=5, seed=seed)
        if reseed is not None:
            venv.seed(reseed)
        venv.reset()
        out = [dynamics_of(venv).multipliers.copy()]
        for _ in range(12):
            venv.step(np.zeros(venv.num_envs, dtype=int))
            out.append(dynamics_of(venv).multipliers.copy())
        return np.array(out)

    assert np.array_equal(draws(3), draws(3))
    assert np.array_equal(draws(4, reseed=3), draws(3))
    assert not np.isin(draws(3), draws(5)).any()


# --- the physics ----------------------------------------------------------------------------
def test_a_heavier_agent_moves_less_and_a_stronger_one_more():
    """From rest, one step of +x (no contacts in deception): the velocity change is
    ``gain / mass`` times the unperturbed one (0.5 = force 5 * dt 0.1)."""
    venv = make("pd", n_envs=40, noise={"dynamics": 0.4}, noise_agents="all")
    venv.reset()
    m = dynamics_of(venv).multipliers
    venv.step(np.full(venv.num_envs, 2))  # discrete 2 = +x
    vel = venv.world_state().agent_vel
    assert np.allclose(vel[..., 0], 0.5 * m[..., 1] / m[..., 0], rtol=1e-12, atol=0)
    assert (vel[..., 1] == 0).all()
    assert len(np.unique(vel[..., 0].round(9))) == vel[..., 0].size  # every agent its own


def test_perturbed_physics_is_mpe2_with_the_agents_mass_and_accel_set():
    """mpe2 itself with ``agent.initial_mass = m`` and ``agent.accel = 5 g`` (set at each
    episode start) moves exactly as the batched engine does, contacts included."""
    kwargs = {"seed": 7, "max_cycles": 25, "monitor": False, "N": 4}
    batched = sb3_robust_cl.make_vec_env(
        "cn", 3, noise={"dynamics": 0.4}, noise_kinds=("dynamics",), **kwargs
    )
    reference = sb3_robust_cl.make_vec_env("cn", 3, backend="pettingzoo", noise_kinds=(), **kwargs)
    wrapper = dynamics_of(batched)

    def copy_parameters():
        for world, factors in zip(reference.worlds, wrapper.multipliers):
            for agent, (mass, gain) in zip(world.agents, factors):
                agent.initial_mass, agent.accel = 1.0 * mass, 5.0 * gain

    assert np.array_equal(batched.reset(), reference.reset())
    copy_parameters()
    contacts = 0
    for step in range(60):
        state = batched.world_state()
        centre = state.agent_pos.mean(axis=1, keepdims=True)  # crowd them: contacts
        offset = (centre - state.agent_pos).reshape(-1, 2)
        actions = np.where(np.abs(offset[:, 0]) > np.abs(offset[:, 1]), 1, 3)
        actions = actions + (offset[np.arange(len(offset)), (actions == 3).astype(int)] > 0)
        (oa, ra, da, _), (ob, rb, db, _) = batched.step(actions), reference.step(actions)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db), step
        sa, sb = batched.world_state(), reference.world_state()
        assert np.array_equal(sa.agent_pos, sb.agent_pos) and np.array_equal(
            sa.agent_vel, sb.agent_vel
        )
        copy_parameters()  # new factors after an auto-reset
        pos = sa.agent_pos
        dist = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
        contacts += int(((dist < 0.3) & (dist > 0)).sum() // 2)
    assert contacts > 50
    assert not (wrapper.multipliers == 1).any()


def test_the_engine_keeps_its_factors_through_a_reset_and_refuses_bad_ones():
    engine = make(noise_kinds=WITHOUT).unwrapped.engine
    assert (engine.mass_scale == 1).all() and (engine.gain_scale == 1).all()
    engine.set_dynamics([1], np.full((1, 3), 2.0), np.full((1, 3), 0.5))
    engine.reset_copies([0, 1, 2])
    assert (engine.mass_scale[1] == 2).all() and (engine.mass_scale[[0, 2]] == 1).all()
    for mass, gain, message in [
        (np.zeros((1, 3)), np.ones((1, 3)), "finite and > 0, got 0.0"),
        (np.ones((1, 3)), np.full((1, 3), np.nan), "finite and > 0, got nan"),
        (np.ones((1, 2)), np.ones((1, 3)), r"shape \(1, 3\)"),
    ]:
        with pytest.raises(ValueError, match=message):
            engine.set_dynamics([0], mass, gain)


# --- where it can and cannot act ------------------------------------------------------------
def test_the_registry_entry():
    kind = get_kind("dynamics")
    assert kind.wrapper is VecDynamicsNoise and kind.wrapper.noise_kind == "dynamics"
    assert kind.acts_at_evaluation and kind.may_probe and kind.backends == ("batched",)
    assert kind.stack_position < min(get_kind(k).stack_position for k in WITHOUT)  # innermost
    assert len({get_kind(k).wrapper._seed_offset for k in NOISE_KINDS}) == len(NOISE_KINDS)


@pytest.mark.parametrize(
    "build, message",
    [
        (
            lambda: make(backend="pettingzoo", noise={"dynamics": 0.2}),
            "dynamics noise needs the batched backend, not 'pettingzoo'",
        ),
        (lambda: make(noise={"dynamics": 1.5}), "the highest dynamics level is 1"),
        (lambda: make(noise={"dynamics": -0.1}), "must be a finite number >= 0"),
        (
            lambda: VecDynamicsNoise(make(backend="pettingzoo", noise_kinds=())),
            "needs the batched engine",
        ),
        (lambda: VecDynamicsNoise(make(noise_kinds=()), floor=0), r"`floor` must be .* \(0, 1\]"),
        (lambda: VecDynamicsNoise(make(noise_kinds=()), floor=1.5), r"`floor`"),
        (
            lambda: VecDynamicsNoise(make(noise_kinds=()), floor="low"),
            r"`floor` must be a number in \(0, 1\], got 'low'",
        ),
    ],
)
def test_bad_uses_are_one_line_value_errors(build, message):
    with pytest.raises(ValueError, match=message) as error:
        build()
    assert "\n" not in str(error.value)


def test_the_pettingzoo_backend_builds_without_the_kind_at_level_0():
    venv = make(backend="pettingzoo")
    assert not find_noise_wrappers(venv, "dynamics")
    assert {w.noise_kind for w in find_noise_wrappers(venv)} == set(WITHOUT)


# --- the CLI: fixed level, curriculum -------------------------------------------------------
CONF = """
simple_spread_v3:
  n_envs: 4
  n_timesteps: {steps}
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 25
  batch_size: 50
  n_epochs: 1
  env_kwargs: {{N: 1, max_cycles: 10, success_rule: any}}
  curriculum:
    kinds:
      dynamics: {{step: 0.1, limit: 0.3}}
    threshold: 0.099
    eval_freq: 200
    n_eval_episodes: 20
    probe_episodes: 20
    patience: 2
"""


def train(tmp_path, steps, *args):
    conf = tmp_path / "dyn.yml"
    conf.write_text(CONF.format(steps=steps))
    logs, tb = tmp_path / "logs", tmp_path / "tb"
    argv = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "-tb", str(tb)]
    code = main([*argv, *args, "--seed", "0", "--eval-freq", "-1", "--verbose", "0"])
    scalars = SummaryReader(str(tb / "simple_spread_v3")).scalars
    return code, logs / "ppo" / "simple_spread_v3_1", scalars


def test_train_with_a_fixed_dynamics_level(tmp_path):
    code, run, scalars = train(tmp_path, 200, "--noise", "dynamics=0.2")
    assert code == 0 and (run / "simple_spread_v3.zip").is_file()
    assert "noise: {dynamics: 0.2}" in (run / "simple_spread_v3" / "config.yml").read_text()
    logged = scalars[scalars.tag == "noise/dynamics"].value.to_numpy()
    assert len(logged) >= 1 and np.allclose(logged, 0.2)


@pytest.mark.parametrize("skip", ["--skip-ahead", "--no-skip-ahead"])
def test_the_curriculum_raises_the_dynamics_level(tmp_path, skip):
    """SkipAhead probes the kind (it acts at evaluation) on the way to the limit, where the
    run ends; without it the level is raised step by step and trained at. (Whether a tiny
    model's probe passes is chance: the test asks that the probes ran, not how they ended.)"""
    code, run, scalars = train(tmp_path, 1600, "--curriculum", "dynamics", skip)
    assert code == 0
    state = json.loads((run / "curriculum" / "curriculum_state.json").read_text())
    history = state["schedule"]["state"]["history"]
    events = {e["event"] for e in history if e["levels"]["dynamics"] > 0}
    assert bool(events & {"probe_passed", "probe_failed"}) == (skip == "--skip-ahead")
    assert skip == "--skip-ahead" or "raised" in events
    assert [e for e in history if e["event"] == "done"][0]["levels"] == {"dynamics": 0.3}
    logged = scalars[scalars.tag == "noise/dynamics"].value.to_numpy()
    if skip == "--no-skip-ahead":  # trained at every raised level, up to the limit
        assert set(logged.round(6)) == {0.0, 0.1, 0.2, 0.3}


def test_the_docs_example_runs():
    (block,) = re.findall(r"```python\n(.*?)```", NOISE_MD.read_text(), re.S)
    namespace: dict = {}
    exec(compile(block, "docs/noise.md", "exec"), namespace)
    assert namespace["factors"].shape == (4, 2, 2)
    assert (namespace["factors"][:, 1] != 1).all()
    assert namespace["dynamics"].std == (0.0, 0.3)


def test_a_dynamics_curriculum_on_the_pettingzoo_backend_is_one_line_naming_the_backend(
    tmp_path, capsys
):
    from sb3_robust_cl.cli import main

    args = ["train", "--env", "cn", "--curriculum", "dynamics", "-f", str(tmp_path)]
    assert main([*args, "--env-kwargs", "backend:'pettingzoo'"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs the batched backend" in err, err


def test_back_at_level_0_each_copy_gets_ones_when_its_episode_ends_and_keeps_them():
    """A level set back to 0 leaves the running episodes' physics; each copy that ends then
    starts at factors 1 and keeps them; raised again, the next episodes draw."""
    venv = make(n_envs=6, noise={"dynamics": 0.3}, max_cycles=40, terminate_on_success=True)
    wrapper = dynamics_of(venv)
    venv.reset()
    drawn = wrapper.multipliers.copy()
    wrapper.std = 0.0
    ended_once = np.zeros(6, dtype=bool)
    for step in range(120):
        _, _, dones, _ = venv.step(spread_assignment_actions(venv))
        ended_once |= dones.reshape(-1, 3)[:, 0]
        now = wrapper.multipliers
        assert (now[ended_once] == 1).all(), step
        assert np.array_equal(now[~ended_once], drawn[~ended_once]), step
    assert ended_once.all()
    wrapper.std = 0.2  # active again: the next episodes draw
    for _ in range(40):
        venv.step(spread_assignment_actions(venv))
    assert not (wrapper.multipliers == 1).any()
