"""Truncated-normal noise as SB3 ``VecEnvWrapper``s, one file per kind.

Each wrapper has a ``noise_kind`` and a ``std`` (its level) that can be set while training
runs; the curriculum finds them by walking the chain. Which kinds exist, and where each sits
in the stack, is the registry's business (:mod:`sb3_robust_cl.noise.registry`).
"""

from sb3_robust_cl.noise.wrappers.action import VecActionNoise
from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper, find_noise_wrappers
from sb3_robust_cl.noise.wrappers.dynamics import VecDynamicsNoise
from sb3_robust_cl.noise.wrappers.observation import VecObservationNoise
from sb3_robust_cl.noise.wrappers.reward import VecRewardNoise

__all__ = [
    "VecActionNoise",
    "VecDynamicsNoise",
    "VecNoiseWrapper",
    "VecObservationNoise",
    "VecRewardNoise",
    "find_noise_wrappers",
]
