"""Read the Python-literal strings of rl-zoo YAML files without ``eval``.

rl-baselines3-zoo writes ``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``
and evaluates it. Here the same text is parsed into an AST and only literals, ``dict(...)``
calls, negative numbers and torch's module and optimizer classes under ``nn.``/``th.``/``torch.``
(reached through torch's own modules only) are accepted.
:func:`as_literal` writes such a value back as that text (what a run's ``config.yml`` keeps).
"""

from __future__ import annotations

import ast
import importlib
import types
from typing import Any

__all__ = ["as_literal", "holds_class", "literal"]

_TORCH_ROOTS = {"nn": "torch.nn", "th": "torch", "torch": "torch"}


def _dotted(node: ast.AST) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return None


def _torch_object(name: str, text: str) -> Any:
    root, _, rest = name.partition(".")
    if root not in _TORCH_ROOTS or not rest:
        raise ValueError(
            f"unsupported name {name!r} in {text!r}: only literals, dict(...) and nn./th. classes"
        )
    obj: Any = importlib.import_module(_TORCH_ROOTS[root])
    for attr in rest.split("."):
        # only through torch's own modules: th.utils.collect_env.subprocess.Popen is a class
        # reachable from torch, and no torch class
        if not _is_torch(obj):
            raise ValueError(
                f"{name!r} in {text!r} leaves torch ({getattr(obj, '__name__', obj)!r} is not "
                "one of its modules); only torch's module and optimizer classes, such as "
                "nn.ReLU, are allowed"
            )
        if attr.startswith("_") or not hasattr(obj, attr):
            raise ValueError(f"unknown name {name!r} in {text!r}")
        obj = getattr(obj, attr)
    import torch

    if not (
        isinstance(obj, type)
        and _is_torch(obj)
        and issubclass(obj, (torch.nn.Module, torch.optim.Optimizer))
    ):
        raise ValueError(
            f"{name!r} in {text!r} is not a torch module or optimizer class; only those (such "
            "as nn.ReLU or th.optim.Adam) are allowed"
        )
    return obj


def _is_torch(obj: Any) -> bool:
    """Whether ``obj`` is one of torch's modules, or a class defined in one."""
    if isinstance(obj, types.ModuleType):
        module = obj.__name__
    elif isinstance(obj, type):
        module = getattr(obj, "__module__", "") or ""
    else:
        return False
    return module == "torch" or module.startswith("torch.")


def _value(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _value(node.operand, text)
        if isinstance(operand, (int, float)) and not isinstance(operand, bool):
            return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_value(e, text) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(e, text) for e in node.elts)
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise ValueError(f"`**` is not supported in {text!r}")
        return {_value(k, text): _value(v, text) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(kw.arg is None for kw in node.keywords):
            raise ValueError(f"only dict(key=value, ...) is supported, got {text!r}")
        return {kw.arg: _value(kw.value, text) for kw in node.keywords}
    name = _dotted(node)
    if name is not None:
        return _torch_object(name, text)
    raise ValueError(
        f"unsupported expression in {text!r}: only literals, dict(...) and nn./th. classes"
    )


def literal(text: str) -> Any:
    """Parse ``text`` as rl-zoo would evaluate it, accepting only safe constructs.

    :raises ValueError: on syntax errors or anything but literals, ``dict(...)``, and
        torch classes such as ``nn.ReLU``.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ValueError(f"cannot parse {text!r}: {error.msg}") from None
    return _value(tree.body, text)


def holds_class(value: Any) -> bool:
    """Whether ``value`` (a literal, possibly nested) holds a class, which YAML cannot keep."""
    if isinstance(value, dict):
        return any(holds_class(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(holds_class(v) for v in value)
    return isinstance(value, type)


def _class_text(cls: type) -> str:
    import torch

    for prefix, module in (("nn", torch.nn), ("th.optim", torch.optim), ("th", torch)):
        if getattr(module, cls.__name__, None) is cls:
            return f"{prefix}.{cls.__name__}"
    module = cls.__module__
    if module == "torch" or module.startswith("torch."):
        return f"th{module[len('torch') :]}.{cls.__qualname__}"
    raise ValueError(f"{cls!r} is not a torch class: it cannot be written as a literal")


def as_literal(value: Any) -> str:
    """The text :func:`literal` reads back as ``value``: rl-zoo's ``dict(key=value, ...)`` form,
    torch classes as ``nn.ReLU`` / ``th.optim.Adam``."""
    if isinstance(value, dict):
        if all(isinstance(k, str) and k.isidentifier() for k in value):
            return "dict(" + ", ".join(f"{k}={as_literal(v)}" for k, v in value.items()) + ")"
        return "{" + ", ".join(f"{k!r}: {as_literal(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(as_literal(v) for v in value) + "]"
    if isinstance(value, tuple):
        return "(" + "".join(f"{as_literal(v)}, " for v in value).rstrip(" ") + ")"
    if isinstance(value, type):
        return _class_text(value)
    if value is None or isinstance(value, (str, int, float, bool)):
        return repr(value)
    raise ValueError(f"{value!r} cannot be written as a literal")
