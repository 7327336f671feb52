"""Reusable Stable-Baselines3 callbacks for curriculum learning (lookahead, ramp, your own).

Importable on its own (``import sb3_cl_callbacks``): it depends only on
stable-baselines3, gymnasium and numpy.
"""

from .checkpoint import PeriodicCheckpointCallback
from .lookahead import (
    LATEST_MODEL_FILE,
    STATE_FILE,
    LookaheadCurriculumCallback,
    evaluate_success_rate,
    find_level_holders,
    nearest_attr,
    resolve_setter,
    vecnormalize_path,
    walk_vec_env,
)
from .persist import load_vecnormalize, load_weights, save_model, save_vecnormalize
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
    "LookaheadCurriculumCallback",
    "PeriodicCheckpointCallback",
    "Schedule",
    "SupportsConfirmation",
    "SupportsProbes",
    "SupportsTimesteps",
    "evaluate_success_rate",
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
