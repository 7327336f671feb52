"""Truncated-normal noise, the uncertainty model of the paper (Agrawal et al. 2023).

A sample that falls outside ``truncate`` standard deviations is redrawn, not clipped, so the
noise has the shape of a truncated normal (std ``0.8796 * sigma`` at 2 sigma) and no mass
piles up at the bounds.

The draw is a ziggurat built for the truncated density itself: the region under
``exp(-x**2 / 2)`` on ``[0, truncate]`` is covered by :data:`LAYERS` horizontal rectangles of
equal area; a point drawn uniformly from their union is kept when it lies under the curve,
and its ``x`` (with a random sign) is then exactly truncated-normal. One 32-bit word of the
generator gives the rectangle, the sign and the position; about 98 % of points fall in the
part of their rectangle that lies wholly under the curve and are kept without evaluating it,
and a point above the curve is replaced by a fresh draw, so a block of samples costs a few
numpy passes over preallocated float32 arrays and no sample is ever drawn outside the bounds
(rejection of a plain normal at 2 sigma throws away 4.6 % of them, and far more at small
bounds). With numba installed the same draw runs as one compiled loop
(:mod:`sb3_robust_cl.noise.compiled`), which gives the same samples bit for bit.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from sb3_robust_cl.noise.compiled import compiled_block_draw

__all__ = [
    "LAYERS",
    "TruncatedNormalStream",
    "check_std",
    "check_truncate",
    "draw_unit_truncated_normal",
    "truncated_normal",
    "truncated_normal_std",
]

#: rectangles of the ziggurat (bits 1-7 of a 32-bit word choose one, bit 0 the sign)
LAYERS = 128
_POSITION_STEPS = 2.0**24  # the word's top 24 bits, made odd: a position in (0, 2**24)
_MARGIN = 4  # positions kept off each core's edge: float32 rounding of the product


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


class _Ziggurat(NamedTuple):
    """The tables of one truncation bound, indexed by a word's low byte ``2 * layer + sign``."""

    signed_scale: np.ndarray  # float32: +-widths[layer] / 2**24 (x = position * scale)
    core: np.ndarray  # float32: positions below it lie under the curve at every height
    heights: np.ndarray  # float64 edges of the layers, from 0 to 1
    spans: np.ndarray  # float64 heights of the layers
    widths: np.ndarray  # float64 widths of the layers (and a last 0)


