"""The game side: the three MPE games (specs, goal conditions, success rules), the batched
engine that steps many copies at once, and the SB3 VecEnvs of both backends
(``batched`` and ``pettingzoo``)."""

from sb3_robust_cl._lazy import lazy_exports

#: each name and its module, imported on first use (nothing heavy on ``import``)
_EXPORTS = {
    "BatchedMPEVecEnv": "sb3_robust_cl.envs.games.batched_vec_env",
    "ENGINES": "sb3_robust_cl.envs.games.engine",
    "BatchedMPE": "sb3_robust_cl.envs.games.engine",
    "MultiAgentVecEnv": "sb3_robust_cl.envs.games.pettingzoo_vec_env",
    "SharedPolicyVecEnv": "sb3_robust_cl.envs.games.shared_vec_env",
    "GAMES": "sb3_robust_cl.envs.games.specs",
    "GameSpec": "sb3_robust_cl.envs.games.specs",
    "get_game": "sb3_robust_cl.envs.games.specs",
    "resolve_game": "sb3_robust_cl.envs.games.specs",
    "WorldState": "sb3_robust_cl.envs.games.state",
    "SUCCESS_RULES": "sb3_robust_cl.envs.games.success",
    "SuccessTracker": "sb3_robust_cl.envs.games.success",
    "check_success_rule": "sb3_robust_cl.envs.games.success",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)


__all__ = [
    "ENGINES",
    "GAMES",
    "SUCCESS_RULES",
    "BatchedMPE",
    "BatchedMPEVecEnv",
    "GameSpec",
    "MultiAgentVecEnv",
    "SharedPolicyVecEnv",
    "SuccessTracker",
    "WorldState",
    "check_success_rule",
    "get_game",
    "resolve_game",
]
