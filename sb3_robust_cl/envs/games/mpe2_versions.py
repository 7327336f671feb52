"""Which mpe2 is installed, and what that changes: the games' module names and how an episode
that succeeds on its last cycle ends.

mpe2's minor releases rename games (1.2 renamed ``simple_spread_v3`` to ``simple_spread_v4``
and ``simple_tag_v3`` to ``simple_tag_v4``) and may change their rules, so the supported range
is bounded below the next minor (``setup.cfg``). A game is found under either version's name;
an mpe2 outside the range is refused at the first use of a game, in one line that says what is
installed, what is supported and the ``pip install`` that fixes it.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import re
from types import ModuleType

__all__ = [
    "SUPPORTED_RANGE",
    "UnsupportedMPE2Error",
    "check_mpe2",
    "import_game",
    "installed_mpe2",
    "success_ends_before_time_limit",
]

#: the mpe2 releases this package is tested against (setup.cfg says the same)
SUPPORTED = ((1, 1), (1, 3))  # from 1.1 up to, not including, 1.3
SUPPORTED_RANGE = "mpe2>=1.1,<1.3"
#: the version requirements/test.lock installs
LOCKED = "1.2.0"

#: each game's module name by mpe2 minor release; a minor not listed uses the newest before it
_MODULES: dict[str, dict[tuple[int, int], str]] = {
    "simple_spread": {(1, 1): "simple_spread_v3", (1, 2): "simple_spread_v4"},
    "simple_tag": {(1, 1): "simple_tag_v3", (1, 2): "simple_tag_v4"},
    "simple_line": {(1, 1): "simple_line_v1", (1, 2): "simple_line_v2"},
    "simple_formation": {(1, 1): "simple_formation_v1", (1, 2): "simple_formation_v2"},
}
#: every module name of a renamed game -> its name without the version suffix
_RENAMED = {name: base for base, names in _MODULES.items() for name in names.values()}


class UnsupportedMPE2Error(ImportError):
    """mpe2 is missing or outside :data:`SUPPORTED_RANGE`."""


def installed_mpe2() -> str | None:
    """The installed mpe2's version string, or None when mpe2 is not installed."""
    try:
        return importlib.metadata.version("mpe2")
    except importlib.metadata.PackageNotFoundError:
        return None


def _minor(version: str) -> tuple[int, int]:
    match = re.match(r"(\d+)\.(\d+)", version)
    if match is None:
        raise UnsupportedMPE2Error(f"mpe2 reports an unreadable version {version!r}")
    return int(match.group(1)), int(match.group(2))


@functools.lru_cache(maxsize=1)
def check_mpe2() -> tuple[int, int]:
    """The installed mpe2's ``(major, minor)``.

    :raises UnsupportedMPE2Error: mpe2 is not installed or outside the supported range.
    """
    version = installed_mpe2()
    fix = f"pip install 'mpe2=={LOCKED}' (or any {SUPPORTED_RANGE})"
    if version is None:
        raise UnsupportedMPE2Error(
            f"mpe2 is not installed; sb3-robust-cl needs {SUPPORTED_RANGE}: {fix}"
        )
    minor = _minor(version)
    low, high = SUPPORTED
    if not low <= minor < high:
        raise UnsupportedMPE2Error(
            f"mpe2 {version} is installed; sb3-robust-cl supports {SUPPORTED_RANGE}: {fix}"
        )
    return minor


def module_name(name: str) -> str:
    """The installed mpe2's module name for a game module written for any supported release
    (``simple_spread_v3`` and ``simple_spread_v4`` both give the installed one's); a game that
    was never renamed keeps its name."""
    base = _RENAMED.get(name)
    if base is None:
        return name
    minor = check_mpe2()
    names = _MODULES[base]
    return names[max(release for release in names if release <= minor)]


def import_game(name: str) -> ModuleType:
    """Import an mpe2 game module by either release's name (``"simple_spread_v3"``,
    ``"simple_tag_v4"``, ``"simple_push_v3"``, ...), checking the installed mpe2 first.

    :raises UnsupportedMPE2Error: mpe2 is missing or outside the supported range.
    """
    check_mpe2()
    return importlib.import_module(f"mpe2.{module_name(name)}")


def success_ends_before_time_limit() -> bool:
    """Whether a game that succeeds on its last cycle reports a termination (mpe2 1.2 on)
    rather than a truncation (mpe2 1.1: the time limit took precedence). Only a game that
    terminates on success (spread's ``terminate_on_success``) can tell the two apart."""
    return check_mpe2() >= (1, 2)
