"""A Linear+Tanh layer's elementwise work in one pass each way, compiled with numba when numba
is installed (``pip install sb3-robust-cl[fast]``; the locks install it).

After its matrix product, a fused layer of :mod:`sb3_robust_cl.fast_update` otherwise makes
four passes over the minibatch's activations forward (the bias copied into the product,
``sigmoid``, ``mul``, ``sub``) and two backward (``tanh_backward``, the bias gradient's sum).
These kernels make one each: ``out = tanh(out + bias)`` in place, and ``grad_z = grad (1 -
out^2)`` with the bias gradient summed in the same loop.

The forward's ``tanh`` is Eigen's rational approximation for float32 (``ptanh_float``: a
degree-13 odd polynomial over a degree-6 even one, its input clamped to +-7.9053, where the
ratio is 0.99999976, four float32 steps below 1). It is within 3e-7 of the exact function
everywhere, like the sigmoid form it replaces (2e-7) and PyTorch's own ``tanh`` (3e-8): the
same function at float32's resolution, computed in vector registers. ``error_model="numpy"`` lets LLVM vectorize the
division (Python's error model checks each divisor for zero, and no loop with a check
vectorizes).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["tanh_kernels", "use_compiled_kernels"]

_lock = threading.Lock()
_kernels: tuple[Callable[..., Any], Callable[..., Any]] | None = None
_compiled = False  # whether _kernels has been made (or numba found missing)
_enabled = True

# Eigen's ptanh_float (Eigen/src/Core/MathFunctionsImpl.h), in float32: the odd numerator's
# coefficients (x, x^3, ..., x^13), then the even denominator's (1, x^2, ..., x^6)
_CLAMP = np.float32(7.90531110763549805)
_ALPHA = np.array(
    [4.89352455891786e-03, 6.37261928875436e-04, 1.48572235717979e-05, 5.12229709037114e-08,
     -8.60467152213735e-11, 2.00018790482477e-13, -2.76076847742355e-16],
    dtype=np.float32,
)  # fmt: skip
_BETA = np.array(
    [4.89352518554385e-03, 2.26843463243900e-03, 1.18534705686654e-04, 1.19825839466702e-06],
    dtype=np.float32,
)


def use_compiled_kernels(enabled: bool) -> None:
    """Take the compiled kernels when numba is there (the default), or always PyTorch's ops;
    both compute the same function (``benchmarks/update_speed.py --no-kernels`` compares)."""
    if not isinstance(enabled, bool):
        raise ValueError(f"`enabled` must be True or False, got {enabled!r}")
    global _enabled
    _enabled = enabled


def tanh_kernels() -> tuple[Callable[..., Any], Callable[..., Any]] | None:
    """``(forward, backward)`` compiled kernels, or None (no numba, or
    ``use_compiled_kernels(False)``). Compiled once per process, on first use.

    - ``forward(out, bias)``: ``out[i, j] = tanh(out[i, j] + bias[j])`` in place;
    - ``backward(grad, out, grad_z, grad_bias)``: ``grad_z = grad * (1 - out**2)`` and
      ``grad_bias = grad_z.sum(0)``.

    All are C-contiguous float32 numpy arrays (``out``, ``grad``, ``grad_z`` 2-D of one shape;
    ``bias``, ``grad_bias`` 1-D of its columns).
    """
    if not _enabled:
        return None
    global _kernels, _compiled
    if not _compiled:
        with _lock:
            if not _compiled:
                _kernels = _compile()
                _compiled = True
    return _kernels


def _compile() -> tuple[Callable[..., Any], Callable[..., Any]] | None:
    try:
        import numba
    except ImportError:
        return None
    clamp = _CLAMP
    a1, a3, a5, a7, a9, a11, a13 = _ALPHA
    b0, b2, b4, b6 = _BETA
    one = np.float32(1.0)
    # no reassociation in the forward: the polynomial is evaluated as written
    options = {"nogil": True, "boundscheck": False, "error_model": "numpy"}

    @numba.njit(fastmath={"contract"}, **options)
    def forward(out, bias):  # noqa: ANN001, ANN202
        rows, cols = out.shape
        for i in range(rows):
            for j in range(cols):
                x = out[i, j] + bias[j]
                x = clamp if x > clamp else x  # a NaN stays NaN, as in tanh
                x = -clamp if x < -clamp else x
                x2 = x * x
                p = x2 * a13 + a11
                p = p * x2 + a9
                p = p * x2 + a7
                p = p * x2 + a5
                p = p * x2 + a3
                p = p * x2 + a1
                q = x2 * b6 + b4
                q = q * x2 + b2
                q = q * x2 + b0
                out[i, j] = (p * x) / q

    @numba.njit(fastmath={"contract"}, **options)
    def backward(grad, out, grad_z, grad_bias):  # noqa: ANN001, ANN202
        rows, cols = grad.shape
        for j in range(cols):
            grad_bias[j] = 0.0
        for i in range(rows):
            for j in range(cols):
                value = grad[i, j] * (one - out[i, j] * out[i, j])
                grad_z[i, j] = value
                grad_bias[j] += value

    return forward, backward
