"""Held success per checkpoint of several learning curves, as one Markdown table.

    python experiments/summarize_curves.py docs/results/learning/critic/*_seed*

Each folder is a ``learning_curve.py --out`` folder (its ``curve.jsonl``); columns are the
checkpoints (agent-steps), rows the folders, cells the held success over that checkpoint's
evaluation episodes; the last columns give the first checkpoint at or above 0.9 and the wall
time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--rule", default="held", choices=("held", "any", "final"))
    parser.add_argument("--threshold", type=float, default=0.9)
    args = parser.parse_args()
    curves = {}
    for folder in args.folders:
        path = Path(folder) / "curve.jsonl"
        if path.is_file():
            curves[Path(folder).name] = [json.loads(line) for line in path.read_text().splitlines()]
    steps = sorted({round(r["timesteps"] / 1e6) for rows in curves.values() for r in rows})
    print("| run | " + " | ".join(f"{s}M" for s in steps) + " | first >= 0.9 | wall |")
    print("|---|" + "---|" * (len(steps) + 2))
    for name, rows in curves.items():
        by_step = {round(r["timesteps"] / 1e6): r[args.rule] for r in rows}
        cells = [f"{by_step[s]:.3f}" if s in by_step else "" for s in steps]
        first = next((f"{s}M" for s in steps if by_step.get(s, 0) >= args.threshold), "not yet")
        wall = f"{rows[-1]['wall_s'] / 60:.0f} min" if rows else ""
        print(f"| {name} | " + " | ".join(cells) + f" | {first} | {wall} |")


if __name__ == "__main__":
    main()
