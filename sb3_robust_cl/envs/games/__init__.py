"""The game side: the three MPE games (specs, goal conditions, success rules), the batched
engine that steps many copies at once, and the SB3 VecEnvs of both backends
(``batched`` and ``pettingzoo``)."""

from sb3_robust_cl.envs.games.batched_vec_env import BatchedMPEVecEnv
from sb3_robust_cl.envs.games.engine import ENGINES, BatchedMPE
from sb3_robust_cl.envs.games.pettingzoo_vec_env import MultiAgentVecEnv
from sb3_robust_cl.envs.games.shared_vec_env import SharedPolicyVecEnv
from sb3_robust_cl.envs.games.specs import GAMES, GameSpec, get_game, resolve_game
from sb3_robust_cl.envs.games.state import WorldState
from sb3_robust_cl.envs.games.success import SUCCESS_RULES, SuccessTracker, check_success_rule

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
