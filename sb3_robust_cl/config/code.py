"""Which code a file may name: the one place a dotted name (rl-zoo's ``vec_env_wrapper`` and
``callback`` keys) becomes a class.

Importing a module runs it, and calling what a file names with the file's arguments runs
anything (``os.system``, ``pydoc.pipepager``). Files arrive from elsewhere: a run folder's
``config.yml`` and ``args.yml``, a sweep file, a zoo file. So a dotted name resolves only when

1. its top-level package is one of :data:`SAFE_PACKAGES`, or one the user named on the
   command line with ``--trust-code PACKAGE`` (``--trust-code all`` trusts every package), or
   in Python inside ``with trusted_code("mypkg"):``; the check comes before the import, so an
   untrusted module never runs; and
2. it names a class of the key's kind: a ``VecEnvWrapper`` subclass for ``vec_env_wrapper``, a
   ``BaseCallback`` subclass for ``callback`` (rl-zoo's meaning of those keys).

A refusal is one line naming the key, the name and the flag that allows it; a name resolved
through ``--trust-code`` is reported in one line on stderr.
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import sys
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = ["SAFE_PACKAGES", "TRUST_ALL", "resolve_class", "trusted_code", "trusted_packages"]

#: packages whose wrapper and callback classes any file may name
SAFE_PACKAGES = (
    "stable_baselines3",
    "sb3_robust_cl",
    "sb3_cl_callbacks",
    "supersuit",
    "gymnasium",
    "rl_zoo3",
)
TRUST_ALL = "all"

_TRUSTED: contextvars.ContextVar[frozenset[str]] = contextvars.ContextVar(
    "sb3_robust_cl_trusted_code", default=frozenset()
)


def _check_package(name: str) -> str:
    if name != TRUST_ALL and not name.replace("_", "a").replace(".", "a").isalnum():
        raise ValueError(f"--trust-code takes a package name (or 'all'), got {name!r}")
    return name.split(".")[0]


@contextlib.contextmanager
def trusted_code(packages: str | Iterable[str]) -> Iterator[frozenset[str]]:
    """Allow dotted names in ``packages`` (top-level package names, or ``"all"``) to resolve
    while the block runs, as ``--trust-code`` does on the command line."""
    names = [packages] if isinstance(packages, str) else list(packages)
    added = frozenset(_check_package(str(name)) for name in names)
    token = _TRUSTED.set(_TRUSTED.get() | added)
    try:
        yield _TRUSTED.get()
    finally:
        _TRUSTED.reset(token)


def trusted_packages() -> frozenset[str]:
    """The packages trusted now, beyond :data:`SAFE_PACKAGES` (``"all"`` for every one)."""
    return _TRUSTED.get()


def resolve_class(name: Any, key: str, kind: type) -> type:
    """The class ``name`` (``pkg.module.Name`` or ``pkg.module:Name``) names, if the rules of
    this module allow it.

    :param key: the file's key, for messages (``"vec_env_wrapper"``).
    :param kind: the base class the named class must derive from.
    :raises ValueError: one line, for a malformed or untrusted name, a failed import, or an
        object that is not a ``kind`` subclass.
    """
    if not isinstance(name, str):
        raise ValueError(f"`{key}` names must be strings like 'package.module.Name', got {name!r}")
    module_name, sep, attr = name.replace(":", ".").rpartition(".")
    if not sep or not module_name or not attr:
        raise ValueError(f"`{key}`: {name!r} is not a dotted name like 'package.module.Name'")
    package = module_name.split(".")[0]
    trusted = _TRUSTED.get()
    if package not in SAFE_PACKAGES and package not in trusted and TRUST_ALL not in trusted:
        raise ValueError(
            f"`{key}` names {name!r}, outside the packages a file may name without trust "
            f"({', '.join(SAFE_PACKAGES)}): importing and calling it could run any code; "
            f"if you trust the file, pass --trust-code {package}"
        )
    if package not in SAFE_PACKAGES:
        print(f"note: trusting code: `{key}` imports {name!r} (--trust-code)", file=sys.stderr)
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"`{key}`: cannot import {module_name!r} for {name!r}: {error}") from None
    if not hasattr(module, attr):
        from sb3_robust_cl.config.checks import suggest

        raise ValueError(
            f"`{key}`: {module_name!r} has no {attr!r} ({suggest(attr, dir(module))}from {name!r})"
        )
    obj = getattr(module, attr)
    if not (isinstance(obj, type) and issubclass(obj, kind)):
        raise ValueError(
            f"`{key}` must name a {kind.__name__} subclass, and {name!r} is "
            f"{'the class ' + obj.__name__ if isinstance(obj, type) else 'a ' + type(obj).__name__}"
        )
    return obj
