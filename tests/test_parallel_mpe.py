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
