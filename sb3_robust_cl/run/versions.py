"""What made a run: the versions of Python, this package (and its git commit when run from a
checkout) and every library whose behaviour a run depends on.

Each run folder keeps them in ``<env>/versions.yml``, and each sweep row carries them, so a
result can be traced to the set that produced it; ``evaluate``, ``enjoy`` and ``train --resume``
say in one line when the installed mpe2, Stable-Baselines3 or this package differs from the
run's (a game's rules, SB3's update or our code may then differ from what the run saw).
"""

from __future__ import annotations

import functools
import importlib.metadata
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from sb3_robust_cl.config.yaml_files import load_yaml_file

__all__ = [
    "VERSIONS_FILE",
    "DRIFT_PACKAGES",
    "current_versions",
    "read_versions",
    "version_drift",
    "warn_on_drift",
]

VERSIONS_FILE = "versions.yml"
#: the distributions recorded (Ray only when the process has imported it)
PACKAGES = (
    "sb3-robust-cl",
    "stable-baselines3",
    "torch",
    "numpy",
    "gymnasium",
    "pettingzoo",
    "mpe2",
    "supersuit",
)
#: the ones whose change is worth a line when a saved run is used again
DRIFT_PACKAGES = ("mpe2", "stable-baselines3", "sb3-robust-cl")


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def _git_commit() -> str | None:
    """The checkout's commit (``+dirty`` with uncommitted changes) when this package is run
    from a git checkout; None for an installed copy."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{commit}+dirty" if dirty else commit or None


def current_versions() -> dict[str, str]:
    """The running interpreter's and libraries' versions (a missing library is left out)."""
    versions = {"python": platform.python_version()}
    for distribution in PACKAGES:
        version = _version(distribution)
        if version is not None:
            versions[distribution] = version
    commit = _git_commit()
    if commit is not None:
        versions["sb3-robust-cl git commit"] = commit
    if "ray" in sys.modules and _version("ray") is not None:
        versions["ray"] = str(_version("ray"))
    return versions


def read_versions(path: Path) -> dict[str, str] | None:
    """A versions file's contents, or None when it is missing or not a mapping of names to
    version strings (a run folder from before versions were recorded, or a damaged file)."""
    try:
        data = load_yaml_file(path, "versions file")
    except ValueError:
        return None
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        return None
    return data


def version_drift(recorded: dict[str, Any], current: dict[str, str] | None = None) -> str | None:
    """One line naming what differs between a run's recorded versions and the installed ones
    (among :data:`DRIFT_PACKAGES`), or None when nothing does."""
    current = current_versions() if current is None else current
    changed = [
        f"{name} {recorded[name]} -> {current.get(name, 'not installed')}"
        for name in DRIFT_PACKAGES
        if name in recorded and recorded[name] != current.get(name)
    ]
    if not changed:
        return None
    return f"made with other versions than installed: {', '.join(changed)}"


def warn_on_drift(run_dir: Path, env_id: str, what: str) -> str | None:
    """Print (to stderr) and return the one-line drift note of the run in ``run_dir``."""
    recorded = read_versions(run_dir / env_id / VERSIONS_FILE)
    note = None if recorded is None else version_drift(recorded)
    if note is not None:
        print(f"note: {what} {str(run_dir)!r} was {note}", file=sys.stderr)
    return note
