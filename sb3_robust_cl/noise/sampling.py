"""Truncated-normal noise, the uncertainty model of the paper (Agrawal et al. 2023).

A sample that falls outside ``truncate`` standard deviations is redrawn, not clipped, so the
noise has the shape of a truncated normal (std ``0.8796 * sigma`` at 2 sigma) and no mass
piles up at the bounds.

The draw is a ziggurat built for the truncated density itself: the region under
``exp(-x**2 / 2)`` on ``[0, truncate]`` is covered by :data:`LAYERS` horizontal rectangles of
equal area; a point drawn uniformly from their union is kept when it lies under the curve,
and its ``x`` (with a random sign) is then exactly truncated-normal. One 32-bit word of the
generator gives the rectangle, the sign and the position; about 99 % of points fall in the
part of their rectangle that lies wholly under the curve and are kept without evaluating it,
so a sample costs a few numpy passes over float32 arrays and no sample is ever drawn outside
the bounds (rejection of a plain normal at 2 sigma throws away 4.6 % of them, and far more at
small bounds).
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "LAYERS",
    "TruncatedNormalStream",
    "check_std",
    "check_truncate",
    "draw_unit_truncated_normal",
    "truncated_normal",
    "truncated_normal_std",
]

#: rectangles of the ziggurat (the low 8 bits of a 32-bit word choose one)
LAYERS = 256
_POSITION_STEPS = 2.0**24  # the word's top 24 bits give an odd position in (-2**24, 2**24)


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


@functools.lru_cache(maxsize=16)
def _ziggurat(truncate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rectangles covering ``{(x, y): 0 <= x <= truncate, y < exp(-x**2 / 2)}``.

    Rectangle ``i`` is ``[0, widths[i]] x [heights[i], heights[i + 1]]`` (heights run from 0
    to 1); its width is the curve's extent at its lower edge, ``min(truncate,
    sqrt(-2 ln heights[i]))``, so it covers the region's slice at those heights, and every
    rectangle has the same area (found by bisection: it is the one that makes the top edge 1).

    :return: ``(scale_and_core, widths, heights)``: per rectangle the float32 pair
        (``widths[i] / 2**24``, the largest ``|x|`` that is under the curve at every height of
        the rectangle, rounded down), then the float64 edges.
    """
    floor_height = math.exp(-0.5 * truncate * truncate)

    def width(height: float) -> float:
        return truncate if height <= floor_height else math.sqrt(-2.0 * math.log(height))

    def top_edge(area: float) -> float:
        height = 0.0
        for _ in range(LAYERS):
            if height >= 1.0:
                return math.inf
            height += area / width(height)
        return height

    low, high = 0.0, truncate / LAYERS  # the region's area is below truncate * 1
    for _ in range(80):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if top_edge(middle) > 1.0 else (middle, high)
    area = low
    heights = [0.0]
    for _ in range(LAYERS - 1):
        heights.append(heights[-1] + area / width(heights[-1]))
    heights.append(1.0)
    widths = np.array([width(h) for h in heights[:-1]] + [0.0])
    scale_and_core = np.empty((LAYERS, 2), dtype=np.float32)
    scale_and_core[:, 0] = widths[:-1] / _POSITION_STEPS
    core = widths[1:].astype(np.float32)
    scale_and_core[:, 1] = np.where(core > widths[1:], np.nextafter(core, np.float32(0)), core)
    return scale_and_core, widths, np.array(heights)


def draw_unit_truncated_normal(rng: np.random.Generator, words: int, truncate: float) -> np.ndarray:
    """Unit-normal samples truncated at ``+-truncate``, float32, from ``words`` 32-bit words
    of ``rng``: about ``0.99 * words`` of them (the points that fell above the curve are
    dropped, as rejection sampling does), independent and in a reproducible order.

    :param rng: the seeded generator; its bit generator supplies the words.
    :param words: candidates to draw.
    :param truncate: bound in sigmas (> 0).
    """
    scale_and_core, _, heights = _ziggurat(truncate)
    raw = rng.bit_generator.random_raw((words + 1) // 2).view(np.uint32)[:words]
    layer = raw.view(np.uint8)[0 if np.little_endian else 3 :: 4]  # each word's low byte
    # the top 24 bits as a signed integer k, and x = (2k + 1) / 2**24 * width: symmetric about
    # 0 and strictly inside (-width, width)
    x = ((raw.view(np.int32) >> 7) | 1).astype(np.float32)
    scale, core = np.take(scale_and_core, layer, axis=0).T
    x *= scale
    outside_core = np.flatnonzero(np.abs(x) >= core)
    keep = np.ones(words, dtype=bool)
    if len(outside_core):  # test the few against the curve at a uniform height in the layer
        rect = layer[outside_core].astype(np.intp)
        height = heights[rect] + rng.random(len(outside_core)) * (heights[rect + 1] - heights[rect])
        edge = x[outside_core].astype(np.float64)
        keep[outside_core] = height < np.exp(-0.5 * edge * edge)
    return x[keep]


def truncated_normal(
    rng: np.random.Generator, shape: int | tuple[int, ...], std: float, truncate: float = 2.0
) -> np.ndarray:
    """Zero-mean normal samples of scale ``std``, truncated at ``|x| <= truncate * std``.

    :param rng: the seeded generator that owns this noise stream.
    :param shape: output shape.
    :param std: sigma of the untruncated normal (absolute units of the perturbed quantity).
    :param truncate: bound in sigmas; samples beyond it are redrawn.
    :return: float32 array of ``shape``; all zeros when ``std == 0``.
    """
    n = math.prod((shape,) if isinstance(shape, int) else shape)
    parts, have = [], 0
    while have < n:
        parts.append(draw_unit_truncated_normal(rng, n - have + 16 + (n - have) // 64, truncate))
        have += len(parts[-1])
    z = np.concatenate(parts)[:n].reshape(shape)
    if std == 0:
        return np.zeros_like(z)
    return z * np.float32(std)


class TruncatedNormalStream:
    """Unit truncated-normal samples drawn from ``rng`` a block at a time and handed out in
    order: one draw per ``block`` samples instead of one per step (the wrappers' cost on the
    batched engine), the same stream for the same seed.

    :param rng: the seeded generator that owns this stream.
    :param truncate: bound in sigmas; samples beyond it are redrawn.
    :param block: candidates drawn per refill (about 99 % of them become samples).
    """

    def __init__(self, rng: np.random.Generator, truncate: float, block: int = 16_384) -> None:
        self.rng = rng
        self.truncate = truncate
        self.block = block
        self._buffer = np.empty(0, dtype=np.float32)
        self._next = 0

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples (float32; a view into the buffer: use it before the next
        call)."""
        if self._next + n > len(self._buffer):
            parts = [self._buffer[self._next :]]
            have = len(parts[0])
            while have < n:
                parts.append(
                    draw_unit_truncated_normal(self.rng, max(self.block, n), self.truncate)
                )
                have += len(parts[-1])
            self._buffer = np.concatenate(parts)
            self._next = 0
        out = self._buffer[self._next : self._next + n]
        self._next += n
        return out


def truncated_normal_std(truncate: float) -> float:
    """Standard deviation of a unit normal truncated at ``+-truncate`` (0.8796 at 2)."""
    pdf = math.exp(-0.5 * truncate * truncate) / math.sqrt(2 * math.pi)
    mass = math.erf(truncate / math.sqrt(2))
    return math.sqrt(1 - 2 * truncate * pdf / mass)
