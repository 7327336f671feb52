"""How often a run evaluates and saves when nothing says otherwise: the defaults ``train()``,
sweeps and the CLI's help share (a module of its own so that ``--help`` imports no torch)."""

from __future__ import annotations

__all__ = ["DEFAULT_EVAL_FREQ", "DEFAULT_SAVE_FREQ", "DEFAULT_SAVE_MINUTES"]

#: Agent-steps between evaluations when neither ``--eval-freq`` nor the curriculum block says.
DEFAULT_EVAL_FREQ = 25_000
#: Agent-steps between saves of the model (and its statistics and curriculum state).
DEFAULT_SAVE_FREQ = 500_000
#: Minutes between saves: whichever of the two comes first.
DEFAULT_SAVE_MINUTES = 5.0
