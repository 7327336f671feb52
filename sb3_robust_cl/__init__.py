"""sb3-robust-cl: robust multi-agent policies under reward, observation, action and dynamics
noise (the kinds of :mod:`sb3_robust_cl.noise.registry`).

The MPE games as shared-policy SB3 VecEnvs with truncated-normal noise wrappers, and the
lookahead curriculum of Agrawal et al. (2023) as a reusable SB3 callback (``sb3_cl_callbacks``).
"""

from sb3_robust_cl._lazy import lazy_exports

#: each name and its module, imported on first use (nothing heavy on ``import``)
_EXPORTS = {
    "make_vec_env": "sb3_robust_cl.envs.build",
    "GAMES": "sb3_robust_cl.envs.games",
    "get_game": "sb3_robust_cl.envs.games",
    "resolve_game": "sb3_robust_cl.envs.games",
    "parse_noise": "sb3_robust_cl.noise.levels",
    "VecActionNoise": "sb3_robust_cl.noise.wrappers",
    "VecDynamicsNoise": "sb3_robust_cl.noise.wrappers",
    "VecObservationNoise": "sb3_robust_cl.noise.wrappers",
    "VecRewardNoise": "sb3_robust_cl.noise.wrappers",
    "find_noise_wrappers": "sb3_robust_cl.noise.wrappers",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)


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
