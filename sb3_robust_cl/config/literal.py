"""Read the Python-literal strings of rl-zoo YAML files without ``eval``.

rl-baselines3-zoo writes ``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``
and evaluates it. Here the same text is parsed into an AST and only literals, ``dict(...)``
calls, negative numbers and torch classes under ``nn.``/``th.``/``torch.`` are accepted.
"""

from __future__ import annotations

import ast
import importlib
from typing import Any

__all__ = ["literal"]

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
        if attr.startswith("_") or not hasattr(obj, attr):
            raise ValueError(f"unknown name {name!r} in {text!r}")
        obj = getattr(obj, attr)
    if not isinstance(obj, type):
        raise ValueError(f"{name!r} in {text!r} is not a class; only torch classes are allowed")
    return obj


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
