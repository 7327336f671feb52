"""Files that survive ``kill -9`` and load without running code.

Every file here is written atomically: to a temporary file in the same folder, flushed and
fsynced, then renamed over the target (``os.replace``), and the folder is fsynced. A reader
(or a resumed run) sees the old file or the new one, never a part. A process killed mid-write
leaves only its temporary file (``.<name>.<pid>.tmp``), which :func:`remove_stale_temp_files`
removes later.

Model weights are read with ``torch.load(weights_only=True)``, and ``VecNormalize`` statistics
are kept as ``.npz`` (read with ``allow_pickle=False``) instead of SB3's pickle: loading either
runs no code from the file.

Example::

    save_model(model, "run/latest_model.zip")               # atomic SB3 zip
    save_vecnormalize(norm, vecnormalize_path("run/latest_model.zip"))
    model.set_parameters(load_weights("run/latest_model.zip"))
    load_vecnormalize(vecnormalize_path("run/latest_model.zip"), norm)
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "STATS_FORMAT",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_weights_only",
    "legacy_vecnormalize_path",
    "load_vecnormalize",
    "load_weights",
    "read_vecnormalize",
    "read_zip_data",
    "remove_stale_temp_files",
    "save_model",
    "save_vecnormalize",
    "vecnormalize_path",
]

#: ``format`` entry of the ``.npz`` VecNormalize statistics written by :func:`save_vecnormalize`.
STATS_FORMAT = "sb3-vecnormalize-stats-1"
_TEMP = re.compile(r"^\..+\.(\d+)\.tmp$")


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. a platform without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _create_new(tmp: Path) -> int:
    """A new file at ``tmp``, never through what is there: a link planted at the (predictable)
    temporary name would have the write land in its target, outside the folder. Whatever holds
    the name (a dead writer's leftover, such a link) is removed, not followed."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    for _ in range(3):
        try:
            return os.open(tmp, flags, 0o666)
        except FileExistsError:
            tmp.unlink(missing_ok=True)  # removes a link itself, never its target
    return os.open(tmp, flags, 0o666)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path``: temporary file, fsync, rename, fsync of the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with os.fdopen(_create_new(tmp), "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def remove_stale_temp_files(folder: str | os.PathLike[str], *, recursive: bool = True) -> int:
    """Remove the temporary files of writers that died mid-write (``.<name>.<pid>.tmp`` whose
    process is gone, or this process's own). Returns how many were removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    removed = 0
    for path in folder.rglob(".*.tmp") if recursive else folder.glob(".*.tmp"):
        match = _TEMP.match(path.name)
        if match is None or not path.is_file():
            continue
        pid = int(match.group(1))
        if pid != os.getpid() and _alive(pid):
            continue
        path.unlink(missing_ok=True)
        removed += 1
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def save_model(model: Any, path: str | os.PathLike[str]) -> Path:
    """``model.save`` into memory, then :func:`atomic_write_bytes` (the zip is never half there)."""
    buffer = io.BytesIO()
    model.save(buffer)
    return atomic_write_bytes(path, buffer.getvalue())


#: what an SB3 zip of this project can hold once unpacked; a zip bomb is refused before reading
MAX_UNPACKED = 2 * 1024**3
MAX_DATA = 64 * 1024**2


def _check_unpacked(path: str | os.PathLike[str], archive: zipfile.ZipFile) -> None:
    infos = archive.infolist()
    total = sum(info.file_size for info in infos)
    data = sum(info.file_size for info in infos if info.filename == "data")
    if total > MAX_UNPACKED or data > MAX_DATA:
        raise ValueError(
            f"{str(path)!r} unpacks to {total / 1024**2:.0f} MiB ({data / 1024**2:.0f} MiB of "
            f"`data`): more than a model of this project holds; refused"
        )


def read_zip_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON ``data`` of an SB3 zip as plain JSON (nothing is unpickled).

    :raises ValueError: when ``path`` is not a readable SB3 zip.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            _check_unpacked(path, archive)
            if "data" not in archive.namelist():
                raise ValueError(f"{str(path)!r} is not a Stable-Baselines3 model: no `data` in it")
            return json.loads(archive.read("data").decode("utf-8"))
    except (zipfile.BadZipFile, OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{str(path)!r} is not a readable model zip ({error})") from None


def _read_pth_members(path: str | os.PathLike[str], skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every ``.pth`` member of an SB3 zip (but the stems in ``skip``), by stem, each read with
    ``torch.load(weights_only=True)``; one ``ValueError`` line for anything else."""
    import pickle

    import torch

    members: dict[str, Any] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            _check_unpacked(path, archive)
            for name in archive.namelist():
                stem, suffix = os.path.splitext(name)
                if suffix != ".pth" or stem in skip:
                    continue
                members[stem] = torch.load(
                    io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True
                )
    except zipfile.BadZipFile as error:
        raise ValueError(f"{str(path)!r} is not a readable model zip ({error})") from None
    except pickle.UnpicklingError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(
            f"{str(path)!r}: a .pth member holds more than weights ({first}); "
            "refused: loading it could run code"
        ) from None
    return members


def load_weights(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The state dicts of an SB3 zip (``policy``, ``policy.optimizer``, ...), each read with
    ``torch.load(weights_only=True)``: tensors and plain containers only, no code.

    The result goes to ``model.set_parameters(...)``.

    :raises ValueError: when the zip is unreadable or a member holds anything but weights.
    """
    params = _read_pth_members(path, skip=("pytorch_variables", "tensors"))
    if not params:
        raise ValueError(f"{str(path)!r} has no weights (no .pth member)")
    return params


def check_weights_only(path: str | os.PathLike[str]) -> None:
    """Read every ``.pth`` member of an SB3 zip with ``weights_only=True`` (pytorch variables
    included); raise ``ValueError`` if one holds anything else."""
    _read_pth_members(path)


# --------------------------------------------------------------------------- VecNormalize
def vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the ``VecNormalize`` statistics saved with the checkpoint ``model_path`` are:
    ``mastered_obs-0.2.zip`` -> ``mastered_obs-0.2_vecnormalize.npz`` (same folder)."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}_vecnormalize.npz")


def legacy_vecnormalize_path(stats_path: str | os.PathLike[str]) -> Path:
    """The pickled file an older version wrote instead of ``stats_path`` (``.npz`` -> ``.pkl``)."""
    return Path(stats_path).with_suffix(".pkl")


def _rms_arrays(prefix: str, rms: Any) -> dict[str, np.ndarray]:
    if isinstance(rms, dict):  # Dict observation spaces: one RunningMeanStd per key
        out: dict[str, np.ndarray] = {f"{prefix}_keys": np.array(sorted(rms), dtype=str)}
        for key in sorted(rms):
            out.update(_rms_arrays(f"{prefix}/{key}", rms[key]))
        return out
    return {
        f"{prefix}_mean": np.asarray(rms.mean, dtype=np.float64),
        f"{prefix}_var": np.asarray(rms.var, dtype=np.float64),
        f"{prefix}_count": np.asarray(rms.count, dtype=np.float64),
    }


def save_vecnormalize(
    norm: Any, path: str | os.PathLike[str], *, num_timesteps: int | None = None
) -> Path:
    """Save a ``VecNormalize``'s running statistics (and its settings, for reference) as an
    ``.npz`` of plain arrays, atomically. Load them with :func:`load_vecnormalize`."""
    arrays = {
        "format": np.array(STATS_FORMAT),
        "num_timesteps": np.array(-1 if num_timesteps is None else int(num_timesteps)),
        **_rms_arrays("obs_rms", norm.obs_rms),
        **_rms_arrays("ret_rms", norm.ret_rms),
    }
    for name in ("clip_obs", "clip_reward", "gamma", "epsilon"):
        arrays[name] = np.array(float(getattr(norm, name)))
    for name in ("norm_obs", "norm_reward"):
        arrays[name] = np.array(bool(getattr(norm, name)))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def _rms_from(data: Any, prefix: str) -> Any:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    if f"{prefix}_keys" in data:
        return {str(k): _rms_from(data, f"{prefix}/{k}") for k in data[f"{prefix}_keys"]}
    mean, var = data[f"{prefix}_mean"], data[f"{prefix}_var"]
    count = float(data[f"{prefix}_count"])
    if mean.shape != var.shape or not (np.isfinite(mean).all() and np.isfinite(var).all()):
        raise ValueError(f"`{prefix}` mean and var must be finite arrays of one shape")
    if (var < 0).any() or not (math.isfinite(count) and count > 0):
        raise ValueError(f"`{prefix}` needs variances >= 0 and a count > 0")
    rms = RunningMeanStd(shape=mean.shape)
    rms.mean, rms.var = mean.copy(), var.copy()
    rms.count = count
    return rms


def read_vecnormalize(path: str | os.PathLike[str]) -> tuple[Any, Any, int | None]:
    """``(obs_rms, ret_rms, num_timesteps)`` from a file of :func:`save_vecnormalize`
    (``allow_pickle=False``: plain arrays only).

    :raises ValueError: when the file is missing, unreadable or not in this format.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            if "format" not in data or str(data["format"]) != STATS_FORMAT:
                raise ValueError(f"{str(path)!r} is not a VecNormalize statistics file")
            steps = int(data["num_timesteps"])
            return (
                _rms_from(data, "obs_rms"),
                _rms_from(data, "ret_rms"),
                (None if steps < 0 else steps),
            )
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as error:
        text = str(error) or type(error).__name__
        raise ValueError(
            f"cannot read VecNormalize statistics {str(path)!r}: {text} (plain arrays only)"
        ) from None


def _same_shape(a: Any, b: Any) -> bool:
    if isinstance(a, dict) or isinstance(b, dict):
        return (
            isinstance(a, dict)
            and isinstance(b, dict)
            and set(a) == set(b)
            and all(_same_shape(a[k], b[k]) for k in a)
        )
    return np.shape(a.mean) == np.shape(b.mean)


def load_vecnormalize(path: str | os.PathLike[str], norm: Any) -> Any:
    """Put the statistics of ``path`` (:func:`save_vecnormalize`) into the ``VecNormalize``
    ``norm`` (its settings stay as built). Returns ``norm``.

    :raises ValueError: when the file is unreadable or its shapes do not fit ``norm``.
    """
    obs_rms, ret_rms, _ = read_vecnormalize(path)
    if not _same_shape(obs_rms, norm.obs_rms):
        raise ValueError(
            f"VecNormalize statistics {str(path)!r} are for observations of shape "
            f"{np.shape(getattr(obs_rms, 'mean', None))}, not "
            f"{np.shape(getattr(norm.obs_rms, 'mean', None))}"
        )
    norm.obs_rms, norm.ret_rms = obs_rms, ret_rms
    return norm
