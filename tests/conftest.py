import pytest

import sb3_robust_cl


@pytest.fixture
def spread():
    """A small cooperative-navigation VecEnv factory."""

    def build(n_envs=2, **kwargs):
        return sb3_robust_cl.make_vec_env("simple_spread_v3", n_envs, **kwargs)

    return build


def positions(venv):
    """True positions of every agent of every copy, (copies, agents, 2)."""
    return venv.world_state().agent_pos
