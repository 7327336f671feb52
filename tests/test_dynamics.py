"""The batched engine's per-copy, per-agent mass and control-gain factors."""

import numpy as np
import pytest

import sb3_robust_cl


def test_the_engine_keeps_its_factors_through_a_reset_and_refuses_bad_ones():
    venv = sb3_robust_cl.make_vec_env("cn", 3, seed=7, noise_kinds=())
    engine = venv.unwrapped.engine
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


def test_a_heavier_agent_moves_less_and_a_stronger_one_more():
    """From rest, one step of +x (no contacts in deception): the velocity change is
    ``gain / mass`` times the unperturbed one (0.5 = force 5 * dt 0.1)."""
    venv = sb3_robust_cl.make_vec_env("pd", 40, seed=7, noise_kinds=())
    engine = venv.unwrapped.engine
    venv.reset()
    m = np.random.default_rng(0).uniform(0.5, 1.5, (40, 3, 2))
    engine.set_dynamics(np.arange(40), m[..., 0], m[..., 1])
    venv.step(np.full(venv.num_envs, 2))  # discrete 2 = +x
    vel = venv.world_state().agent_vel
    assert np.allclose(vel[..., 0], 0.5 * m[..., 1] / m[..., 0], rtol=1e-12, atol=0)
    assert (vel[..., 1] == 0).all()
