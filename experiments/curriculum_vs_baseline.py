"""Lookahead curriculum against the fixed-level baseline on cooperative navigation.

For one kind of noise: the curriculum without and with SkipAhead, then baselines trained from
scratch at fixed levels (those the curricula mastered) with the same budget, all evaluated
the same way (game episodes, held success rule, noise at the level, deterministic policy).

    python experiments/curriculum_vs_baseline.py --kind obs --budget 2000000 --out docs/results/cl_vs_baseline

The game is a reduced cooperative navigation (``--agents 2 --max-cycles 50``) so that PPO
masters the noise-free level within the budget on 2 cores (docs/learning.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from sb3_robust_cl.config.zoo import load_config
from sb3_robust_cl.noise.registry import get_kind
from sb3_robust_cl.run.evaluation import evaluate_run
from sb3_robust_cl.run.training import train


def config_for(kind: str | None, args: argparse.Namespace, fixed: float = 0.0, skip: bool = False):
    hyperparams: dict = {"n_timesteps": args.budget}
    if kind is not None and fixed == 0.0 and args.mode != "baseline":
        hyperparams["curriculum"] = {
            "kinds": {kind: {"step": get_kind(kind).step}},
            "threshold": args.threshold,
            "skip_ahead": skip,
            "eval_freq": args.eval_freq,
            "n_eval_episodes": args.eval_episodes,
            "probe_episodes": args.eval_episodes,
            "patience": args.patience,
        }
    if fixed:
        hyperparams["noise"] = {kind: fixed}
    return load_config(
        "ppo",
        "simple_spread_v3",
        hyperparams=hyperparams,
        env_kwargs={"N": args.agents, "max_cycles": args.max_cycles},
    )


def final_success(model_path: Path, kind: str, level: float, args: argparse.Namespace) -> dict:
    rows = evaluate_run(
        model_path,
        {kind: [level]},
        n_episodes=args.final_episodes,
        seed=7,
        print_table=False,
        output=model_path.parent / f"final_eval_{kind}_{level}",
    )
    return rows[0]


def _mastered(state: dict, kind: str) -> float | None:
    from sb3_cl_callbacks import CurriculumSchedule

    return CurriculumSchedule.from_dict(state["schedule"]).mastered.get(kind)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=("obs", "action"), required=True)
    parser.add_argument("--budget", type=int, default=2_000_000)
    parser.add_argument("--agents", type=int, default=2)
    parser.add_argument("--max-cycles", type=int, default=50)
    parser.add_argument("--threshold", type=float, default=0.9)
    parser.add_argument("--eval-freq", type=int, default=50_000)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--final-episodes", type=int, default=500)
    parser.add_argument("--patience", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mode", choices=("all", "curriculum", "baseline"), default="all")
    parser.add_argument(
        "--skip",
        choices=("both", "off", "on"),
        default="both",
        help="curriculum runs without/with SkipAhead",
    )
    parser.add_argument(
        "--from-run",
        default=None,
        help="record an existing curriculum run folder instead of training it",
    )
    parser.add_argument("--baseline-levels", type=float, nargs="*", default=None)
    parser.add_argument("--logs", default="/tmp/cl_vs_baseline_logs")
    parser.add_argument("--out", default="docs/results/cl_vs_baseline")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results_path = out / f"{args.kind}_seed{args.seed}.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {"runs": []}

    def record(row: dict) -> None:
        """Keep a finished run: in the results file at once, so an interruption loses nothing."""
        results["runs"].append(row)
        results_path.write_text(json.dumps(results, indent=2))
        print(json.dumps(row), flush=True)

    mastered_levels = [r["mastered"] for r in results["runs"] if r.get("mastered") is not None]
    if args.from_run:
        run = Path(args.from_run)
        state = json.loads((run / "curriculum" / "curriculum_state.json").read_text())
        level = _mastered(state, args.kind)
        row = {
            "method": "curriculum",
            "kind": args.kind,
            "mastered": level,
            "timesteps": state["num_timesteps"],
            "seconds": None,
            "run_dir": str(run),
            "note": "recorded from its run folder",
        }
        if level is not None:
            row["final"] = final_success(Path(state["last_model_path"]), args.kind, level, args)
            mastered_levels.append(level)
        record(row)
    skips = {"both": (False, True), "off": (False,), "on": (True,)}[args.skip]
    if args.mode in ("all", "curriculum"):
        for skip in skips:
            start = time.time()
            result = train(
                config_for(args.kind, args, skip=skip),
                log_folder=args.logs,
                seed=args.seed,
                eval_freq=0,
                curriculum_kinds=[args.kind],
                skip_ahead=skip,
                verbose=0,
            )
            level = (result.mastered or {}).get(args.kind)
            row = {
                "method": "curriculum+skipahead" if skip else "curriculum",
                "kind": args.kind,
                "mastered": level,
                "timesteps": int(result.model.num_timesteps),
                "seconds": round(time.time() - start),
                "run_dir": str(result.run_dir),
            }
            if level is not None:
                row["final"] = final_success(
                    result.mastered_model_path or result.model_path, args.kind, level, args
                )
                mastered_levels.append(level)
            record(row)
    levels = (
        args.baseline_levels
        if args.baseline_levels is not None
        else sorted(set(mastered_levels) - {0.0})
    )
    if args.mode in ("all", "baseline"):
        for level in levels:
            start = time.time()
            result = train(
                config_for(args.kind, args, fixed=level),
                log_folder=args.logs,
                seed=args.seed,
                eval_freq=0,
                verbose=0,
            )
            row = {
                "method": "baseline",
                "kind": args.kind,
                "fixed_level": level,
                "timesteps": int(result.model.num_timesteps),
                "seconds": round(time.time() - start),
                "final": final_success(result.model_path, args.kind, level, args),
                "run_dir": str(result.run_dir),
            }
            record(row)


if __name__ == "__main__":
    main()
