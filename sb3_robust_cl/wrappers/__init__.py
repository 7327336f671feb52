"""Truncated-normal noise on observations, actions and rewards, as SB3 ``VecEnvWrapper``s.

Each wrapper has a ``noise_kind`` (``"obs"``, ``"action"``, ``"reward"``) and a ``std`` that
can be set while training runs; the curriculum callback finds them by walking the chain.
"""

from sb3_robust_cl.wrappers.action import VecActionNoise
from sb3_robust_cl.wrappers.base import NOISE_KINDS, VecNoiseWrapper, find_noise_wrappers
from sb3_robust_cl.wrappers.observation import VecObservationNoise
from sb3_robust_cl.wrappers.reward import VecRewardNoise

NOISE_WRAPPERS = {
    cls.noise_kind: cls for cls in (VecObservationNoise, VecActionNoise, VecRewardNoise)
}

__all__ = [
    "NOISE_KINDS",
    "NOISE_WRAPPERS",
    "VecActionNoise",
    "VecNoiseWrapper",
    "VecObservationNoise",
    "VecRewardNoise",
    "find_noise_wrappers",
]
