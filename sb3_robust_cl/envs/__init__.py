"""The environment side: the games (``envs.games``: engine, specs, success rules) and
:func:`make_vec_env`, which stacks the noise wrappers on a game's shared-policy VecEnv."""

from sb3_robust_cl._lazy import lazy_exports

#: each name and its module, imported on first use (nothing heavy on ``import``)
_EXPORTS = {
    "BACKENDS": "sb3_robust_cl.envs.build",
    "make_vec_env": "sb3_robust_cl.envs.build",
    "noise_agent_mask": "sb3_robust_cl.envs.build",
    "parse_noise": "sb3_robust_cl.noise.levels",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)


__all__ = ["BACKENDS", "make_vec_env", "noise_agent_mask", "parse_noise"]