@functools.lru_cache(maxsize=16)
def _ziggurat(truncate: float) -> _Ziggurat:
    """The rectangles covering ``{(x, y): 0 <= x <= truncate, y < exp(-x**2 / 2)}``.

    Rectangle ``i`` is ``[0, widths[i]] x [heights[i], heights[i + 1]]`` (heights run from 0
    to 1); its width is the curve's extent at its lower edge, ``min(truncate,
    sqrt(-2 ln heights[i]))``, so it covers the region's slice at those heights, and every
    rectangle has the same area (found by bisection: it is the one that makes the top edge 1).
    Its core, ``|x| < widths[i + 1]``, lies under the curve at every height of the rectangle.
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
    scale = (widths[:-1] / _POSITION_STEPS).astype(np.float32)
    # a position k below core gives |x| = fl(k * scale) < widths[i + 1]: rounding moves the
    # product by less than one scale step, the margin keeps it inside
    core = np.maximum(np.floor(widths[1:] / scale.astype(np.float64)) - _MARGIN, 0)
    signed_scale = np.empty(2 * LAYERS, dtype=np.float32)
    signed_scale[0::2], signed_scale[1::2] = scale, -scale
    heights_array = np.array(heights)
    return _Ziggurat(
        signed_scale,
        np.repeat(core, 2).astype(np.float32),
        heights_array,
        np.diff(heights_array),
        widths,
    )


class _Scratch:
    """Work arrays for draws of up to ``n`` samples, reused by every draw (fresh large arrays
    cost more than the arithmetic on them)."""

    def __init__(self, n: int) -> None:
        size = n + _spares(n)
        self.index = np.empty(size, dtype=np.intp)
        self.sample = np.empty(size, dtype=np.float32)
        self.position = np.empty(size, dtype=np.float32)
        self.core = np.empty(size, dtype=np.float32)
        self.edge = np.empty(size, dtype=bool)
        self.tested = np.empty((size, 2), dtype=np.int64)  # the compiled draw's
        self.above = np.empty(size, dtype=np.int64)


def _spares(n: int) -> int:
    """Candidates drawn beyond ``n`` to replace the points above the curve (~1 % of them)."""
    return n // 32 + 16


def draw_unit_truncated_normal(
    rng: np.random.Generator,
    n: int,
    truncate: float,
    out: np.ndarray | None = None,
    scratch: _Scratch | None = None,
    *,
    numpy_only: bool = False,
) -> np.ndarray:
    """``n`` unit-normal samples truncated at ``+-truncate``, float32, independent and in a
    reproducible order.

    About ``1.03 * n`` candidates come from as many 32-bit words of ``rng``; the first ``n``
    are the samples, and each of them that fell above the curve (~1 %) is replaced, in order,
    by the next spare candidate that did not (as rejection sampling redraws).

    :param rng: the seeded generator; its bit generator supplies the words.
    :param n: samples to draw.
    :param truncate: bound in sigmas (> 0).
    :param out: a float32 array of ``n`` to fill (a new one if None); with room for
        ``n + n // 32 + 16`` the spares are drawn in its tail, saving a copy.
    :param scratch: work arrays for at least ``n`` samples (a stream keeps its own).
    :param numpy_only: take the numpy draw even when the compiled one is there (the
        reference the compiled draw must equal; both give the same samples).
    """
    table = _ziggurat(truncate)
    size = n + _spares(n)
    in_place = out is not None and len(out) >= size  # room for the spares: no copy
    x = out if out is not None else np.empty(n, dtype=np.float32)
    if n == 0:
        return x[:0]
    work = scratch if scratch is not None and len(scratch.index) >= size else None
    work = work or _Scratch(n)
    index = work.index[:size]
    candidate = x[:size] if in_place else work.sample[:size]
    x = x[:n]
    kernel = None if numpy_only else compiled_block_draw(rng)
    if kernel is not None:  # the same samples, one compiled loop (noise/compiled.py)
        bit_generator = rng.bit_generator
        with bit_generator.lock:
            cut, filled = kernel(
                bit_generator.ctypes.state_address,
                n,
                size,
                table.signed_scale,
                table.core,
                table.heights,
                table.spans,
                candidate,
                work.tested,
                work.above,
            )
        if not in_place:
            x[:] = candidate[:n]
        if filled < cut:  # rare: more points above the curve than spares
            fresh = draw_unit_truncated_normal(rng, cut, truncate, numpy_only=numpy_only)
            x[work.above[filled:cut]] = fresh[: cut - filled]
        return x
    position, core, edge = work.position[:size], work.core[:size], work.edge[:size]
    raw = rng.bit_generator.random_raw((size + 1) // 2).view(np.uint32)[:size]
    np.bitwise_and(raw, 2 * LAYERS - 1, out=index, casting="unsafe")
    np.take(table.signed_scale, index, out=candidate, mode="wrap")
    np.take(table.core, index, out=core, mode="wrap")
    # the top 24 bits, made odd: k in (0, 2**24), and |x| = k / 2**24 * width strictly inside
    np.right_shift(raw, 8, out=raw)
    np.bitwise_or(raw, 1, out=raw)
    np.copyto(position, raw, casting="unsafe")
    np.greater_equal(position, core, out=edge)
    np.multiply(candidate, position, out=candidate)
    if not in_place:
        x[:] = candidate[:n]
    tested = np.flatnonzero(edge)
    if len(tested):  # test the few against the curve at a uniform height in the layer
        layer = index[tested] >> 1
        height = table.heights[layer] + rng.random(len(tested)) * table.spans[layer]
        at = candidate[tested].astype(np.float64)
        above = tested[height >= np.exp(-0.5 * at * at)]
        cut = int(np.searchsorted(above, n))
        if cut:  # replace those among the first n by the spares that are under the curve
            spare = np.ones(size - n, dtype=bool)
            spare[above[cut:] - n] = False
            pool = candidate[n:][spare]
            if len(pool) < cut:  # rare: more points above the curve than spares
                fresh = draw_unit_truncated_normal(rng, cut, truncate, numpy_only=numpy_only)
                pool = np.concatenate([pool, fresh])
            x[above[:cut]] = pool[:cut]
    return x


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
    z = draw_unit_truncated_normal(rng, n, truncate).reshape(shape)
    if std == 0:
        return np.zeros_like(z)
    return z * np.float32(std)


class TruncatedNormalStream:
    """Unit truncated-normal samples drawn from ``rng`` a block at a time and handed out in
    order: one draw per ``block`` samples instead of one per step (the wrappers' cost on the
    batched engine), the same stream for the same seed.

    :meth:`take_scaled` hands out the same samples times a level, scaled a block at a time:
    a wrapper at one level then adds its noise in a single pass a step.

    :param rng: the seeded generator that owns this stream.
    :param truncate: bound in sigmas; samples beyond it are redrawn.
    :param block: samples drawn per refill.
    """

    def __init__(self, rng: np.random.Generator, truncate: float, block: int = 16_384) -> None:
        self.rng = rng
        self.truncate = truncate
        self.block = block
        self._scratch = _Scratch(block)
        room = block + _spares(block)
        self._blocks = (np.empty(room, dtype=np.float32), np.empty(room, dtype=np.float32))
        self._scaled_blocks = (np.empty(block, dtype=np.float32), np.empty(block, dtype=np.float32))
        self._spare = 0
        self._buffer = self._blocks[0][:0]
        self._scale: np.float32 | None = None  # the level the scaled block holds from _next on
        self._next = 0

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples (float32; a view into the buffer: use it before the next
        call)."""
        if self._next + n <= len(self._buffer):
            out = self._buffer[self._next : self._next + n]
            self._next += n
            return out
        left = self._buffer[self._next :]
        if n - len(left) > self.block:  # more than a block at once
            fresh = draw_unit_truncated_normal(self.rng, n - len(left), self.truncate)
            self._buffer, self._next = fresh[:0], 0
            return np.concatenate([left, fresh])
        self._refill()
        self._next = n - len(left)
        return np.concatenate([left, self._buffer[: self._next]]) if len(left) else self._buffer[:n]

    def take_scaled(self, n: int, scale: np.float32) -> np.ndarray:
        """The next ``n`` samples times ``scale`` (float32, the same values as
        ``take(n) * scale``; a view into a buffer: use it before the next call)."""
        end = len(self._buffer)
        if self._next + n > end:
            return self.take(n) * scale
        scaled = self._scaled_blocks[self._spare]  # the scaled copy of the block in _buffer
        if self._scale is None or scale != self._scale:  # a new level: from here on
            np.multiply(self._buffer[self._next :], scale, out=scaled[self._next : end])
            self._scale = scale
        out = scaled[self._next : self._next + n]
        self._next += n
        return out

    def _refill(self) -> None:
        """Draw the next block into the buffer ``left`` does not view."""
        self._spare = 1 - self._spare
        self._buffer = draw_unit_truncated_normal(
            self.rng, self.block, self.truncate, self._blocks[self._spare], self._scratch
        )
        self._scale = None


def truncated_normal_std(truncate: float) -> float:
    """Standard deviation of a unit normal truncated at ``+-truncate`` (0.8796 at 2)."""
    pdf = math.exp(-0.5 * truncate * truncate) / math.sqrt(2 * math.pi)
    mass = math.erf(truncate / math.sqrt(2))
    return math.sqrt(1 - 2 * truncate * pdf / mass)
