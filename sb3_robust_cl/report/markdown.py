"""Markdown pieces of the report: tables, bold cells, level and duration formats."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

from sb3_robust_cl.report.statistics import pooled, success_of

#: what Markdown would interpret inside a cell or a title (an underscore only at a word's edge)
_MARKDOWN = re.compile(r"([\\`*\[\]|~]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9]))")


def escape(text: Any) -> str:
    """Text from a file (a row's error, its run id, a sweep's name) as inert Markdown: HTML
    and Markdown syntax are shown, not interpreted, and it stays on one line of one cell."""
    plain = " ".join(str(text).split())
    plain = plain.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return _MARKDOWN.sub(r"\\\1", plain)


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def bold(text: str, on: bool) -> str:
    return f"**{text}**" if on else text


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")


def cell(evals: Sequence[dict[str, Any]], rule: str | None = None) -> tuple[str, float]:
    """``mean +- std`` over the pooled episodes (under ``rule``; ``None``: each run's own),
    with ``n`` = the seeds that evaluated there (each evaluation carries its run's ``seed``)."""
    p, sd, _ = pooled(evals, rule)
    if math.isnan(p):
        return "", math.nan
    n_seeds = len({e.get("seed") for e in evals if success_of(e, rule) is not None})
    seeds = f" (n={n_seeds})" if n_seeds > 1 else ""
    return f"{p:.2f} +- {sd:.2f}{seeds}", p


def yes_no(flags: Sequence[bool]) -> tuple[str, bool]:
    if not flags:
        return "", False
    yes = sum(bool(f) for f in flags)
    passed = yes * 2 >= len(flags) and yes > 0
    text = "yes" if passed else "no"
    return (f"{text} ({yes}/{len(flags)})" if len(flags) > 1 else text), passed


def span(low: Any, high: Any) -> str:
    return f"{int(low):,}" if low == high else f"{int(low):,}-{int(high):,}"


def duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"
