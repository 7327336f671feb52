"""The batched engine against mpe2 itself: same seed and same actions give the same world,
value for value (exact equality, no tolerance), over several episodes."""

import numpy as np
import pytest

import sb3_robust_cl
from sb3_robust_cl.envs.games.scripted import spread_assignment_actions

CASES = [
    ("simple_spread_v3", {"N": 2}),
    ("simple_spread_v3", {}),
    ("simple_spread_v3", {"N": 4}),
    ("simple_spread_v3", {"N": 5, "local_ratio": 0.2}),
    ("simple_spread_v3", {"agent_ids": True}),
    ("simple_push_v3", {}),
    ("simple_adversary_v3", {}),
    ("simple_adversary_v3", {"N": 3, "agent_ids": True}),
]


def pair(game, n_envs=3, **kwargs):
    kwargs = {"seed": 7, "max_cycles": 25, "monitor": False, "noise_kinds": (), **kwargs}
    return (
        sb3_robust_cl.make_vec_env(game, n_envs, backend="batched", **kwargs),
        sb3_robust_cl.make_vec_env(game, n_envs, backend="pettingzoo", **kwargs),
    )


def assert_same_step(a, b, step):
    (oa, ra, da, ia), (ob, rb, db, ib) = a, b
    assert np.array_equal(oa, ob), f"observations differ at step {step}"
    assert oa.dtype == ob.dtype == np.float32
    assert np.array_equal(ra, rb), f"rewards differ at step {step}"
    assert np.array_equal(da, db), f"ends differ at step {step}"
    for row, (x, y) in enumerate(zip(ia, ib)):
        assert set(x) == set(y), f"info keys of sub-env {row} differ at step {step}"
        for key in x:
            assert np.array_equal(x[key], y[key]), f"info[{key!r}] of {row} at step {step}"


def action_stream(kind, num_envs, steps, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        if kind == "discrete":
            yield rng.integers(0, 5, num_envs)
        elif kind == "continuous":
            yield rng.uniform(0, 1, (num_envs, 5)).astype(np.float32)
        else:  # float64 rows outside [0, 1], as action noise makes them
            yield rng.normal(0.5, 1.0, (num_envs, 5))


@pytest.mark.parametrize("game, kwargs", CASES)
@pytest.mark.parametrize("kind", ["discrete", "continuous", "float64_unclipped"])
def test_same_seed_same_world_on_both_backends(game, kwargs, kind):
    batched, reference = pair(game, continuous_actions=kind == "continuous", **kwargs)
    assert np.array_equal(batched.reset(), reference.reset())
    ends = 0
    for step, actions in enumerate(action_stream(kind, batched.num_envs, 80)):
        out_a, out_b = batched.step(actions), reference.step(actions)
        assert_same_step(out_a, out_b, step)
        ends += int(out_a[2].all())
        sa, sb = batched.world_state(), reference.world_state()
        for name in ("agent_pos", "agent_vel", "landmark_pos", "goal"):
            assert np.array_equal(getattr(sa, name), getattr(sb, name)), (name, step)
    assert ends == 3  # three episodes ended and reset on both


def test_contacts_happen_and_match():
    """Agents pushed together: the soft contact forces (the hard part) are exercised."""
    batched, reference = pair("simple_spread_v3", n_envs=4, N=5)
    batched.reset(), reference.reset()
    contacts = 0
    for step in range(60):
        state = batched.world_state()
        # every agent heads for the copy's centre of mass: they crowd and collide
        centre = state.agent_pos.mean(axis=1, keepdims=True)
        offset = (centre - state.agent_pos).reshape(-1, 2)
        actions = np.where(np.abs(offset[:, 0]) > np.abs(offset[:, 1]), 1, 3)
        actions = actions + (offset[np.arange(len(offset)), (actions == 3).astype(int)] > 0)
        assert_same_step(batched.step(actions), reference.step(actions), step)
        pos = batched.world_state().agent_pos
        dist = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
        contacts += int(((dist < 0.3) & (dist > 0)).sum() // 2)
    assert contacts > 100


def test_termination_on_success_matches():
    batched, reference = pair("simple_spread_v3", n_envs=4, terminate_on_success=True)
    batched.reset(), reference.reset()
    terminated = 0
    for step in range(100):
        actions = spread_assignment_actions(reference)
        assert np.array_equal(actions, spread_assignment_actions(batched))
        out_a, out_b = batched.step(actions), reference.step(actions)
        assert_same_step(out_a, out_b, step)
        terminated += sum(
            1
            for i in range(0, batched.num_envs, 3)
            if out_a[3][i].get("TimeLimit.truncated") is False
        )
    assert terminated >= 2  # copies ended early by capture, at different steps


@pytest.mark.parametrize("game", ["simple_spread_v3", "simple_push_v3", "simple_adversary_v3"])
def test_render_draws_the_same_world(game):
    batched, reference = pair(game, n_envs=2)
    batched.reset(), reference.reset()
    for actions in action_stream("discrete", batched.num_envs, 5):
        batched.step(actions), reference.step(actions)
    image = batched.render("rgb_array")
    assert image.shape == (700, 700, 3) and image.dtype == np.uint8
    assert np.array_equal(image, reference.render("rgb_array"))
    assert (image < 250).any()  # something is drawn on the white background


def test_success_on_the_last_cycle_ends_the_same_on_both_backends():
    """Copies whose capture falls exactly on the last cycle: a termination under mpe2 1.2, a
    truncation under 1.1; the engine follows the installed mpe2, value for value."""
    from sb3_robust_cl.envs.games.mpe2_versions import check_mpe2

    def run(max_cycles):
        """Per copy (N=1: one agent each), the step of its first end and, at ``max_cycles``,
        whether that step's end was a truncation."""
        batched, reference = pair(
            "simple_spread_v3", n_envs=6, N=1, max_cycles=max_cycles, terminate_on_success=True
        )
        batched.reset(), reference.reset()
        ends = np.full(6, -1)
        for step in range(1, max_cycles + 1):
            actions = spread_assignment_actions(reference)
            out_a, out_b = batched.step(actions), reference.step(actions)
            assert_same_step(out_a, out_b, step)
            ends[out_a[2] & (ends < 0)] = step
        truncated = np.array([info.get("TimeLimit.truncated") for info in out_a[3]])
        return ends, truncated

    ends, _ = run(60)
    assert (ends > 0).all() and (ends < 60).all()  # every copy captures its landmark early
    last = int(ends.min())
    _, truncated = run(last)
    at_last = ends == last  # these copies capture exactly on the last cycle
    assert at_last.any() and not at_last.all()
    assert (truncated[at_last] == (check_mpe2() < (1, 2))).all()  # 1.1: the time limit wins
    assert truncated[~at_last].all()  # the others run out of time
