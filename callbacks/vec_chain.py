"""The VecEnv wrapper chain, walked as SB3's ``unwrap_vec_wrapper`` walks it, and the level
setters a curriculum moves: the layers that hold a kind's level, the nearest layer's own
attribute, and a setter given as a callable or a dotted name. Kept beside the wrappers' needs:
the noise wrappers walk the chain with these too.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from typing import Any

from stable_baselines3.common.vec_env import VecEnvWrapper

__all__ = ["Setter", "find_level_holders", "nearest_attr", "resolve_setter", "walk_vec_env"]

Setter = Callable[[float], None]


_MISSING = object()


def _own_attribute(obj: Any, name: str) -> Any:
    """``obj.name`` without ``VecEnvWrapper.__getattr__``, which would find the attribute of a
    wrapper further down the chain (a VecNormalize above a noise wrapper is not a holder)."""
    try:
        return object.__getattribute__(obj, name)
    except AttributeError:
        return _MISSING


def find_level_holders(env: Any, kind: str) -> list[Any]:
    """Objects in a VecEnv wrapper chain with ``noise_kind == kind`` and a ``std`` attribute
    of their own (not reached through ``VecEnvWrapper``'s forwarding of attribute lookups).

    The chain is walked from ``env`` down through ``.venv`` while the object is a
    :class:`~stable_baselines3.common.vec_env.VecEnvWrapper`, like SB3's
    ``unwrap_vec_wrapper``; the innermost VecEnv is checked too.

    :param env: the outermost VecEnv (e.g. ``model.get_env()``); ``None`` gives ``[]``.
    :param kind: the kind name to match.
    :return: the matching objects, outermost first.
    """
    return [
        layer
        for layer in walk_vec_env(env)
        if _own_attribute(layer, "noise_kind") == kind
        and _own_attribute(layer, "std") is not _MISSING
    ]


def walk_vec_env(env: Any) -> Iterator[Any]:
    """Every layer of a VecEnv wrapper chain, outermost first: ``env``, then down through
    ``.venv`` while the layer is a ``VecEnvWrapper`` (as SB3's ``unwrap_vec_wrapper``), the
    innermost VecEnv last. The one walker of the chain in this project."""
    while env is not None:
        yield env
        if not isinstance(env, VecEnvWrapper):
            return
        env = env.venv


def nearest_attr(env: Any, name: str, default: Any = None) -> Any:
    """Attribute ``name`` of the outermost layer of ``env``'s chain that holds it itself.

    SB3's ``VecEnvWrapper.__getattr__`` refuses an attribute held at two layers (a wrapper that
    widens ``obs_feature_mask`` or keeps its own ``copy_index``, below a ``VecNormalize``), so a
    plain ``getattr`` with a default silently returns the default there."""
    for layer in walk_vec_env(env):
        if name in vars(layer) or isinstance(getattr(type(layer), name, None), property):
            return getattr(layer, name)
    return default


def resolve_setter(setter: Setter | str, kind: str = "?") -> Setter:
    """Turn a setter given as a callable or a dotted name into a callable.

    :param setter: a callable ``setter(level) -> None``, or ``"pkg.module:func"`` /
        ``"pkg.module.func"`` naming one.
    :param kind: the kind the setter is for, for error messages.
    :return: the callable.
    """
    if callable(setter):
        return setter
    if not isinstance(setter, str) or not setter:
        raise ValueError(
            f"kind {kind!r}: `setter` must be a callable or a dotted name such as "
            f"'pkg.module:func', got {setter!r}"
        )
    module_name, sep, attr = setter.partition(":")
    if not sep:
        module_name, _, attr = setter.rpartition(".")
    if not module_name or not attr:
        raise ValueError(
            f"kind {kind!r}: setter {setter!r} must look like 'pkg.module:func' or "
            "'pkg.module.func'"
        )
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(
            f"kind {kind!r}: cannot import module {module_name!r} of setter {setter!r}: {error}"
        ) from error
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"kind {kind!r}: setter {setter!r}: {module_name} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"kind {kind!r}: setter {setter!r} is not callable, got {obj!r}")
    return obj
