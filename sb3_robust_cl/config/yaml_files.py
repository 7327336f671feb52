"""The one reader of the project's YAML files (zoo entries, sweep files, a run folder's
``config.yml``/``args.yml``/``versions.yml``): PyYAML's safe loader, bounded.

A YAML file can be small on disk and huge in memory: aliases let a few lines stand for
billions of nodes (the "billion laughs"), which later copies and walks expand. A key written
twice is kept silently by YAML (the last one wins). So a file is refused, in one line naming
it, when it is larger than :data:`MAX_BYTES`, when its data expands to more than
:data:`MAX_NODES` values or nests deeper than :data:`MAX_DEPTH`, or when a mapping has a key
twice.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "load_yaml_file", "load_yaml_text"]

MAX_BYTES = 4 * 1024 * 1024
MAX_NODES = 200_000
MAX_DEPTH = 64


class _DuplicateKey(ValueError):
    pass


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key written twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue  # SafeLoader's own error follows
            if key in seen:
                raise _DuplicateKey(
                    f"key {key!r} is written twice (lines {seen[key] + 1} and "
                    f"{key_node.start_mark.line + 1}): YAML would keep the last one silently"
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def _check_size(data: Any, source: str) -> None:
    """Count the values ``data`` expands to (an alias counts each time it is used)."""
    count = 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ValueError(
                f"{source} expands to more than {MAX_NODES} values (aliases repeated?): "
                "refused, a configuration file is never that large"
            )
        if depth > MAX_DEPTH:
            raise ValueError(f"{source} nests deeper than {MAX_DEPTH} levels: refused")
        if isinstance(value, dict):
            stack.extend((item, depth + 1) for pair in value.items() for item in pair)
        elif isinstance(value, list):
            stack.extend((item, depth + 1) for item in value)


def load_yaml_text(text: str, source: str) -> Any:
    """Parse ``text`` (from ``source``, named in errors) as bounded, duplicate-free YAML.

    :raises ValueError: one line, for invalid YAML, a duplicate key or a file too large.
    """
    if len(text) > MAX_BYTES:
        raise ValueError(f"{source} is larger than {MAX_BYTES // (1024 * 1024)} MiB: refused")
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except _DuplicateKey as error:
        raise ValueError(f"{source}: {error}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ValueError(f"{source} is not valid YAML{where}") from None
    except RecursionError:
        raise ValueError(f"{source} nests too deeply: refused") from None
    _check_size(data, source)
    return data


def load_yaml_file(path: str | Path, what: str = "file") -> Any:
    """:func:`load_yaml_text` of the file ``path`` (``what`` names its role in errors).

    :raises ValueError: one line, also for a file that cannot be read as UTF-8 text.
    """
    path = Path(path)
    source = f"{what} {str(path)!r}"
    try:
        if path.stat().st_size > MAX_BYTES:
            raise ValueError(f"{source} is larger than {MAX_BYTES // (1024 * 1024)} MiB: refused")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{source} cannot be read: {type(error).__name__}") from None
    return load_yaml_text(text, source)
