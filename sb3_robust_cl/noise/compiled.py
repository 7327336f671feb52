"""The ziggurat draw of :mod:`sb3_robust_cl.noise.sampling` compiled with numba, when numba is
installed (``pip install sb3-robust-cl[fast]``; the locks install it).

It gives the same samples as the numpy draw, bit for bit, from the same generator state: the
same 32-bit halves of the same 64-bit words in the same order, the same float32 products, the
same uniform heights for the points that need the curve, and the same spares replacing the
points above it. Only where numpy's and libm's ``exp`` could differ in their last bit, and a
height falls exactly between the two, could a verdict differ: a chance of about 2**-52 per
tested point, never seen in the tests. The draw is a loop over the samples with nothing
allocated, where numpy makes about fifteen passes over preallocated arrays; that is what the
noise costs on the batched engine (``benchmarks/noise_overhead.py``).

Only ``PCG64``, the bit generator of ``numpy.random.default_rng``, is compiled in; any other
bit generator, or no numba, takes the numpy draw.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["compiled_block_draw", "use_compiled"]

_lock = threading.Lock()
_kernel: Callable[..., Any] | None = None
_compiled = False  # whether _kernel has been made (or numba found missing)
_enabled = True


def use_compiled(enabled: bool) -> None:
    """Take the compiled draw when numba is there (the default), or always the numpy one;
    both give the same samples (``benchmarks/noise_overhead.py --numpy-draw`` compares)."""
    global _enabled
    _enabled = bool(enabled)


def compiled_block_draw(rng: np.random.Generator) -> Callable[..., Any] | None:
    """The compiled block draw for ``rng``'s bit generator, or None: no numba, another bit
    generator than PCG64, or ``use_compiled(False)``. Compiled once per process, on first use
    (about a second, numba's import included)."""
    if not _enabled or type(rng.bit_generator) is not np.random.PCG64:
        return None
    global _kernel, _compiled
    if not _compiled:
        with _lock:
            if not _compiled:
                _kernel = _compile()
                _compiled = True
    return _kernel


def _compile() -> Callable[..., Any] | None:
    try:
        import numba
    except ImportError:
        return None
    interface = np.random.PCG64().ctypes  # the C functions every PCG64 shares
    next_uint64 = interface.next_uint64
    next_double = interface.next_double

    @numba.njit(nogil=True, cache=False)
    def draw_block(state, n, size, signed_scale, core, heights, spans, candidate, tested, above):
        """Fill ``candidate[:size]`` and replace the points above the curve among the first
        ``n`` by spares, as ``draw_unit_truncated_normal`` does; return how many of them were
        above it (``cut``) and how many got a spare (the rest need a fresh draw, at the
        positions ``above[filled:cut]``). ``tested`` holds a point's index, then its layer."""
        layers_and_sign = np.uint32(signed_scale.shape[0] - 1)  # 2 * LAYERS - 1: the low bits
        m = 0
        for k in range((size + 1) // 2):
            word = next_uint64(state)
            for half in range(2):
                i = 2 * k + half
                if i >= size:
                    break
                raw = np.uint32((word >> np.uint64(32 * half)) & np.uint64(0xFFFFFFFF))
                index = raw & layers_and_sign
                position = np.float32((raw >> np.uint32(8)) | np.uint32(1))
                candidate[i] = signed_scale[index] * position
                if position >= core[index]:
                    tested[m, 0] = i
                    tested[m, 1] = index >> np.uint32(1)
                    m += 1
        n_above = 0
        for j in range(m):  # the heights, in the order of the tested points
            i = tested[j, 0]
            layer = tested[j, 1]
            height = heights[layer] + next_double(state) * spans[layer]
            at = np.float64(candidate[i])
            if height >= np.exp(-0.5 * at * at):
                above[n_above] = i
                n_above += 1
        cut = 0
        while cut < n_above and above[cut] < n:
            cut += 1
        filled = 0
        spare = n
        skip = cut  # the spares above the curve (above[cut:], in order) are passed over
        while filled < cut and spare < size:
            if skip < n_above and above[skip] == spare:
                skip += 1
            else:
                candidate[above[filled]] = candidate[spare]
                filled += 1
            spare += 1
        return cut, filled

    return draw_block
