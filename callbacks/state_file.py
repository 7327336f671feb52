"""The curriculum state file (``curriculum_state.json``), read back and checked field by field
(a state file may have been edited or crafted: nothing in it is run)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["read_state_file"]


#: the fields of ``curriculum_state.json`` beside the schedule, and the types they must have
_STATE_FIELDS: dict[str, tuple[type, ...]] = {
    "num_timesteps": (int,),
    "evaluated_timesteps": (int,),
    "n_evaluations": (int,),
    "n_held": (int,),
    "skip_ahead_jumps": (int,),
    "last_model_path": (str, type(None)),
    "latest_model_path": (str, type(None)),
    "schedule": (dict,),
}


def read_state_file(path: Path) -> dict[str, Any]:
    """A ``curriculum_state.json``, checked: a JSON object with each field of
    :data:`_STATE_FIELDS` of its type (counts >= 0); the schedule is checked by its class.

    :raises ValueError: one line naming the file, the field and the value.
    """
    try:
        state = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(
            f"{path}: not a readable curriculum state ({type(error).__name__})"
        ) from None
    if not isinstance(state, dict):
        raise ValueError(f"{path}: a curriculum state is a JSON object, got {type(state).__name__}")
    for field, types in _STATE_FIELDS.items():
        if field not in state:
            if field in ("n_held", "skip_ahead_jumps", "evaluated_timesteps"):  # newer fields
                continue
            raise ValueError(f"{path}: no `{field}` in the curriculum state")
        value = state[field]
        if isinstance(value, bool) or not isinstance(value, types):
            raise ValueError(f"{path}: `{field}` {value!r} has the wrong type")
        if isinstance(value, int) and value < 0:
            raise ValueError(f"{path}: `{field}` {value!r} must be >= 0")
    return state
