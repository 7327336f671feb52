"""SB3 callbacks of the plugin: noise levels in TensorBoard, and game-episode evaluation.

Both follow SB3's conventions (``BaseCallback``, ``self.logger.record("ns/key")``,
``evaluations.npz`` as ``EvalCallback`` writes it).
"""

from __future__ import annotations

import csv
import io
import json
import time
import zipfile
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

from sb3_cl_callbacks import nearest_attr, vecnormalize_path
from sb3_cl_callbacks.persist import (
    atomic_write_bytes,
    atomic_write_text,
    save_model,
    save_vecnormalize,
)
from sb3_robust_cl.noise.wrappers import find_noise_wrappers
from sb3_robust_cl.run.episodes import evaluate_games, good_agent_rows
from sb3_robust_cl.run.layout import checkpoint_name

__all__ = [
    "BudgetProgressBar",
    "GameEvalCallback",
    "MonitorCsvCallback",
    "NoiseLoggerCallback",
    "NumberedCheckpointCallback",
    "RunInfoCallback",
]


def read_evaluations(path: Path) -> dict[str, np.ndarray]:
    """A run's ``evaluations.npz`` (plain arrays), checked: a ``timesteps`` vector and arrays
    with one row per evaluation.

    :raises ValueError: one line naming the file, for an unreadable or malformed history.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(
            f"{str(path)!r} is not a readable evaluation history ({type(error).__name__}): "
            "move it away to resume"
        ) from None
    steps = arrays.get("timesteps")
    if steps is None or steps.ndim != 1 or not np.issubdtype(steps.dtype, np.number):
        raise ValueError(f"{str(path)!r}: no `timesteps` vector in the evaluation history")
    for key, value in arrays.items():
        if value.ndim == 0 or len(value) != len(steps):
            raise ValueError(f"{str(path)!r}: `{key}` has {value.shape[:1]} rows, not {len(steps)}")
    return arrays


class BudgetProgressBar(BaseCallback):
    """SB3's progress bar (tqdm/rich), counted in agent-steps towards the run's budget: it
    stops at the budget (the last rollout may end past it) and, when training ends early (a
    curriculum that has saturated, Ctrl-C), says where instead of freezing part way."""

    def __init__(self, budget: int) -> None:
        super().__init__()
        self.budget = int(budget)
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.rich import tqdm

        self.bar = tqdm(total=self.budget, initial=min(self.model.num_timesteps, self.budget))

    def _on_step(self) -> bool:
        shown = min(self.num_timesteps, self.budget)
        if shown > self.bar.n:
            self.bar.update(shown - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is None:
            return
        self.bar.close()
        if self.num_timesteps < self.budget:
            print(f"training ended at {self.num_timesteps:,} of {self.budget:,} agent-steps")


class NoiseLoggerCallback(BaseCallback):
    """Log ``noise/<kind>`` (the training env's current levels) and the true game-episode
    return ``rollout/true_return_mean`` (noise-free, mean over a game's good agents) at every
    rollout end, over the last ``window`` game episodes (SB3's ``ep_rew_mean`` window)."""

    def __init__(self, window: int = 100) -> None:
        super().__init__()
        self._returns: deque[float] = deque(maxlen=window)
        self._good: np.ndarray | None = None
        self._copy: np.ndarray | None = None

    def _on_training_start(self) -> None:
        self._good = good_agent_rows(self.training_env)
        copies = nearest_attr(self.training_env, "copy_index")
        n = self.training_env.num_envs
        self._copy = np.arange(n) if copies is None else np.asarray(copies)

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        infos = self.locals.get("infos")
        if dones is None or infos is None or self._good is None or self._copy is None:
            return True
        by_copy: dict[int, list[float]] = {}
        for i in np.flatnonzero(dones & self._good):
            if "episode" in infos[i]:
                by_copy.setdefault(int(self._copy[i]), []).append(infos[i]["episode"]["r"])
        # one entry per game episode: copies ending together count one each
        self._returns.extend(float(np.mean(returns)) for returns in by_copy.values())
        return True

    def _on_rollout_end(self) -> None:
        for wrapper in find_noise_wrappers(self.training_env):
            level = wrapper.std
            if isinstance(level, tuple):  # a range: its top, and its bottom beside it
                self.logger.record(f"noise/{wrapper.noise_kind}_low", level[0])
                level = level[1]
            self.logger.record(f"noise/{wrapper.noise_kind}", level)
        if self._returns:
            self.logger.record("rollout/true_return_mean", float(np.mean(self._returns)))


class GameEvalCallback(BaseCallback):
    """Every ``eval_freq`` calls, evaluate ``n_eval_episodes`` game episodes on ``eval_env``.

    Logs ``eval/success_rate``, ``eval/success_std``, ``eval/mean_reward`` (true return) and
    ``eval/mean_ep_length``; appends to ``log_path/evaluations.npz`` (EvalCallback's layout,
    with ``successes``) and ``evaluations.csv``; with ``save_best``, saves ``best_model.zip`` on a
    new best success (off under a curriculum: successes at different levels do not compare),
    with the training env's ``VecNormalize`` statistics beside it
    (``best_model_vecnormalize.npz``) when it normalises. Every file is rewritten atomically.

    Evaluations fall on a grid of agent-steps counted from the model's ``num_timesteps``; when
    a resumed run starts, the records after its model's ``num_timesteps`` (made after the
    save it resumes from) are dropped, so the history is the one of the run it continues.
    """

    def __init__(
        self,
        eval_env: VecEnv,
        *,
        eval_freq: int,
        n_eval_episodes: int = 100,
        log_path: str | Path | None = None,
        deterministic: bool = True,
        save_best: bool = True,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.save_best = save_best
        self.eval_env = eval_env
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.log_path = Path(log_path) if log_path is not None else None
        self.deterministic = deterministic
        self.best_success = -np.inf
        self.records: list[dict[str, Any]] = []
        self._catch_up: int | None = None  # a grid step whose evaluation a stop cut short

    def _on_training_start(self) -> None:
        """Keep the history up to the model's ``num_timesteps`` (a resumed run's save), the
        two files agreeing, and its best success so far; an evaluation at the save's own step
        that is not in them (a Ctrl-C inside it) is made at the first step."""
        if self.log_path is None:
            return
        saved = self.model.num_timesteps
        npz = self.log_path / "evaluations.npz"
        path = self.log_path / "evaluations.csv"
        arrays = read_evaluations(npz) if npz.exists() else None
        fields: list[str] = []
        rows: list[dict[str, Any]] = []
        if path.exists():
            with path.open(newline="") as handle:
                reader = csv.DictReader(handle)
                fields, rows = list(reader.fieldnames or []), list(reader)
        try:
            row_steps = [int(float(row["timesteps"])) for row in rows]
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"{str(path)!r} is not an evaluation history (a row without a number in "
                "`timesteps`): move it away to resume"
            ) from None
        steps = {t for t in row_steps if t <= saved}
        if arrays is not None:
            npz_steps = {int(t) for t in arrays["timesteps"] if t <= saved}
            # a stop between the two writes leaves one file a row ahead: keep what both hold
            steps = steps & npz_steps if path.exists() else npz_steps
            keep = np.isin(arrays["timesteps"], sorted(steps))
            if not keep.all():
                self._write_npz({k: v[keep] for k, v in arrays.items()})
        kept = [row for row, t in zip(rows, row_steps) if t in steps]
        if len(kept) != len(rows):
            self._write_csv(fields, kept)
        self.best_success = max((float(r["success_mean"]) for r in kept), default=-np.inf)
        calls = saved // max(self.training_env.num_envs, 1)
        if saved > 0 and self.eval_freq > 0 and calls % self.eval_freq == 0:
            if saved not in steps:
                self._catch_up = saved

    def _on_step(self) -> bool:
        if self._catch_up is not None:  # the same model as at that step: no update came yet
            at, self._catch_up = self._catch_up, None
            self.evaluate(timesteps=at)
        calls = self.model.num_timesteps // max(self.training_env.num_envs, 1)
        if self.eval_freq > 0 and calls % self.eval_freq == 0:
            self.evaluate()
        return True

    def _write_csv(self, fields: list[str], rows: list[dict[str, Any]]) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.log_path / "evaluations.csv", buffer.getvalue())

    def _write_npz(self, arrays: dict[str, np.ndarray]) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        atomic_write_bytes(self.log_path / "evaluations.npz", buffer.getvalue())

    def evaluate(self, timesteps: int | None = None) -> dict[str, Any]:
        """Evaluate now and record it at ``timesteps`` (default: the model's
        ``num_timesteps``)."""
        at = self.num_timesteps if timesteps is None else int(timesteps)
        stats = evaluate_games(
            self.model,
            self.eval_env,
            self.n_eval_episodes,
            deterministic=self.deterministic,
            train_env=self.training_env,
        )
        summary = stats.summary()
        self.logger.record("eval/success_rate", summary["success_mean"])
        self.logger.record("eval/success_std", summary["success_std"])
        self.logger.record("eval/mean_reward", summary["return_mean"])
        self.logger.record("eval/mean_ep_length", float(np.mean(stats.length)))
        self.logger.record("time/total_timesteps", at, exclude="tensorboard")
        self.logger.dump(at)
        record = {"timesteps": at, **summary}
        self.records.append(record)
        if self.verbose:
            print(
                f"eval at {at}: success {summary['success_mean']:.3f} "
                f"+- {summary['success_std']:.3f}, true return {summary['return_mean']:.2f}"
            )
        if self.log_path is not None:
            self._write(stats, record)
        return record

    def _write(self, stats: Any, record: dict[str, Any]) -> None:
        self.log_path.mkdir(parents=True, exist_ok=True)
        npz = self.log_path / "evaluations.npz"
        previous = read_evaluations(npz) if npz.exists() else {}

        def stack(key: str, row: np.ndarray) -> np.ndarray:
            if key in previous and previous[key].shape[1:] == row.shape:
                return np.concatenate([previous[key], row[None]])
            return row[None]

        self._write_npz(
            {
                "timesteps": np.append(
                    previous.get("timesteps", np.array([], int)), record["timesteps"]
                ),
                "results": stack("results", stats.true_return),
                "ep_lengths": stack("ep_lengths", stats.length),
                "successes": stack("successes", stats.success),
            }
        )
        path = self.log_path / "evaluations.csv"
        rows: list[dict[str, Any]] = []
        if path.exists():
            with path.open(newline="") as handle:
                rows = list(csv.DictReader(handle))
        self._write_csv(list(record), [*rows, record])
        if self.save_best and record["success_mean"] > self.best_success:
            self.best_success = record["success_mean"]
            best = self.log_path / "best_model.zip"
            norm = unwrap_vec_normalize(self.training_env)
            if norm is not None:
                save_vecnormalize(norm, vecnormalize_path(best), num_timesteps=self.num_timesteps)
            save_model(self.model, best)


class MonitorCsvCallback(BaseCallback):
    """The training episodes as SB3's ``Monitor`` writes them (``monitor.csv``: a ``#{json}``
    header, then ``r,l,t`` per episode), so rl-zoo's ``plot_train`` and SB3's
    ``load_results`` read a run. One row per sub-env (agent) episode, from the ``VecMonitor``
    below the noise: ``r`` the agent's noise-free return, ``l`` its length in steps (so the
    lengths sum to agent-steps, SB3's x axis), ``t`` seconds since the run started, and
    ``is_success`` (``plot_train -y success``) and ``timesteps`` (the run's agent-steps when
    it ended) as extra columns. Rows are appended and flushed as episodes end (as Monitor
    does); on resume the rows after the resumed model's ``num_timesteps`` are dropped (the
    resumed run plays those steps again), rewriting the file atomically.

    :param path: the file (``<run_dir>/monitor.csv``).
    :param env_id: the game, for the header.
    :param resume: continue the file of the run being resumed.
    """

    EXTRA_KEYS = ("is_success", "timesteps")

    def __init__(self, path: str | Path, *, env_id: str = "", resume: bool = False) -> None:
        super().__init__()
        self.path = Path(path)
        self.env_id = env_id
        self.resume = resume
        self.writer: Any = None
        self._t_start = 0.0

    def _kept_rows(self) -> str | None:
        """The file's header and rows up to the model's agent-steps, or None if unreadable."""
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines(keepends=True)
            if len(lines) < 2 or not lines[0].startswith("#"):
                return None
            json.loads(lines[0][1:])
            reader = csv.DictReader(io.StringIO("".join(lines[1:])))
            if reader.fieldnames is None or "timesteps" not in reader.fieldnames:
                return None
            out = io.StringIO()
            writer = csv.DictWriter(out, fieldnames=reader.fieldnames, lineterminator="\n")
            writer.writeheader()
            for row in reader:
                try:  # a row a kill cut short is dropped with the rows past the save
                    keep = int(float(row["timesteps"])) <= self.model.num_timesteps
                except (TypeError, ValueError):
                    keep = False
                if keep and None not in row and None not in row.values():
                    writer.writerow(row)
        except (OSError, ValueError, TypeError, KeyError, UnicodeDecodeError):
            return None
        return lines[0] + out.getvalue()

    def _on_training_start(self) -> None:
        from stable_baselines3.common.monitor import ResultsWriter

        kept = self._kept_rows() if self.resume and self.path.is_file() else None
        if kept is not None:
            self._t_start = float(json.loads(kept.splitlines()[0][1:]).get("t_start", 0.0))
            atomic_write_text(self.path, kept)
        else:
            self._t_start = time.time()
        header = {"t_start": self._t_start, "env_id": self.env_id}
        self.writer = ResultsWriter(
            str(self.path),
            header=header,
            extra_keys=self.EXTRA_KEYS,
            override_existing=kept is None,
        )

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            episode = info.get("episode")
            if episode is None:
                continue
            success = info.get("is_success")
            self.writer.write_row(
                {
                    "r": round(float(episode["r"]), 6),
                    "l": int(episode["l"]),
                    "t": round(time.time() - self._t_start, 6),
                    "is_success": "" if success is None else float(success),
                    "timesteps": self.num_timesteps,
                }
            )
        return True

    def _on_training_end(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class NumberedCheckpointCallback(BaseCallback):
    """Keep a numbered checkpoint every ``save_freq`` agent-steps, named as SB3's
    ``CheckpointCallback`` names them under rl-zoo's ``--save-freq``
    (``rl_model_<num_timesteps>_steps.zip``), each with the training env's VecNormalize
    statistics beside it (``rl_model_<steps>_steps_vecnormalize.npz``, no pickle), every file
    written atomically. The check runs at each rollout start (right after an update, so a
    checkpoint has learnt from every step its name counts) and when training ends; a
    checkpoint is due when ``num_timesteps`` has crossed a multiple of ``save_freq``, so a
    resumed run keeps the grid of the run it continues.

    :param folder: where the checkpoints go (the run folder).
    :param save_freq: agent-steps between checkpoints (at least 1).
    """

    def __init__(self, folder: str | Path, save_freq: int, verbose: int = 0) -> None:
        super().__init__(verbose=verbose)
        if isinstance(save_freq, bool) or not isinstance(save_freq, int) or save_freq < 1:
            raise ValueError(
                f"`save_freq` must be a positive integer (agent-steps), got {save_freq!r}"
            )
        self.folder = Path(folder)
        self.save_freq = save_freq
        self.saved: list[Path] = []
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.model.num_timesteps

    def _check(self) -> None:
        steps = self.model.num_timesteps
        if steps // self.save_freq > self._last // self.save_freq:
            path = self.folder / checkpoint_name(steps)
            norm = unwrap_vec_normalize(self.model.get_env())
            if norm is not None:
                save_vecnormalize(norm, vecnormalize_path(path), num_timesteps=steps)
            save_model(self.model, path)
            self.saved.append(path)
            if self.verbose >= 2:
                print(f"checkpoint: {path}")
        self._last = steps

    def _on_rollout_start(self) -> None:
        self._check()

    def _on_training_end(self) -> None:
        self._check()

    def _on_step(self) -> bool:
        return True


class RunInfoCallback(BaseCallback):
    """At the start of training, write the run's hyperparameters and noise setup to
    TensorBoard: as HParams (``hparams``, with ``eval/success_rate`` and
    ``curriculum/success_rate`` as the metrics) and as text (``run/config``: the entry as
    YAML), so a run can be read from its logs alone.

    :param config: the run's resolved entry (plain data: numbers, strings, lists, mappings).
    """

    def __init__(self, config: dict) -> None:
        super().__init__()
        self.config = config

    def _on_training_start(self) -> None:
        import yaml
        from stable_baselines3.common.logger import HParam, TensorBoardOutputFormat

        flat: dict[str, Any] = {}

        def walk(prefix: str, value: Any) -> None:
            if isinstance(value, dict):
                for key, item in value.items():
                    walk(f"{prefix}{key}/", item)
            elif isinstance(value, (bool, int, float, str)):
                flat[prefix.rstrip("/")] = value
            elif value is not None:
                flat[prefix.rstrip("/")] = str(value)

        walk("", self.config)
        metrics = {"eval/success_rate": 0.0, "curriculum/success_rate": 0.0}
        self.logger.record(
            "hparams", HParam(flat, metrics), exclude=("stdout", "log", "json", "csv")
        )
        for output in self.logger.output_formats:
            if isinstance(output, TensorBoardOutputFormat):
                text = yaml.safe_dump(self.config, sort_keys=False)
                output.writer.add_text("run/config", f"```\n{text}\n```", 0)
                output.writer.flush()

    def _on_step(self) -> bool:
        return True
