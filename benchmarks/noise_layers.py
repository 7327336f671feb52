"""Where the noise's cost goes: each layer's own time a step (its ``step_async`` and
``step_wait`` minus the layer below), with all three kinds on, at 64 copies of navigation on
the batched engine.

    python benchmarks/noise_layers.py [--steps 3000] [--n-envs 64]

Means over the steps include the buffers' refills (one ziggurat draw per 16,384 samples);
medians show a step without one. A per-layer split is steadier beside other runs on the cores
than ``noise_overhead.py``'s ratio of two speeds: both layers of a step share its conditions.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import sb3_robust_cl

NOISE = {"obs": 0.5, "action": 0.5, "reward": 5.0}


def timed(layer: Any, method: str, record: list[float]) -> None:
    """Replace ``layer.method`` by a version that appends its wall time to ``record``."""
    inner: Callable[..., Any] = getattr(layer, method)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        out = inner(*args, **kwargs)
        record.append(time.perf_counter() - start)
        return out

    setattr(layer, method, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--n-envs", type=int, default=64, help="game copies")
    args = parser.parse_args()
    venv = sb3_robust_cl.make_vec_env("simple_spread_v3", args.n_envs, noise=NOISE, seed=0)
    layers = [venv]
    while hasattr(layers[-1], "venv"):
        layers.append(layers[-1].venv)
    records = {
        (i, method): [] for i in range(len(layers)) for method in ("step_async", "step_wait")
    }
    for (i, method), record in records.items():
        timed(layers[i], method, record)
    actions = np.random.default_rng(0).integers(0, 5, (args.steps, venv.num_envs))
    venv.reset()
    for record in records.values():
        record.clear()
    for step_actions in actions:
        venv.step(step_actions)
    print(f"{args.n_envs} copies of simple_spread_v3, all three kinds {NOISE}, {args.steps} steps")
    total, engine = 0.0, 0.0
    for i, layer in enumerate(layers):
        own = sum(
            np.array(records[i, m]) - (np.array(records[i + 1, m]) if i + 1 < len(layers) else 0)
            for m in ("step_async", "step_wait")
        )
        own_us = 1e6 * np.asarray(own)
        name = type(layer).__name__
        print(f"{name:22s} own {own_us.mean():7.1f} us a step (median {np.median(own_us):6.1f})")
        if "Noise" in name:
            total += own_us.mean()
        if i + 1 == len(layers):
            engine = float(np.median(own_us))
    print(
        f"the noise layers together: {total:.1f} us a step (means, refills included), "
        f"{total / engine:.3f} of the engine's median step"
    )


if __name__ == "__main__":
    main()
