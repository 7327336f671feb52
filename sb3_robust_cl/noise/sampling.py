"""Truncated-normal noise, the uncertainty model of the paper (Agrawal et al. 2023).

A sample that falls outside ``truncate`` standard deviations is redrawn, not clipped, so the
noise has the shape of a truncated normal (std ``0.8796 * sigma`` at 2 sigma) and no mass
piles up at the bounds.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "TruncatedNormalStream",
    "check_std",
    "check_truncate",
    "truncated_normal",
    "truncated_normal_std",
]


def check_std(std: float, name: str = "std") -> float:
    """Return ``std`` as a float, or raise ``ValueError`` if it is negative or not finite."""
    try:
        value = float(std)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number >= 0, got {std!r}") from None
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"`{name}` must be a finite number >= 0, got {std!r}")
    return value


def check_truncate(truncate: float) -> float:
    """Return ``truncate`` as a float, or raise ``ValueError`` unless it is finite and > 0."""
    try:
        value = float(truncate)
    except (TypeError, ValueError):
        raise ValueError(f"`truncate` must be a number > 0 (in sigmas), got {truncate!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"`truncate` must be a finite number > 0 (in sigmas), got {truncate!r}")
    return value


def truncated_normal(
    rng: np.random.Generator, shape: int | tuple[int, ...], std: float, truncate: float = 2.0
) -> np.ndarray:
    """Zero-mean normal samples of scale ``std``, redrawn wherever ``|x| > truncate * std``.

    :param rng: the seeded generator that owns this noise stream.
    :param shape: output shape.
    :param std: sigma of the untruncated normal (absolute units of the perturbed quantity).
    :param truncate: bound in sigmas; samples beyond it are redrawn.
    :return: float64 array of ``shape``; all zeros when ``std == 0``.
    """
    z = rng.standard_normal(shape)
    outside = np.abs(z) > truncate
    while outside.any():
        z[outside] = rng.standard_normal(int(outside.sum()))
        outside = np.abs(z) > truncate
    if std == 0:
        return np.zeros_like(z)
    return z * std


class TruncatedNormalStream:
    """Unit truncated-normal samples drawn from ``rng`` a block at a time and handed out in
    order: one generator call per ``block`` samples instead of one per step (the wrappers'
    cost on the batched engine), the same stream for the same seed.

    :param rng: the seeded generator that owns this stream.
    :param truncate: bound in sigmas; samples beyond it are redrawn.
    :param block: samples drawn per refill.
    """

    def __init__(self, rng: np.random.Generator, truncate: float, block: int = 16_384) -> None:
        self.rng = rng
        self.truncate = truncate
        self.block = block
        self._buffer = np.empty(0)
        self._next = 0

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples (float64; a view into the buffer: use it before the next
        call)."""
        if self._next + n > len(self._buffer):
            rest = self._buffer[self._next :]
            fresh = truncated_normal(self.rng, max(self.block, n), 1.0, self.truncate)
            self._buffer = np.concatenate([rest, fresh])
            self._next = 0
        out = self._buffer[self._next : self._next + n]
        self._next += n
        return out


def truncated_normal_std(truncate: float) -> float:
    """Standard deviation of a unit normal truncated at ``+-truncate`` (0.8796 at 2)."""
    pdf = math.exp(-0.5 * truncate * truncate) / math.sqrt(2 * math.pi)
    mass = math.erf(truncate / math.sqrt(2))
    return math.sqrt(1 - 2 * truncate * pdf / mass)
