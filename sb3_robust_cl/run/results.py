"""The results table of a sweep: one JSON file per finished run, rebuilt into ``results.csv``.

Layout of a sweep folder ``DIR``::

    rows/<run_id>.json   one row per run, written atomically (temporary file + os.replace)
    results.csv          every row, rebuilt atomically by the sweep's driver only
    runs/<run_id>/       the run's own folder (rl-zoo layout below it, TensorBoard logs)

A run is *finished* when its row exists with ``status == "ok"``; a row with
``status == "failed"`` records the error, and the next ``sweep`` retries that run; one with
``status == "skipped"`` is a ladder level the sweep did not train (the levels below it failed
on every seed: ``skip_after_failed_levels``), decided again by the next ``sweep``. Every
writer writes its own file, so concurrent runs never write the same file, and a reader never
sees half a row. Nested values (levels, evaluations) are JSON text in the CSV; :func:`load_results`
decodes them.

Example::

    store = ResultsStore("sweeps/smoke")
    store.write_row({"run_id": "a", "status": "ok"})
    store.rebuild_csv()
    df = load_results("sweeps/smoke")

``root`` may also be a storage URI (``memory://...``, ``s3://bucket/prefix``;
:mod:`sb3_robust_cl.run.storage`): the same files, written as whole objects.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from sb3_cl_callbacks.persist import atomic_write_text as _atomic_write_text
from sb3_robust_cl.config.sweep_file import METHODS
from sb3_robust_cl.noise.registry import NOISE_KINDS
from sb3_robust_cl.run.storage import Storage, is_uri

__all__ = [
    "COLUMNS",
    "JSON_COLUMNS",
    "ResultsStore",
    "atomic_write_text",
    "check_row",
    "check_row_paths",
    "load_results",
]

#: Columns of ``results.csv``, in order.
COLUMNS = (
    "run_id",
    "game",
    "method",
    "kinds",
    "levels",
    "mastered",
    "confirmed_at",
    "init_run",
    "skip_ahead",
    "seed",
    "budget",
    "timesteps",
    "wall_seconds",
    "threshold",
    "success_mean",
    "success_std",
    "return_mean",
    "converged",
    "evaluations",
    "status",
    "error",
    "run_dir",
    "tensorboard_dir",
    "spec",
)
#: Columns whose CSV text is JSON (mappings and lists).
JSON_COLUMNS = ("levels", "mastered", "confirmed_at", "evaluations", "spec")
CSV_NAME = "results.csv"
ROWS_DIR = "rows"
#: row fields that name a path inside the sweep folder (rows are files: they may be crafted)
PATH_FIELDS = ("run_dir", "tensorboard_dir", "model")


_NUMBER = (int, float)
#: each field of a row: the types it may have, and whether every row (or every ``ok`` row) has it
ROW_FIELDS: dict[str, tuple[tuple[type, ...], str]] = {
    "run_id": ((str,), "always"),
    "game": ((str,), "always"),
    "method": ((str,), "always"),
    "status": ((str,), "always"),
    "kinds": ((str,), "optional"),
    "error": ((str,), "optional"),
    "run_dir": ((str,), "optional"),
    "tensorboard_dir": ((str,), "optional"),
    "model": ((str,), "optional"),
    "init_run": ((str, type(None)), "optional"),
    "levels": ((dict, type(None)), "optional"),
    "mastered": ((dict, type(None)), "optional"),
    "confirmed_at": ((dict, type(None)), "optional"),
    "spec": ((dict, type(None)), "optional"),
    "versions": ((dict, type(None)), "optional"),
    "evaluations": ((list,), "ok"),
    "seed": ((int,), "optional"),
    "budget": ((int,), "optional"),
    "timesteps": ((int,), "optional"),
    "resumed_at": ((int,), "optional"),  # a retried run: the agent-step it continued from
    # cells added to a finished run's grid when its sweep file's grid grew (grid_extension)
    "evaluations_added": ((list,), "optional"),
    "threshold": (_NUMBER, "ok"),
    "wall_seconds": (_NUMBER + (type(None),), "optional"),
    "success_mean": (_NUMBER + (type(None),), "optional"),
    "success_std": (_NUMBER + (type(None),), "optional"),
    "return_mean": (_NUMBER + (type(None),), "optional"),
    "skip_ahead": ((bool, type(None)), "optional"),
    "converged": ((bool, type(None)), "optional"),
    # rows from before these fields: the old selection (a curriculum its last confirmed
    # model, every other method its final one) and the held rule
    "selection": ((str,), "optional"),
    "success_rule": ((str,), "optional"),
}
_FRACTIONS = ("success_mean", "threshold")
#: a row's ``status``: trained and evaluated, failed (the error says why), or a ladder level
#: not trained since the levels below it failed on every seed (sweep ``skip_after_failed_levels``)
ROW_STATUSES = ("ok", "failed", "skipped")
#: the values ``selection`` may have (``final``: every method returns its final model)
ROW_SELECTIONS = ("final", "confirmed")
#: the values ``method`` may have: a sweep method, or a seed's shared noise-free model
ROW_METHODS = ("pretrain", *METHODS)
#: evaluation fields that are success rates when present (both rules, from the same episodes)
_EVALUATION_FRACTIONS = ("success_any_mean", "success_held_mean")


def _bad(source: Path, field: str, value: Any, what: str) -> ValueError:
    shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
    return ValueError(f"{str(source)!r}: `{field}` {shown} {what}")


def check_row(row: Any, root: Path | str, source: Path | str) -> dict[str, Any]:
    """``row`` (read from ``source``) when it has the fields and types of a results row and
    names no path outside ``root`` (:func:`check_row_paths`).

    :raises ValueError: one line naming the file, the field and the value.
    """
    if not isinstance(row, dict):
        raise ValueError(
            f"{str(source)!r} is not a results row (a JSON object), got {type(row).__name__}"
        )
    for field, (types, need) in ROW_FIELDS.items():
        if field not in row:
            if need == "always" or (need == "ok" and row.get("status") == "ok"):
                raise ValueError(f"{str(source)!r}: no `{field}` in the row")
            continue
        value = row[field]
        if isinstance(value, bool) and bool not in types or not isinstance(value, types):
            names = "/".join("null" if t is type(None) else t.__name__ for t in types)
            raise _bad(source, field, value, f"must be {names}")
        if isinstance(value, float) and not math.isfinite(value):
            raise _bad(source, field, value, "must be finite")
        if field in _FRACTIONS and value is not None and not 0 <= value <= 1:
            raise _bad(source, field, value, "must be in [0, 1]")
    if row["method"] not in ROW_METHODS:
        raise _bad(source, "method", row["method"], f"must be one of {', '.join(ROW_METHODS)}")
    kinds = row.get("kinds") or ""
    unknown = [kind for kind in kinds.split("+") if kind and kind not in NOISE_KINDS]
    if unknown:
        raise _bad(source, "kinds", kinds, f"names no noise kind of {', '.join(NOISE_KINDS)}")
    for kind, level in (row.get("levels") or {}).items():
        if kind not in NOISE_KINDS or not _level(level):
            raise _bad(source, f"levels.{kind}", level, "is not a noise level of a kind")
    if row["status"] not in ROW_STATUSES:
        raise _bad(source, "status", row["status"], f"must be one of {', '.join(ROW_STATUSES)}")
    if "selection" in row and row["selection"] not in ROW_SELECTIONS:
        raise _bad(source, "selection", row["selection"], f"must be one of {ROW_SELECTIONS}")
    for k, evaluation in enumerate(row.get("evaluations") or []):
        success = evaluation.get("success_mean") if isinstance(evaluation, dict) else None
        if not isinstance(evaluation, dict) or not _fraction(success):
            raise _bad(source, f"evaluations[{k}]", evaluation, "is not an evaluation")
        for key in _EVALUATION_FRACTIONS:
            if key in evaluation and not _fraction(evaluation[key]):
                raise _bad(source, f"evaluations[{k}].{key}", evaluation[key], "must be in [0, 1]")
        episodes = evaluation.get("episodes")
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
            raise _bad(source, f"evaluations[{k}].episodes", episodes, "must be an integer >= 1")
        for key, level in evaluation.items():
            if key.startswith("noise_") and not _level(level):
                raise _bad(source, f"evaluations[{k}].{key}", level, "is not a noise level")
    return check_row_paths(row, root, source)


def _fraction(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, _NUMBER) and 0 <= value <= 1


def _level(value: Any) -> bool:
    """A level as rows hold one: a finite number >= 0, or a range ``[low, high]`` of them."""
    if isinstance(value, list):
        return len(value) == 2 and all(_level(v) for v in value)
    return (
        not isinstance(value, bool)
        and isinstance(value, _NUMBER)
        and math.isfinite(value)
        and value >= 0
    )


def check_row_paths(row: Any, root: Path | str, source: Path | str) -> dict[str, Any]:
    """``row`` when each of its :data:`PATH_FIELDS` is empty or a relative path that stays
    inside ``root`` (no ``..``, no absolute path, no link out of it).

    :raises ValueError: one line naming the row file, the field and the value.
    """
    if not isinstance(row, dict):
        raise ValueError(
            f"{str(source)!r} is not a results row (a JSON object), got {type(row).__name__}"
        )
    uri = is_uri(str(root))  # no links in an object store: the path's own parts decide
    inside = None if uri else Path(root).resolve()
    for key in PATH_FIELDS:
        value = row.get(key)
        if value in (None, ""):
            continue
        path = Path(value) if isinstance(value, str) else None
        if (
            path is None
            or path.is_absolute()
            or ".." in path.parts
            or (inside is not None and not (inside / path).resolve().is_relative_to(inside))
        ):
            raise ValueError(
                f"{str(source)!r}: `{key}` {value!r} is not a path inside the sweep folder "
                f"{str(root)!r}: a row may only name the sweep's own files"
            )
    return row


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the new one, never a part
    (temporary file, fsync, rename, fsync of the folder: ``sb3_cl_callbacks.persist``)."""
    _atomic_write_text(path, text)


