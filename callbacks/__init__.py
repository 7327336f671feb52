"""Reusable Stable-Baselines3 callbacks for lookahead curriculum learning.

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
    resolve_setter,
    vecnormalize_path,
)
from .persist import load_vecnormalize, load_weights, save_model, save_vecnormalize
from .schedule import EVENTS, CurriculumSchedule, KindSchedule

__all__ = [
    "EVENTS",
    "LATEST_MODEL_FILE",
    "STATE_FILE",
    "CurriculumSchedule",
    "KindSchedule",
    "LookaheadCurriculumCallback",
    "PeriodicCheckpointCallback",
    "evaluate_success_rate",
    "find_level_holders",
    "load_vecnormalize",
    "load_weights",
    "resolve_setter",
    "save_model",
    "save_vecnormalize",
    "vecnormalize_path",
]
