"""The update's main product with warm and with cold operands, one torch thread.

    python benchmarks/cold_matmul.py [--rows 3072] [--width 128] [--buffers 64]

PPO's update multiplies each 3072x128 activation by a 128x128 weight, into a fresh output and
from inputs written long before (the forward's activations, read again backward): operands
that have left the cache. This times the product into one output used again and again (warm,
as ``update_speed.py``'s replay), into ``--buffers`` outputs used in turn (cold), from cold
inputs, and both, to show how much of the update's loss to the multiplier's rate is memory.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch


def microseconds(product: Callable[[int], object], repeats: int) -> float:
    product(0)
    start = time.process_time()
    for i in range(repeats):
        product(i)
    return (time.process_time() - start) / repeats * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=3072, help="the minibatch")
    parser.add_argument("--width", type=int, default=128, help="the hidden layer")
    parser.add_argument("--buffers", type=int, default=64, help="operands used in turn")
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    weight = torch.randn(args.width, args.width)
    inputs = [torch.randn(args.rows, args.width) for _ in range(args.buffers)]
    outputs = [torch.empty(args.rows, args.width) for _ in range(args.buffers)]
    n = args.buffers
    cases = {
        "warm input, warm output": lambda i: torch.mm(inputs[0], weight.t(), out=outputs[0]),
        "warm input, cold output": lambda i: torch.mm(inputs[0], weight.t(), out=outputs[i % n]),
        "cold input, warm output": lambda i: torch.mm(inputs[i % n], weight.t(), out=outputs[0]),
        "cold input, cold output": lambda i: torch.mm(
            inputs[i % n], weight.t(), out=outputs[(7 * i) % n]
        ),
    }
    flop = 2 * args.rows * args.width * args.width
    print(f"{args.rows}x{args.width} @ {args.width}x{args.width}, {n} buffers in turn for cold")
    for name, product in cases.items():
        us = microseconds(product, args.repeats)
        print(f"{name:24s} {us / 1000:6.2f} ms   {flop / us / 1000:6.1f} GFLOP/s")


if __name__ == "__main__":
    main()
