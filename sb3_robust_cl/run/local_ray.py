"""The local Ray a sweep driver starts, and what a killed driver left of it: its session is
recorded in the sweep folder, verified before anything is stopped (a crafted record names
nothing to kill), and its processes are found through ``/proc`` by their session folder."""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import signal
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sb3_robust_cl.run.results import atomic_write_text

__all__ = [
    "RAY_SESSION_FILE",
    "cleanup_local_ray",
    "local_ray_processes",
    "record_local_ray",
    "register_shutdown_at_exit",
    "verified_session",
]

#: File in a sweep folder naming the local Ray its driver started (see cleanup_local_ray).
RAY_SESSION_FILE = ".ray_session.json"
#: in the Ray session folder a driver started: the sweep folder that started it
SESSION_MARKER = "sb3_robust_cl_sweep.json"
#: Ray's session folder names: session_<date>_<time>_<microseconds>_<pid>
SESSION_NAME = re.compile(r"session_\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}_\d+_\d+")

_AT_EXIT: list[bool] = []


def register_shutdown_at_exit(ray: Any) -> None:
    """``ray.shutdown`` at interpreter exit too (once), for exits that skip ``finally``."""
    if not _AT_EXIT:
        atexit.register(ray.shutdown)
        _AT_EXIT.append(True)


def record_local_ray(root: Path) -> None:
    """Write ``root/.ray_session.json``: which local Ray this driver started (its session
    folder and the pids of its processes), for :func:`cleanup_local_ray` after a ``kill -9``."""
    try:
        import ray._private.worker as ray_worker

        node = ray_worker._global_node
        processes = {
            kind: [info.process.pid for info in infos] for kind, infos in node.all_processes.items()
        }
        info = {
            "driver_pid": os.getpid(),
            "session_dir": node.get_session_dir_path(),
            "raylet_pids": processes.get("raylet", []),
            "pids": sorted(pid for pids in processes.values() for pid in pids),
        }
        # the proof, inside Ray's own session folder, that this sweep folder started that Ray:
        # a crafted .ray_session.json cannot name another Ray (or any process) to be stopped
        atomic_write_text(
            Path(info["session_dir"]) / SESSION_MARKER,
            json.dumps({"sweep_folder": str(root.resolve()), "driver_pid": os.getpid()}),
        )
    except Exception:  # Ray's internals moved: nothing to record, nothing to clean up later
        return
    atomic_write_text(root / RAY_SESSION_FILE, json.dumps(info, indent=1))


def verified_session(root: Path, info: Any) -> dict[str, Any] | None:
    """``info`` (a sweep folder's ``.ray_session.json``) when it names a Ray session folder that
    this sweep folder's driver started (its marker names ``root``), with well-formed pids;
    otherwise None, and nothing may be stopped."""
    if not isinstance(info, dict):
        return None
    session = info.get("session_dir")
    if not isinstance(session, str) or not SESSION_NAME.fullmatch(Path(session).name):
        return None
    session_path = Path(session)
    if not session_path.is_absolute() or session_path.is_symlink() or not session_path.is_dir():
        return None
    try:
        marker = json.loads((session_path / SESSION_MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(marker, dict) or marker.get("sweep_folder") != str(root.resolve()):
        return None
    raylets = info.get("raylet_pids") or []
    if not isinstance(raylets, list) or not all(
        isinstance(pid, int) and not isinstance(pid, bool) and pid > 1 for pid in raylets
    ):
        return None
    return {"session_dir": str(session_path), "raylet_pids": raylets}


def _proc_text(pid: int, name: str) -> str:
    try:
        return (
            Path(f"/proc/{pid}/{name}").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        )
    except OSError:
        return ""


def _uses_session(pid: int, session: str) -> bool:
    """Whether ``pid`` has a file of the Ray session folder ``session`` open (its logs)."""
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    for fd in fds:
        try:
            if os.readlink(fd).startswith(session + os.sep):
                return True
        except OSError:
            continue
    return False


def local_ray_processes(info: Mapping[str, Any]) -> list[int]:
    """Live processes of the local Ray recorded in ``info``: Ray processes that name its
    session folder on their command line or hold its log files open, or whose raylet is the
    recorded one (``RAY_RAYLET_PID``). Its agents and idle workers outlive a killed driver.
    Linux only (``/proc``); elsewhere nothing is found."""
    session = str(info.get("session_dir") or "")
    if not session:
        return []
    # a recorded raylet counts only while it is that session's own
    raylets = {
        f"RAY_RAYLET_PID={pid} "
        for pid in info.get("raylet_pids") or []
        if session in _proc_text(pid, "cmdline")
    }
    found = []
    for entry in Path("/proc").iterdir() if Path("/proc").is_dir() else []:
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        pid = int(entry.name)
        cmdline = _proc_text(pid, "cmdline")
        if "ray" not in cmdline.lower():
            continue
        if (
            session + os.sep in cmdline + os.sep
            or session + " " in cmdline
            or _uses_session(pid, session)
            or any(r in _proc_text(pid, "environ") + " " for r in raylets)
        ):
            found.append(pid)
    return sorted(found)


def cleanup_local_ray(root: str | Path, *, grace: float = 3.0) -> int:
    """Stop what is left of the local Ray a killed driver of sweep folder ``root`` started
    (``root/.ray_session.json``): SIGTERM, then SIGKILL after ``grace`` seconds. Called under
    the folder's lock, so that driver is gone. Returns how many processes were stopped."""
    path = Path(root) / RAY_SESSION_FILE
    if not path.is_file():
        return 0
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        info = None
    verified = verified_session(Path(root), info)
    if verified is None:
        print(
            f"note: {str(path)!r} does not name a Ray this sweep folder started: nothing stopped",
            file=sys.stderr,
        )
    pids = local_ray_processes(verified) if verified is not None else []
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(_running(pid) for pid in pids):
        time.sleep(0.1)
    for pid in pids:
        if _running(pid):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    path.unlink(missing_ok=True)
    return len(pids)


def _running(pid: int) -> bool:
    state = _proc_text(pid, "stat").split(") ")[-1][:1]
    return bool(state) and state not in ("Z", "X")
