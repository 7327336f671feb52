"""The environment side: the games (``envs.games``: engine, specs, success rules) and
:func:`make_vec_env`, which stacks the noise wrappers on a game's shared-policy VecEnv."""

from sb3_robust_cl.envs.build import BACKENDS, make_vec_env, noise_agent_mask
from sb3_robust_cl.noise.levels import parse_noise

__all__ = ["BACKENDS", "make_vec_env", "noise_agent_mask", "parse_noise"]
