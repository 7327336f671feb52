"""The numbers a report states, by name, so that a page quoting them can be checked.

A report writes ``figures.json`` beside ``report.md``: every figure its tables and sentences
state (a cell, a highest mastered level and its interval, a count of masteries that hold, a
run's success, a wall time), each under a key such as
``simple_spread_v3/obs/curriculum_skipahead/iqm/held``, as the text the report prints.

A Markdown page (``docs/results.md``) that quotes a report names its figures file once and
marks each quoted number with the figure's key; the marks are HTML comments, so the page
reads as plain prose::

    <!--figures paper=results/paper/figures.json-->
    ... the curriculum masters obs <!--fig paper:simple_spread_v3/obs/curriculum_skipahead/iqm-->0.15<!--/fig--> ...

:func:`check_page` lists every mark whose text is not the figure's (or whose figure is gone),
so a sentence cannot drift from the rows it rests on: ``sb3-robust-cl report ... --check-page
PAGE`` and the test suite run it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

__all__ = ["FIGURES_FILE", "Figures", "check_page", "figure_key", "load_figures", "page_sources"]

#: The file a report writes its figures to, beside ``report.md``.
FIGURES_FILE = "figures.json"

_SOURCE = re.compile(r"<!--figures\s+(?P<name>[\w.-]+)=(?P<path>[^\s>]+)\s*-->")
_MARK = re.compile(
    r"<!--fig\s+(?P<name>[\w.-]+):(?P<key>[^\s>]+)\s*-->(?P<text>.*?)<!--/fig-->", re.S
)


def figure_key(*parts: object) -> str:
    """A figure's key from its parts (a game, a kind, a method's label, a level, a rule;
    ``None`` parts are left out): lower case, each part's runs of other characters than letters, digits and ``.`` as one
    ``_``, the parts joined by ``/``."""
    words = [re.sub(r"[^a-z0-9.]+", "_", str(p).lower()).strip("_") for p in parts if p is not None]
    return "/".join(w for w in words if w)


class Figures:
    """The figures of one report, in the order it states them; calling it records one and
    returns its text, so a sentence states and records a number in one place."""

    def __init__(self) -> None:
        self.values: dict[str, str] = {}

    def __call__(self, key: str, text: object) -> str:
        text = str(text)
        known = self.values.setdefault(key, text)
        if known != text:  # one name, two numbers: a bug in the report, not in the rows
            raise ValueError(f"report figure {key!r} stated as {known!r} and as {text!r}")
        return text

    def write(self, path: Path) -> Path:
        """Write the figures as JSON (sorted keys, so a regenerated report diffs cleanly)."""
        path.write_text(json.dumps(self.values, indent=1, sort_keys=True) + "\n")
        return path


def load_figures(path: str | Path) -> dict[str, str]:
    """A report's figures: a JSON object of strings (nothing else is accepted).

    :raises ValueError: when the file is not such an object.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"figures file {str(path)!r} cannot be read: {error}") from None
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise ValueError(
            f"figures file {str(path)!r} is not a JSON object of strings: "
            "regenerate it with `sb3-robust-cl report`"
        )
    return data


def check_page(page: str | Path) -> list[str]:
    """Every figure mark of ``page`` whose text differs from its report's figure, whose
    figure or figures file is missing, or whose source the page does not name; one line
    each, with the page's line number; a page without marks is one too. An empty list: every
    marked number is the report's.

    Figures files are named relative to the page's folder, and must lie inside it.
    """
    page = Path(page)
    text = page.read_text()
    sources, problems = _sources(page, text)
    loaded: dict[str, dict[str, str] | None] = {}
    marks = list(_MARK.finditer(text))
    if not marks:
        problems.append(f"{page}: no figure marks (<!--fig SOURCE:KEY-->TEXT<!--/fig-->)")
    for match in marks:
        where = _where(page, text, match.start())
        name, key, quoted = match["name"], match["key"], match["text"]
        if name not in sources:
            problems.append(f"{where}: figures source {name!r} is not named on the page")
            continue
        if name not in loaded:
            try:
                loaded[name] = load_figures(sources[name])
            except ValueError as error:
                problems.append(f"{where}: {error}")
                loaded[name] = None
        figures = loaded[name]
        if figures is None:
            continue
        if key not in figures:
            problems.append(f"{where}: no figure {key!r} in {sources[name].name} of {name!r}")
        elif figures[key] != quoted:
            problems.append(
                f"{where}: {name}:{key} is {figures[key]!r} in the report, the page says {quoted!r}"
            )
    return problems


def page_sources(page: str | Path) -> dict[str, Path]:
    """The figures files ``page`` names (source name -> resolved path), those inside its
    folder only."""
    page = Path(page)
    return _sources(page, page.read_text())[0]


def _sources(page: Path, text: str) -> tuple[dict[str, Path], list[str]]:
    sources: dict[str, Path] = {}
    problems: list[str] = []
    for match in _SOURCE.finditer(text):
        target = (page.parent / match["path"]).resolve()
        if not target.is_relative_to(page.parent.resolve()):
            problems.append(
                f"{_where(page, text, match.start())}: figures file outside the page's folder: {match['path']}"
            )
            continue
        sources[match["name"]] = target
    return sources, problems


def _where(page: Path, text: str, offset: int) -> str:
    return f"{page}:{text.count(chr(10), 0, offset) + 1}"