class ResultsStore:
    """The results of the sweep in folder (or storage URI) ``root``.

    :param root: the sweep folder (``sweep -f DIR``) or its storage (``sweep --storage URI``).
    """

    def __init__(self, root: str | Path | Storage) -> None:
        self.storage = root if isinstance(root, Storage) else Storage(root)
        local = self.storage.local
        #: the folder (a Path) or, on an object store, the URI (a str)
        self.root: Any = local if local is not None else self.storage.url
        self.rows_dir: Any = (
            local / ROWS_DIR if local is not None else self.storage.display(ROWS_DIR)
        )
        self.csv_path: Any = (
            local / CSV_NAME if local is not None else self.storage.display(CSV_NAME)
        )

    def row_path(self, run_id: str) -> Any:
        """Where ``run_id``'s row is (a Path, or a URI on an object store)."""
        if self.storage.local is not None:
            return self.rows_dir / f"{run_id}.json"
        return self.storage.display(f"{ROWS_DIR}/{run_id}.json")

    def write_row(self, row: Mapping[str, Any]) -> Any:
        """Store one run's row (atomic; replaces an earlier row of the same run)."""
        run_id = row.get("run_id")
        if not run_id:
            raise ValueError(f"a results row needs a run_id, got {dict(row)!r}")
        text = json.dumps(dict(row), indent=1, sort_keys=True, default=_plain)
        self.storage.write_text(f"{ROWS_DIR}/{run_id}.json", text + "\n")
        return self.row_path(str(run_id))

    def remove_row(self, run_id: str) -> None:
        """Remove ``run_id``'s row, if there is one (a run tried again)."""
        self.storage.remove(f"{ROWS_DIR}/{run_id}.json")

    def read_row(self, run_id: str) -> dict[str, Any] | None:
        """The stored row of ``run_id``, ``None`` if there is none (or it is unreadable)."""
        data = self.storage.read_bytes(f"{ROWS_DIR}/{run_id}.json")
        if data is None:
            return None
        try:
            row = json.loads(data.decode("utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            return None
        return self._checked(row, run_id)

    def _checked(self, row: Any, run_id: str) -> dict[str, Any]:
        """``row`` checked, and stored under its own run id (a row copied to another run's
        file would stand in for that run)."""
        checked = check_row(row, self.root, self.row_path(run_id))
        if checked.get("run_id") != run_id:
            raise ValueError(
                f"{str(self.row_path(run_id))!r} holds the row of run "
                f"{checked.get('run_id')!r}: a row's file is named after its run; move it"
            )
        return checked

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row, sorted by run id."""
        out = []
        for name in self.storage.names(ROWS_DIR, ".json"):
            data = self.storage.read_bytes(f"{ROWS_DIR}/{name}")
            try:
                row = json.loads((data or b"").decode("utf-8"))
            except (json.JSONDecodeError, UnicodeDecodeError):  # not ours: ours are atomic
                continue
            out.append(self._checked(row, name[: -len(".json")]))
        return out

    def rebuild_csv(self, rows: Iterable[Mapping[str, Any]] | None = None) -> Any:
        """Rewrite ``results.csv`` from the rows (atomically). Call from one process only."""
        rows = self.rows() if rows is None else list(rows)
        buffer = io.StringIO()
        extra = sorted({k for row in rows for k in row} - set(COLUMNS))
        writer = csv.DictWriter(buffer, fieldnames=[*COLUMNS, *extra], extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(k, row.get(k)) for k in (*COLUMNS, *extra)})
        self.storage.write_text(CSV_NAME, buffer.getvalue())
        return self.csv_path


def _plain(value: Any) -> Any:
    """numpy scalars and arrays (and paths) as JSON values."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (Path, tuple, set)):
        return str(value) if isinstance(value, Path) else list(value)
    raise TypeError(f"cannot store {type(value).__name__} {value!r} in a results row")


def _cell(key: str, value: Any) -> Any:
    if key in JSON_COLUMNS or isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True, default=_plain)
    if value is None:
        return ""
    return value


def load_results(root: str | Path) -> Any:
    """The rows of ``root`` (``rows/*.json``, the store's truth, current while a sweep runs and
    after a row is deleted to redo its run; else ``results.csv``) as a pandas DataFrame, JSON
    decoded.

    :raises ValueError: when ``root`` holds no results.
    """
    import pandas as pd

    store = ResultsStore(root)
    rows = store.rows()
    if rows:
        frame = pd.DataFrame(rows)
        for column in frame.columns:  # a key a row lacks is None, not NaN (text columns)
            series = frame[column]
            if not pd.api.types.is_numeric_dtype(series):
                values = [None if _missing(v) else v for v in series]
                frame[column] = pd.Series(values, index=frame.index, dtype=object)
    elif (table := store.storage.read_bytes(CSV_NAME)) is not None:
        try:
            frame = pd.read_csv(io.BytesIO(table), keep_default_na=False, dtype={"error": str})
            for column in JSON_COLUMNS:
                if column in frame:
                    frame[column] = [json.loads(v) if v else None for v in frame[column]]
        except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as error:
            first = " ".join(str(error).split())[:120]
            raise ValueError(
                f"{str(store.csv_path)!r} is not a results table ({first}); the rows/ "
                "folder is the truth: rebuild it with `sb3-robust-cl sweep`"
            ) from None
        needed = [f for f, (_, need) in ROW_FIELDS.items() if need == "always"]
        missing = [f for f in needed if f not in frame.columns]
        if missing:
            raise ValueError(
                f"{str(store.csv_path)!r} is not a results table: no column {missing[0]!r}"
            )
        for record in frame.to_dict("records"):
            check_row_paths(record, store.root, store.csv_path)
    else:
        raise ValueError(
            f"no results in {str(root)!r}: expected rows/*.json or results.csv "
            "(run `sb3-robust-cl sweep SWEEP.yml -f DIR` first)"
        )
    if frame.empty:
        raise ValueError(f"{str(store.csv_path)!r} has no rows")
    for column in ("success_mean", "success_std", "return_mean", "wall_seconds", "threshold"):
        if column in frame:
            frame[column] = pd.to_numeric(frame[column], errors="coerce")
    for column in ("skip_ahead", "converged"):
        if column in frame:
            frame[column] = [_boolean(v) for v in frame[column]]
    return frame


def _missing(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _boolean(value: Any) -> bool | None:
    if isinstance(value, bool) or value is None:
        return value
    text = str(value).strip().lower()
    if text in ("true", "1"):
        return True
    if text in ("false", "0"):
        return False
    return None
