"""sb3-robust-cl: robust multi-agent policies under reward, observation, action and dynamics
noise (the kinds of :mod:`sb3_robust_cl.noise.registry`).

The MPE games as shared-policy SB3 VecEnvs with truncated-normal noise wrappers, and the
lookahead curriculum of Agrawal et al. (2023) as a reusable SB3 callback (``sb3_cl_callbacks``).
"""

from sb3_robust_cl.envs.build import make_vec_env
from sb3_robust_cl.envs.games import GAMES, get_game, resolve_game
from sb3_robust_cl.noise.levels import parse_noise
from sb3_robust_cl.noise.wrappers import (
    VecActionNoise,
    VecDynamicsNoise,
    VecObservationNoise,
    VecRewardNoise,
    find_noise_wrappers,
)

__version__ = "0.1.0"

__all__ = [
    "GAMES",
    "VecActionNoise",
    "VecDynamicsNoise",
    "VecObservationNoise",
    "VecRewardNoise",
    "__version__",
    "find_noise_wrappers",
    "get_game",
    "make_vec_env",
    "parse_noise",
    "resolve_game",
]
