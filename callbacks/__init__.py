"""Reusable Stable-Baselines3 callbacks for lookahead curriculum learning.

Importable on its own (``import sb3_cl_callbacks``): it depends only on
stable-baselines3, gymnasium and numpy.
"""

from .lookahead import (
    LATEST_MODEL_FILE,
    STATE_FILE,
    LookaheadCurriculumCallback,
    evaluate_success_rate,
    find_level_holders,
    resolve_setter,
    vecnormalize_path,
)
from .schedule import EVENTS, CurriculumSchedule, KindSchedule

__all__ = [
    "EVENTS",
    "LATEST_MODEL_FILE",
    "STATE_FILE",
    "CurriculumSchedule",
    "KindSchedule",
    "LookaheadCurriculumCallback",
    "evaluate_success_rate",
    "find_level_holders",
    "resolve_setter",
    "vecnormalize_path",
]
