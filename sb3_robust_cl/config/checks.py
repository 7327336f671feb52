"""The checks every configuration value passes where it enters, and the bounds they hold
it to, each with the reason (one place: docs/config.md lists them)."""

from __future__ import annotations

import difflib
import math
from typing import Any

__all__ = [
    "ALGOS",
    "MAX_AGENTS",
    "MAX_BUFFER",
    "MAX_COPIES",
    "MAX_CYCLES",
    "MAX_SUB_ENVS",
    "MAX_TIMESTEPS",
    "WHY",
    "check_count",
    "check_real",
    "numeric",
    "suggest",
    "why",
]

#: The SB3 algorithms a zoo entry may name (rl-zoo's keys).
ALGOS = ("a2c", "ppo", "dqn", "sac", "td3", "ddpg")

# ---------------------------------------------------------------- bounds (one place, with why)
#: Game copies one run may step *(code)*.
MAX_COPIES = 10_000
#: Agents per game (``N``) *(code)*: the batched engine's cost, measured (``docs/config.md``).
MAX_AGENTS = {"simple_spread_v3": 8, "simple_adversary_v3": 64}
#: Sub-envs (copies x agents) of one VecEnv *(code)*.
MAX_SUB_ENVS = 100_000
#: Steps per episode *(code)*.
MAX_CYCLES = 100_000
#: Agent-steps of one run *(code)*.
MAX_TIMESTEPS = 10**12
#: Samples in one rollout or replay buffer *(code)*.
MAX_BUFFER = 10**7
WHY = {
    "copies": "each copy is simulated in this process and its agents fill the rollout",
    "spread": "success tries every assignment of agents to landmarks, N! of them: N=9 "
    "already takes 0.17 s a step for 8 copies",
    "agents": "observations grow by 4 numbers per agent; the paper uses N=2",
    "sub_envs": "every agent of every copy is one sub-env of each policy call",
    "cycles": "evaluations play whole episodes; the paper's are 100 steps",
    "timesteps": "1e12 agent-steps take about two years at 16k agent-steps/s",
    "buffer": "the buffer keeps one observation per sample in memory",
}


def _number_text(value: Any) -> str:
    if (
        isinstance(value, int)
        and abs(value) >= 10**6
        and value % 10 ** (len(str(abs(value))) - 1) == 0
    ):
        return f"{value:.0e}".replace("e+0", "e").replace("e+", "e")  # 10**12 -> 1e12
    return str(value) if isinstance(value, int) else f"{value:g}"


def _bounds(low: Any, high: Any, low_open: bool = False, high_open: bool = False) -> str:
    if high is None:
        return f"{'>' if low_open else '>='} {_number_text(low)}"
    left, right = "(" if low_open else "[", ")" if high_open else "]"
    return f"in {left}{_number_text(low)}, {_number_text(high)}{right}"


def why(reason: str) -> str:
    return f" ({WHY.get(reason, reason)})" if reason else ""


def numeric(value: Any) -> int | float | None:
    """A real number from a number or numeric text (PyYAML reads ``3e-4`` as text); else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return value if isinstance(value, (int, float)) else None


def check_count(
    value: Any, where: str, *, low: int = 1, high: int | None = None, reason: str = ""
) -> int:
    """An integer in ``[low, high]``; an integral float (YAML's ``!!float 3e6``) or numeric
    text (``3e6``, which PyYAML reads as a string) counts. One-line ``ValueError`` otherwise."""
    number = numeric(value)
    integral = isinstance(number, int) or (
        isinstance(number, float) and math.isfinite(number) and number == int(number)
    )
    above = integral and high is not None and int(number) > high
    if not integral or int(number) < low or above:
        reason_text = why(reason) if above else ""
        raise ValueError(
            f"`{where}` must be an integer {_bounds(low, high)}, got {value!r}{reason_text}"
        )
    return int(number)


def check_real(
    value: Any,
    where: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    reason: str = "",
) -> float:
    """A finite number (numeric text counts) within the bounds. One-line ``ValueError``."""
    number = numeric(value)
    if number is None:
        raise ValueError(f"`{where}` must be a number, got {value!r}")
    number = float(number)
    if not math.isfinite(number):
        raise ValueError(f"`{where}` must be a finite number, got {value!r}")
    too_low = low is not None and (number <= low if low_open else number < low)
    too_high = high is not None and (number >= high if high_open else number > high)
    if too_low or too_high:
        span = (
            _bounds(low, high, low_open, high_open)
            if low is not None
            else f"{'<' if high_open else '<='} {_number_text(high)}"
        )
        reason_text = why(reason) if too_high else ""
        raise ValueError(f"`{where}` must be {span}, got {value!r}{reason_text}")
    return number


def suggest(name: str, choices: Any) -> str:
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.5)
    return f"did you mean {close[0]!r}? " if close else ""
