"""DirectParallelMPE returns exactly what PettingZoo's aec_to_parallel returns, step by step."""

import numpy as np
import pytest
from pettingzoo.utils.conversions import aec_to_parallel
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from sb3_robust_cl.envs.games import GAMES, get_game
from sb3_robust_cl.envs.games.parallel_mpe import DirectParallelMPE


def assert_same(a, b, what):
    assert a.keys() == b.keys(), what
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert a[key].dtype == b[key].dtype, (what, key)
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{what} {key}")
        else:
            assert a[key] == b[key], (what, key, a[key], b[key])


@pytest.mark.parametrize("game", sorted(GAMES))
def test_direct_parallel_matches_aec_to_parallel(game):
    make = get_game(game).raw_env_fn()
    kwargs = dict(max_cycles=7, continuous_actions=True)
    reference = aec_to_parallel(OrderEnforcingWrapper(make(**kwargs)))
    direct = DirectParallelMPE(make(**kwargs))
    rng = np.random.default_rng(0)
    for episode in range(3):
        obs_a, info_a = reference.reset(seed=episode)
        obs_b, info_b = direct.reset(seed=episode)
        assert_same(obs_a, obs_b, "reset obs")
        assert_same(info_a, info_b, "reset info")
        steps = 0
        while reference.agents:
            assert direct.agents == reference.agents
            actions = {
                agent: rng.uniform(-0.5, 1.5, reference.action_space(agent).shape).astype(
                    np.float32
                )
                for agent in reference.agents
            }
            out_a = reference.step(dict(actions))
            out_b = direct.step(dict(actions))
            for name, a, b in zip(("obs", "reward", "term", "trunc", "info"), out_a, out_b):
                assert_same(dict(a), dict(b), f"{game} episode {episode} step {steps} {name}")
            steps += 1
        assert steps == 7 and direct.agents == []
        pos_a = [e.state.p_pos for e in reference.unwrapped.world.entities]
        pos_b = [e.state.p_pos for e in direct.unwrapped.world.entities]
        np.testing.assert_array_equal(np.array(pos_a), np.array(pos_b))


def test_bad_inputs_raise_clear_errors():
    make = get_game("simple_spread_v3").raw_env_fn()
    with pytest.raises(ValueError, match="not an mpe2 SimpleEnv"):
        DirectParallelMPE(aec_to_parallel(OrderEnforcingWrapper(make())))
    env = DirectParallelMPE(make(continuous_actions=True))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for agent\(s\) \['agent_1'"):
        env.step({"agent_0": np.zeros(5, np.float32)})


def _first_capture_step(make, seed):
    """The step at which the scripted assignment first captures every landmark (N=1)."""
    env = DirectParallelMPE(
        make(N=1, max_cycles=200, terminate_on_success=True, continuous_actions=True)
    )
    env.reset(seed=seed)
    for step in range(1, 201):
        _, _, term, trunc, _ = env.step({"agent_0": _towards_landmark(env)})
        if term["agent_0"]:
            return step
    raise AssertionError("the scripted agent never reached its landmark")


def _towards_landmark(env):
    world = env.unwrapped.world
    offset = world.landmarks[0].state.p_pos - world.agents[0].state.p_pos
    action = np.zeros(5, np.float32)
    action[[2, 4]] = np.clip(offset * 4, 0, 1)
    action[[1, 3]] = np.clip(-offset * 4, 0, 1)
    return action


def test_success_on_the_last_cycle_ends_as_the_installed_mpe2_says():
    """mpe2 1.2 made a success on the last cycle a termination (1.1: a truncation); the
    direct interface follows whichever mpe2 is installed, step for step with aec_to_parallel."""
    from sb3_robust_cl.envs.games.mpe2_versions import check_mpe2

    make = get_game("simple_spread_v4").raw_env_fn()
    last = _first_capture_step(make, seed=3)
    kwargs = dict(N=1, max_cycles=last, terminate_on_success=True, continuous_actions=True)
    reference = aec_to_parallel(OrderEnforcingWrapper(make(**kwargs)))
    direct = DirectParallelMPE(make(**kwargs))
    reference.reset(seed=3), direct.reset(seed=3)
    for step in range(last):
        action = _towards_landmark(direct)
        out_a, out_b = reference.step({"agent_0": action}), direct.step({"agent_0": action})
        for name, a, b in zip(("obs", "reward", "term", "trunc", "info"), out_a, out_b):
            assert_same(dict(a), dict(b), f"step {step} {name}")
    terminated, truncated = out_b[2]["agent_0"], out_b[3]["agent_0"]
    assert direct.agents == []
    assert (terminated, truncated) == ((True, False) if check_mpe2() >= (1, 2) else (False, True))
