"""Learning curve of shared-policy PPO with a shipped zoo entry: success over training.

    python experiments/learning_curve.py --env simple_spread_v3 --seed 0 \\
        --every 1000000 --episodes 1000 --out docs/results/learning/cn3_seed0

Trains the entry of ``zoo_configs/ppo.yml`` (``--hyperparams``/``--env-kwargs`` override it, in
the CLI's ``key:value`` form) and, every ``--every`` agent-steps, saves a checkpoint (model +
VecNormalize statistics) and evaluates it over ``--episodes`` game episodes (deterministic
policy, evaluation seeds disjoint from training's: ``1_000_000 + 1000 * seed + k``), printing
and appending to ``curve.jsonl``: agent-steps, wall seconds, training agent-steps/s, and the
success rate under every rule. For cooperative navigation it also reports the earlier
"covered" goal (an agent within 0.2 of every landmark, one agent may cover two) beside the
one-to-one "occupied" goal the game now uses. Re-running with the same ``--out`` resumes from
the last checkpoint.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from sb3_cl_callbacks.persist import save_model, save_vecnormalize
from sb3_robust_cl.config.zoo import load_config
from sb3_robust_cl.envs.games.success import spread_covered
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.models import build_model, load_model, load_statistics
from sb3_robust_cl.run.results import atomic_write_text

RULES = ("any", "held", "final")


def _success(model, config, n_episodes: int, seed: int, train_env, goal=None) -> dict:
    """Success by every rule over ``n_episodes`` episodes; ``goal`` replaces the game's."""
    venv = build_env(config, seed=seed, evaluation=True, n_envs=min(200, n_episodes))
    if isinstance(venv, VecNormalize):
        venv.obs_rms = train_env.obs_rms
    if goal is not None:
        venv.unwrapped._goal_met = goal
    n_agents = venv.n_agents
    verdicts: dict[str, list[bool]] = {rule: [] for rule in RULES}
    returns: list[float] = []
    obs = venv.reset()
    while len(verdicts["any"]) < n_episodes:
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        for c in np.flatnonzero(dones[::n_agents]):
            info = infos[c * n_agents]
            for rule in RULES:
                verdicts[rule].append(bool(info[f"success_{rule}"]))
            returns.append(float(info["episode"]["r"]))
    venv.close()
    out = {rule: round(float(np.mean(v[:n_episodes])), 4) for rule, v in verdicts.items()}
    out["return"] = round(float(np.mean(returns[:n_episodes])), 3)
    return out


def evaluate(model, config, n_episodes: int, seed: int, train_env) -> dict[str, float]:
    """Success by every rule; for navigation also under the earlier "covered" goal, on the
    same episodes (same seed, deterministic policy)."""
    out = _success(model, config, n_episodes, seed, train_env)
    if config.env == "simple_spread_v3":
        covered = _success(model, config, n_episodes, seed, train_env, goal=spread_covered)
        out.update({f"covered_{rule}": covered[rule] for rule in RULES})
    return out


