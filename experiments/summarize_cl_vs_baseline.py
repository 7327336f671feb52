"""Markdown table of experiments/curriculum_vs_baseline.py results.

python experiments/summarize_cl_vs_baseline.py docs/results/cl_vs_baseline/*.json
"""

from __future__ import annotations

import json
import sys


def main(paths: list[str]) -> None:
    print(
        "| kind | method | level | agent-steps used | wall s | success at level (500 episodes, mean +- std) |"
    )
    print("|---|---|---|---|---|---|")
    for path in paths:
        for run in json.load(open(path))["runs"]:
            level = run.get("mastered", run.get("fixed_level"))
            final = run.get("final") or {}
            label = "mastered" if run["method"] != "baseline" else "fixed"
            success = f"{final['success_mean']:.3f} +- {final['success_std']:.2f}" if final else "-"
            seconds = run.get("seconds") if run.get("seconds") is not None else "-"
            print(
                f"| {run['kind']} | {run['method']} | {label} {level} | {run['timesteps']:,} | {seconds} | {success} |"
            )


if __name__ == "__main__":
    main(sys.argv[1:])
