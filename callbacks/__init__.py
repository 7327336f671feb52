"""Reusable Stable-Baselines3 callbacks for curriculum learning (lookahead, ramp, your own).

Importable on its own (``import sb3_cl_callbacks``): it depends only on
stable-baselines3, gymnasium and numpy. Its modules, one concept each: ``curriculum`` (the
callback), ``schedule`` / ``ramp`` / ``protocol`` / ``registry`` (the schedules it runs),
``evaluation`` (its default success evaluation), ``vec_chain`` (the VecEnv chain walker and the
level setters), ``state_file`` and ``persist`` (what it saves and reads back), ``checkpoint``.
"""

from .checkpoint import PeriodicCheckpointCallback
from .curriculum import (
    LATEST_MODEL_FILE,
    STATE_FILE,
    CurriculumCallback,
    LookaheadCurriculumCallback,
)
from .evaluation import evaluate_success_rate, group_rows, run_episodes
from .persist import (
    load_vecnormalize,
    load_weights,
    save_model,
    save_vecnormalize,
    vecnormalize_path,
)
from .protocol import (
    OUTCOMES,
    Schedule,
    SupportsConfirmation,
    SupportsProbes,
    SupportsTimesteps,
    missing_members,
)
from .ramp import KindRamp, LinearRampSchedule
from .registry import SCHEDULES, schedule_class
from .schedule import EVENTS, CurriculumSchedule, KindSchedule
from .vec_chain import find_level_holders, nearest_attr, resolve_setter, walk_vec_env

__all__ = [
    "EVENTS",
    "LATEST_MODEL_FILE",
    "OUTCOMES",
    "SCHEDULES",
    "STATE_FILE",
    "CurriculumSchedule",
    "KindRamp",
    "KindSchedule",
    "LinearRampSchedule",
    "CurriculumCallback",
    "LookaheadCurriculumCallback",
    "PeriodicCheckpointCallback",
    "Schedule",
    "SupportsConfirmation",
    "SupportsProbes",
    "SupportsTimesteps",
    "evaluate_success_rate",
    "group_rows",
    "run_episodes",
    "find_level_holders",
    "load_vecnormalize",
    "load_weights",
    "missing_members",
    "resolve_setter",
    "save_model",
    "save_vecnormalize",
    "schedule_class",
    "vecnormalize_path",
    "nearest_attr",
    "walk_vec_env",
]