class Checkpoints(BaseCallback):
    def __init__(self, args, config, out: Path, start_wall: float) -> None:
        super().__init__()
        self.args, self.config, self.out = args, config, out
        self.next = (args.resume_at // args.every + 1) * args.every
        self.start_wall = start_wall
        self.last_time, self.last_steps = time.time(), args.resume_at
        self.k = args.resume_at // args.every

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.args.every
        now = time.time()
        rate = (self.num_timesteps - self.last_steps) / max(now - self.last_time, 1e-9)
        ckpt = self.out / "checkpoints" / f"{self.num_timesteps}"
        ckpt.mkdir(parents=True, exist_ok=True)
        save_model(self.model, ckpt / "model.zip")
        env = self.model.get_env()
        if isinstance(env, VecNormalize):
            save_vecnormalize(env, ckpt / "vecnormalize.npz")
        self.k += 1
        seed = 1_000_000 + 1000 * self.args.seed + self.k
        row = {
            "timesteps": self.num_timesteps,
            "wall_s": round(self.args.wall_before + now - self.start_wall, 1),
            "train_steps_per_s": round(rate),
            **evaluate(self.model, self.config, self.args.episodes, seed, env),
        }
        print(json.dumps(row), flush=True)
        with (self.out / "curve.jsonl").open("a") as handle:
            handle.write(json.dumps(row) + "\n")
        atomic_write_text(self.out / "latest.txt", str(ckpt) + "\n")
        self.last_time, self.last_steps = time.time(), self.num_timesteps
        return True


def load_checkpoint(config, ckpt: Path, args):
    """A checkpoint's model and its training env, loaded without unpickling anything (the
    ``.pkl`` statistics of this script's earlier versions only with ``--trust-pickle``)."""
    env = build_env(config, seed=args.seed)
    if isinstance(env, VecNormalize):
        load_statistics(env, ckpt / "vecnormalize.npz", trust_pickle=args.trust_pickle)
    model = load_model(
        config, ckpt / "model.zip", env=env, attach=True, trust_pickle=args.trust_pickle
    )
    return model, env


def reevaluate(args, config, out: Path) -> None:
    """Evaluate every checkpoint of ``out`` again into ``curve_reevaluated.jsonl``."""
    rows = {
        r["timesteps"]: r for r in map(json.loads, (out / "curve.jsonl").read_text().splitlines())
    }
    lines = []
    for k, ckpt in enumerate(sorted((out / "checkpoints").iterdir(), key=lambda p: int(p.name))):
        model, env = load_checkpoint(config, ckpt, args)
        seed = 1_000_000 + 1000 * args.seed + k + 1
        row = {**rows.get(int(ckpt.name), {"timesteps": int(ckpt.name)})}
        row.update(evaluate(model, config, args.episodes, seed, env))
        print(json.dumps(row), flush=True)
        lines.append(json.dumps(row))
    atomic_write_text(out / "curve_reevaluated.jsonl", "\n".join(lines) + "\n")


def _overrides(pairs: list[str]) -> dict:
    import yaml

    return {k: yaml.safe_load(v) for k, v in (p.split(":", 1) for p in pairs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="simple_spread_v3")
    parser.add_argument("--config", default=None, help="zoo file (default: the shipped ppo.yml)")
    parser.add_argument("--hyperparams", nargs="*", default=[], help="key:value overrides")
    parser.add_argument("--env-kwargs", nargs="*", default=[], help="key:value game overrides")
    parser.add_argument("-n", "--total", type=int, default=None, help="default: the entry's")
    parser.add_argument("--every", type=int, default=1_000_000)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True)
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="read checkpoints of this script's earlier versions, which need unpickling",
    )
    parser.add_argument(
        "--reevaluate",
        action="store_true",
        help="evaluate the saved checkpoints again, no training",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = load_config(
        "ppo",
        args.env,
        args.config,
        hyperparams=_overrides(args.hyperparams),
        env_kwargs=_overrides(args.env_kwargs),
    )
    total = args.total or config.n_timesteps
    out = Path(args.out)
    if args.reevaluate:
        reevaluate(args, config, out)
        return
    out.mkdir(parents=True, exist_ok=True)
    latest = out / "latest.txt"
    args.resume_at, args.wall_before = 0, 0.0
    if latest.exists():
        ckpt = Path(latest.read_text().strip())
        model, env = load_checkpoint(config, ckpt, args)
        args.resume_at = model.num_timesteps
        rows = [json.loads(line) for line in (out / "curve.jsonl").read_text().splitlines()]
        args.wall_before = rows[-1]["wall_s"] if rows else 0.0
        env.seed(args.seed + args.resume_at)
        print(f"resuming from {ckpt} at {args.resume_at}", flush=True)
    else:
        env = build_env(config, seed=args.seed)
        model = build_model(config, env, seed=args.seed)  # `critic: central` included
        atomic_write_text(
            out / "setup.json",
            json.dumps({"args": vars(args), "entry": config.raw, "total": total}, default=str),
        )
    print(json.dumps({"env": config.env, "seed": args.seed, "total": total}), flush=True)
    if args.resume_at < total:
        model.learn(
            total - args.resume_at,
            callback=Checkpoints(args, config, out, time.time()),
            reset_num_timesteps=args.resume_at == 0,
        )


if __name__ == "__main__":
    main()
