"""``sb3-robust-cl train``: one run from a zoo entry, in rl-zoo's layout.

Reads top to bottom like the experiment it runs: resolve the config, build the training and
evaluation envs, build the model, attach callbacks (nothing is written until here, so a bad
entry leaves no run folder), make the run folder, learn, save.

Run folder ``<log_folder>/<algo>/<env>_<N>/``::

    <env>.zip                the model: saved every ``save_freq`` agent-steps or
                             ``save_minutes`` (whichever comes first), and at the end
    best_model.zip           best evaluation success (not under a curriculum), with
                             best_model_vecnormalize.npz when ``normalize`` is on
    rl_model_<N>_steps.zip   numbered checkpoints every ``checkpoint_freq`` agent-steps
                             (``--save-freq``; rl-zoo's names), with
                             rl_model_<N>_steps_vecnormalize.npz when ``normalize`` is on
    evaluations.npz/.csv     evaluation history (EvalCallback's npz layout, plus successes)
    monitor.csv              with ``monitor_csv``: training episodes as SB3's Monitor
                             writes them (rl-zoo's plot_train reads it)
    <env>/config.yml         the entry as used (hyperparameters after overrides)
    <env>/args.yml           the command's arguments
    <env>/vecnormalize.npz   VecNormalize statistics of <env>.zip, when ``normalize`` is on
    command.txt              the command line
    curriculum/              checkpoints per mastered level set (each with its
                             <name>_vecnormalize.npz when ``normalize`` is on), latest_model.zip
                             and curriculum_state.json

Every file is written atomically (temporary file, fsync, rename; ``sb3_cl_callbacks.persist``),
so ``kill -9`` at any moment leaves whole files, and ``--resume`` continues from the newest
saved model (``<env>.zip`` or ``curriculum/latest_model.zip``, by their ``num_timesteps``).
"""

from __future__ import annotations

import os
import re
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure as configure_logger
from stable_baselines3.common.utils import get_latest_run_id
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_cl_callbacks import (
    LATEST_MODEL_FILE,
    CurriculumCallback,
    PeriodicCheckpointCallback,
)
from sb3_cl_callbacks.persist import (
    atomic_write_text,
    load_weights,
    remove_stale_temp_files,
    save_model,
    save_vecnormalize,
)
from sb3_cl_callbacks.registry import DEFAULT_ALGORITHM, schedule_class
from sb3_cl_callbacks.settings import SETTINGS
from sb3_robust_cl.config.curriculum import curriculum_settings
from sb3_robust_cl.config.literal import as_literal, holds_class
from sb3_robust_cl.config.zoo import (
    RunConfig,
)
from sb3_robust_cl.fast_update import speed_up
from sb3_robust_cl.noise.levels import describe_levels
from sb3_robust_cl.run.cadence import DEFAULT_EVAL_FREQ, DEFAULT_SAVE_FREQ, DEFAULT_SAVE_MINUTES
from sb3_robust_cl.run.callbacks import (
    BudgetProgressBar,
    GameEvalCallback,
    MonitorCsvCallback,
    NoiseLoggerCallback,
    NumberedCheckpointCallback,
    RunInfoCallback,
)
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.episodes import evaluate_games
from sb3_robust_cl.run.layout import (
    ARGS_FILE,
    COMMAND_FILE,
    CONFIG_FILE,
    CURRICULUM_DIR,
    MONITOR_FILE,
    STATISTICS_FILE,
    next_run_dir,
    statistics_path,
)
from sb3_robust_cl.run.models import build_model, load_model, load_statistics, saved_timesteps
from sb3_robust_cl.run.versions import VERSIONS_FILE, current_versions, warn_on_drift

__all__ = [
    "DEFAULT_EVAL_FREQ",
    "DEFAULT_SAVE_FREQ",
    "DEFAULT_SAVE_MINUTES",
    "TrainResult",
    "check_run",
    "plain_yaml",
    "train",
]


@dataclass
class TrainResult:
    """Where a run went and what it reached."""

    run_dir: Path
    model_path: Path
    model: BaseAlgorithm
    interrupted: bool = False
    mastered: dict[str, float | None] | None = None
    mastered_model_path: Path | None = None  # the checkpoint that mastered the final levels
    final_eval: dict[str, Any] = field(default_factory=dict)
    tensorboard_dir: Path | None = None


def eval_cadence(eval_freq: int | None, curriculum: Mapping[str, Any] | None) -> tuple[int, int]:
    """Agent-steps between the plain evaluations (0: off) and between the curriculum's.

    ``--eval-freq`` sets both; without it the plain evaluation runs every
    :data:`DEFAULT_EVAL_FREQ` and the curriculum at its block's ``eval_freq`` (else the same
    default). ``--eval-freq -1`` turns the plain evaluation off; the curriculum, which cannot
    run without evaluations, keeps its block's cadence.
    """
    plain = DEFAULT_EVAL_FREQ if eval_freq is None else max(int(eval_freq), 0)
    block = dict(curriculum or {})
    if eval_freq is not None and eval_freq > 0:
        return plain, int(eval_freq)
    return plain, int(block.get("eval_freq") or DEFAULT_EVAL_FREQ)


def plain_yaml(value: Any) -> Any:
    """``value`` as YAML keeps it; a mapping holding torch classes (``--hyperparams
    'policy_kwargs:dict(activation_fn=nn.ReLU)'``) as rl-zoo's ``dict(...)`` text, which the
    config reads back."""
    if isinstance(value, Mapping):
        return {
            str(k): as_literal(dict(v))
            if isinstance(v, Mapping) and holds_class(dict(v))
            else plain_yaml(v)
            for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [plain_yaml(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


def as_saved_yaml(value: Any) -> Any:
    """``value`` as a run's YAML files give it back (:func:`plain_yaml`, dumped and read):
    what a comparison with a saved ``config.yml`` or ``args.yml`` needs (tuples are lists)."""
    return yaml.safe_load(yaml.safe_dump({"v": plain_yaml(value)}))["v"]


def _dump_yaml(path: Path, data: Any) -> None:
    atomic_write_text(
        path, yaml.safe_dump(plain_yaml(data), sort_keys=False, default_flow_style=None)
    )


#: settings this run sets from its own flags (the cadence, --eval-episodes), not the block's alone
_RUN_SET = ("eval_freq", "n_eval_episodes", "probe_episodes")
#: the block's settings every curriculum callback takes, and the lookahead schedule's own
_CALLBACK_KEYS = tuple(
    k for k, s in SETTINGS.items() if not (s.schedule or s.lookahead_only) and k not in _RUN_SET
)
_LOOKAHEAD_KEYS = tuple(
    k for k, s in SETTINGS.items() if (s.schedule or s.lookahead_only) and k not in _RUN_SET
)


def _curriculum_callback(
    curriculum: Mapping[str, Any],
    eval_env: VecEnv,
    *,
    eval_freq: int,
    eval_episodes: int,
    n_sub_envs: int,
    save_path: Path,
    resume: bool,
    trust_pickle: bool,
    verbose: int,
) -> CurriculumCallback:
    """The curriculum callback of a checked block: the lookahead (the default) or the
    ``algorithm`` it names, built from ``sb3_cl_callbacks.SCHEDULES``."""
    # the block's settings as checked; the rest take the callback's defaults (its settings
    # table), but for the episode counts: this run's --eval-episodes
    given = {k: curriculum[k] for k in SETTINGS if curriculum.get(k) is not None}
    common: dict[str, Any] = dict(
        {k: given[k] for k in _CALLBACK_KEYS if k in given},
        eval_freq=max(eval_freq // n_sub_envs, 1),
        n_eval_episodes=int(given.get("n_eval_episodes", eval_episodes)),
        save_path=save_path,
        evaluate_fn=lambda m, venv, n, det: (
            evaluate_games(m, venv, n, deterministic=det, train_env=m.get_env()).success_rate
        ),
        resume=resume,
        trust_pickle=trust_pickle,
        verbose=verbose,
    )
    algorithm = curriculum.get("algorithm", DEFAULT_ALGORITHM)
    if algorithm != DEFAULT_ALGORITHM:
        schedule = {
            k: curriculum[k]
            for k in ("algorithm", *schedule_class(algorithm).config_keys)  # the schedule's own
            if k in curriculum
        }
        return CurriculumCallback.from_config(eval_env, schedule, **common)
    return CurriculumCallback(
        eval_env,
        curriculum["kinds"],  # each kind's skip_ahead comes from the registry
        probe_episodes=int(given.get("probe_episodes", eval_episodes)),
        **{k: given[k] for k in _LOOKAHEAD_KEYS if k in given},
        **common,
    )


def _user_callbacks(config: RunConfig) -> list[BaseCallback]:
    out = []
    for cls, kwargs in config.callbacks:
        try:
            out.append(cls(**kwargs))
        except (TypeError, ValueError, AssertionError) as error:
            raise ValueError(
                f"callback {cls.__name__}{kwargs}: {type(error).__name__}: {error}"
            ) from None
    return out


def check_run(
    config: RunConfig,
    *,
    curriculum_kinds: Sequence[str] | None = None,
    skip_ahead: bool | None = None,
    eval_freq: int | None = None,
    eval_episodes: int = 100,
) -> None:
    """Build what :func:`train` would (envs, model, curriculum, callbacks) and throw it away:
    a config that would fail in ``train`` fails here, in one line, without training or
    writing anything (``sweep --dry-run`` runs it for every run of a sweep)."""
    curriculum = curriculum_settings(config, curriculum_kinds, skip_ahead)
    _, cl_freq = eval_cadence(eval_freq, curriculum)
    env = build_env(config, seed=0)
    eval_env = build_env(config, seed=1, evaluation=True)
    try:
        build_model(config, env, seed=0, quiet=True)
        if curriculum is not None:
            _curriculum_callback(
                curriculum,
                eval_env,
                eval_freq=cl_freq,
                eval_episodes=eval_episodes,
                n_sub_envs=env.num_envs,
                save_path=Path("unused"),
                resume=False,
                trust_pickle=False,
                verbose=0,
            )
        _user_callbacks(config)
    finally:
        env.close()
        eval_env.close()


RUN_LOCK = ".train.lock"


def lock_run_dir(run_dir: Path) -> IO[str]:
    """Hold ``run_dir``'s lock while this process trains in it (released when the returned
    file closes, or the process dies, even by SIGKILL): a second ``train --resume`` of the same
    folder is refused, as a second sweep driver is.

    :raises ValueError: another process holds it.
    """
    import fcntl

    handle = open(run_dir / RUN_LOCK, "a+")  # noqa: SIM115 - held for the run, closed after
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise ValueError(
            f"another process is training in {str(run_dir)!r}: wait for it to end (two "
            "trainings of one run folder would write the same files)"
        ) from None
    return handle


def check_no_links(run_dir: Path) -> None:
    """Refuse a run folder that holds a symbolic link: a resume writes only inside its folder,
    and a link (a crafted or copied folder) would send those writes elsewhere."""
    for folder, dirs, files in os.walk(run_dir, followlinks=False):
        for name in (*dirs, *files):
            path = Path(folder) / name
            if path.is_symlink():
                raise ValueError(
                    f"run folder {str(run_dir)!r} holds a symbolic link {str(path)!r} -> "
                    f"{os.readlink(path)!r}: a resume writes only inside its own folder; "
                    "replace the link by the file it points to"
                )


def check_no_links_below(root: Path, path: Path) -> None:
    """Refuse ``path`` when a folder between ``root`` (the folder the user gave, e.g. ``-f``)
    and it is a symbolic link: the writes meant for ``root`` would land in the link's target."""
    current = Path(root)
    for part in Path(path).relative_to(root).parts:
        current = current / part
        if current.is_symlink():
            raise ValueError(
                f"{str(current)!r} is a symbolic link (-> {os.readlink(current)!r}) inside "
                f"{str(root)!r}: the run writes only inside the folder it was given; replace "
                "the link by a folder, or give its target as the folder"
            )


TENSORBOARD_FILE = "tensorboard_run.txt"
#: in a TensorBoard run folder: the run folder that logs there (what lets ``--resume`` follow a
#: run's saved ``tensorboard_log`` without ``-tb``: only to where that very run logged)
TENSORBOARD_OWNER_FILE = "sb3_robust_cl_run.txt"


def tensorboard_owner(tb_run: Path) -> Path | None:
    """The run folder that logs to the TensorBoard folder ``tb_run``, or None if none said so."""
    try:
        text = (Path(tb_run) / TENSORBOARD_OWNER_FILE).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return Path(text) if text else None


def recorded_tensorboard_run(run_dir: Path, env: str, algo: str, tb_dir: Path) -> Path | None:
    """The TensorBoard folder the run in ``run_dir`` recorded (``<env>/tensorboard_run.txt``)
    when it is an ``<ALGO>_<N>`` folder of ``tb_dir``, else None: a run folder's file is
    followed only to a run folder of that TensorBoard root."""
    try:
        text = (run_dir / env / TENSORBOARD_FILE).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    folder = Path(text.strip())
    if re.fullmatch(rf"{algo.upper()}_\d+", folder.name) and (
        folder.parent.resolve() == tb_dir.resolve()
    ):
        return folder
    return None


def _tensorboard_run(run_dir: Path, config: RunConfig, tb_dir: Path, *, resume: bool) -> Path:
    """The TensorBoard folder this run logs to: a new ``<ALGO>_<N>`` under ``tb_dir`` (SB3's
    numbering), or, on resume, the one the run recorded (``<env>/tensorboard_run.txt``), so a
    resumed run appends to its own curves and never to the newest folder of another run."""
    name = config.algo.upper()
    recorded = run_dir / config.env / TENSORBOARD_FILE
    if resume and recorded.is_file():
        folder = recorded_tensorboard_run(run_dir, config.env, config.algo, tb_dir)
        if folder is not None:
            return folder
        print(
            f"note: {str(recorded)!r} does not name a {name}_<N> folder of {str(tb_dir)!r}: "
            "the resumed run logs to a new one",
            file=sys.stderr,
        )
    return tb_dir / f"{name}_{get_latest_run_id(str(tb_dir), name) + 1}"


def _start_line(
    config: RunConfig,
    run_dir: Path,
    seed: int,
    curriculum: Mapping[str, Any] | None,
    *,
    resumed_at: int | None,
) -> str:
    """What ``train`` says before the first step: run folder, game, budget, seed, noise."""
    if curriculum is not None:
        what = f"curriculum over {', '.join(curriculum.get('kinds') or {})}"
    else:
        levels = describe_levels(config.noise)
        what = f"noise {levels}" if levels else "no noise"
    start = f"resumed at {resumed_at:,}" if resumed_at is not None else "from step 0"
    return (
        f"train: {config.algo} on {config.env} ({config.critic} critic), "
        f"{config.n_timesteps:,} agent-steps ({start}), seed {seed}, {what}; run folder {run_dir}"
    )


def _claim_run_dir(run_dir: Path) -> None:
    try:
        run_dir.mkdir(parents=True, exist_ok=False)
    except FileExistsError:
        raise ValueError(
            f"another run took {str(run_dir)!r} meanwhile: run the command again"
        ) from None


def train(
    config: RunConfig,
    *,
    log_folder: str | Path = "logs",
    tensorboard_log: str | Path | None = None,
    seed: int | None = None,
    eval_freq: int | None = None,
    eval_episodes: int = 100,
    final_eval_episodes: int = 0,
    progress: bool = False,
    curriculum_kinds: Sequence[str] | None = None,
    skip_ahead: bool | None = None,
    resume: str | Path | None = None,
    init_model: str | Path | None = None,
    args: Mapping[str, Any] | None = None,
    verbose: int = 1,
    save_freq: int = DEFAULT_SAVE_FREQ,
    save_minutes: float = DEFAULT_SAVE_MINUTES,
    checkpoint_freq: int = 0,
    eval_config: RunConfig | None = None,
    monitor_csv: bool = False,
    trust_pickle: bool = False,
) -> TrainResult:
    """Train ``config.algo`` on ``config.env``; see the module doc for what is written where.

    :param eval_freq: agent-steps between evaluations, for the plain evaluation and the
        curriculum (divided by the sub-env count, as rl-zoo does); ``None``: 25000 for the
        plain one, the curriculum block's ``eval_freq`` for the curriculum (see
        :func:`eval_cadence`); 0 or less turns the plain evaluation off.
    :param final_eval_episodes: game episodes of a last evaluation after training (0: none).
    :param curriculum_kinds: run the lookahead curriculum over these kinds.
    :param resume: a run folder to continue (same folder, same curriculum state).
    :param init_model: a model zip of this project's own (e.g. a shared noise-free model, or
        ``train -i/--trained-agent``) whose weights (and optimiser state) the new model starts
        from, read without unpickling, with the VecNormalize statistics saved beside it; the
        hyperparameters, schedules, step count and budget are this run's own.
    :param save_freq: agent-steps between saves of ``<env>.zip``, its VecNormalize statistics
        and the curriculum state (0 or less: none by steps).
    :param save_minutes: minutes between the same saves (0 or less: none by time); whichever of
        the two comes first. A model is also saved when training starts and when it ends.
    :param checkpoint_freq: agent-steps between numbered checkpoints
        ``rl_model_<steps>_steps.zip`` kept in the run folder (rl-zoo's ``--save-freq``;
        0 or less: none).
    :param eval_config: the config the evaluation env is built from (rl-zoo's
        ``--eval-env-kwargs``: ``config`` with other game options); ``None``: ``config``.
    :param monitor_csv: write the training episodes to ``monitor.csv`` in SB3's ``Monitor``
        format (:class:`~sb3_robust_cl.run.callbacks.MonitorCsvCallback`), which rl-zoo's
        ``plot_train`` reads.
    :param trust_pickle: on ``resume``, let the saved files be unpickled (only for files you
        trust; this project's own runs never need it).
    """
    import torch

    torch.set_num_threads(1)  # measured no slower here, and leaves the other core free
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**31))
    curriculum = curriculum_settings(config, curriculum_kinds, skip_ahead)
    plain_freq, cl_freq = eval_cadence(eval_freq, curriculum)
    tb_dir = Path(tensorboard_log) / config.env if tensorboard_log else None

    # build everything first: a bad entry fails here, before a run folder exists
    env = build_env(config, seed=seed)
    try:
        eval_env = build_env(eval_config or config, seed=seed + 10_000, evaluation=True)
    except BaseException:
        env.close()
        raise
    try:
        _check_spaces(env, eval_env)
        run_lock = None
        if resume:
            run_dir = Path(resume)
            check_no_links(run_dir)
            run_lock = lock_run_dir(run_dir)
            model = _load_for_resume(run_dir, config, env, trust_pickle)
            model.tensorboard_log = str(tb_dir) if tb_dir else None
            env.seed(seed + model.num_timesteps)  # fresh streams, not a replay of the run's start
            eval_env.seed(seed + 10_000 + model.num_timesteps)
        else:
            run_dir = next_run_dir(log_folder, config.algo, config.env)
            check_no_links_below(Path(log_folder), run_dir)
            model = build_model(
                config, env, seed=seed, tensorboard_log=str(tb_dir) if tb_dir else None
            )
            if init_model is not None:
                _start_from(model, env, Path(init_model), config.env, trust_pickle)

        n_sub_envs = env.num_envs
        callbacks: list[BaseCallback] = [NoiseLoggerCallback()]
        if monitor_csv:
            callbacks.append(
                MonitorCsvCallback(run_dir / MONITOR_FILE, env_id=config.env, resume=bool(resume))
            )
        if tb_dir is not None:
            callbacks.append(
                RunInfoCallback(plain_yaml({"algo": config.algo, "env": config.env, **config.raw}))
            )
        if plain_freq > 0:
            callbacks.append(
                GameEvalCallback(
                    eval_env,
                    eval_freq=max(plain_freq // n_sub_envs, 1),
                    n_eval_episodes=eval_episodes,
                    log_path=run_dir,
                    save_best=curriculum is None,
                    # under a curriculum its own evaluations are the ones printed (these, at the
                    # training levels on other episodes, go to TensorBoard and evaluations.csv)
                    verbose=verbose if curriculum is None else 0,
                )
            )
        curriculum_callback = None
        if curriculum is not None:
            curriculum_callback = _curriculum_callback(
                curriculum,
                eval_env,
                eval_freq=cl_freq,
                eval_episodes=eval_episodes,
                n_sub_envs=n_sub_envs,
                save_path=run_dir / CURRICULUM_DIR,
                resume=bool(resume),
                trust_pickle=trust_pickle,
                verbose=verbose,
            )
            callbacks.append(curriculum_callback)
        callbacks.extend(_user_callbacks(config))
        if checkpoint_freq > 0:
            callbacks.append(NumberedCheckpointCallback(run_dir, checkpoint_freq, verbose=verbose))
        model_path = run_dir / f"{config.env}.zip"
        stats_path = run_dir / config.env / STATISTICS_FILE
        saver = PeriodicCheckpointCallback(
            model_path,
            stats_path=stats_path,
            save_freq=save_freq,
            save_seconds=60.0 * save_minutes,
            on_save=[curriculum_callback.save_state] if curriculum_callback else [],
        )
        callbacks.append(saver)  # last: it saves after the curriculum has set up

        tb_run = None
        if tb_dir is not None:
            tb_run = _tensorboard_run(run_dir, config, tb_dir, resume=bool(resume))
            check_no_links_below(Path(tensorboard_log), tb_dir / tb_run.name)
            model.set_logger(configure_logger(str(tb_run), ["tensorboard"]))
            if tensorboard_owner(tb_run) is None:
                atomic_write_text(tb_run / TENSORBOARD_OWNER_FILE, f"{run_dir.resolve()}\n")
        if resume:
            remove_stale_temp_files(run_dir)  # a killed writer's leftovers
            warn_on_drift(run_dir, config.env, "the resumed run")
        else:
            _claim_run_dir(run_dir)
            run_lock = lock_run_dir(run_dir)
            _dump_yaml(
                run_dir / config.env / CONFIG_FILE,
                {"algo": config.algo, "env": config.env, **config.raw},
            )
            _dump_yaml(run_dir / config.env / ARGS_FILE, {**(args or {}), "seed": seed})
            atomic_write_text(
                run_dir / COMMAND_FILE, " ".join(shlex.quote(a) for a in sys.argv) + "\n"
            )
            _dump_yaml(run_dir / config.env / VERSIONS_FILE, current_versions())
        if tb_run is not None:
            atomic_write_text(run_dir / config.env / TENSORBOARD_FILE, str(tb_run) + "\n")

        remaining = config.n_timesteps - (model.num_timesteps if resume else 0)
        if verbose >= 1:
            print(
                _start_line(
                    config,
                    run_dir,
                    seed,
                    curriculum,
                    resumed_at=model.num_timesteps if resume else None,
                )
            )
        if progress:
            callbacks.append(BudgetProgressBar(config.n_timesteps))
        interrupted = False
        try:
            model.learn(
                max(remaining, 0),
                callback=callbacks,
                progress_bar=False,
                tb_log_name=config.algo.upper(),
                reset_num_timesteps=not resume,
            )
        except KeyboardInterrupt:
            interrupted = True
        finally:
            _save_final(model, model_path, stats_path, curriculum_callback)
            run_lock.close()
        result = TrainResult(
            run_dir,
            model_path,
            model,
            interrupted=interrupted,
            tensorboard_dir=tb_dir,
            mastered=curriculum_callback.mastered if curriculum_callback else None,
        )
        if curriculum_callback is not None and curriculum_callback.last_model_path:
            result.mastered_model_path = Path(curriculum_callback.last_model_path)
        if final_eval_episodes > 0 and not interrupted:
            result.final_eval = evaluate_games(
                model, eval_env, final_eval_episodes, train_env=model.get_env()
            ).summary()
        return result
    finally:  # on every exit path: a failure, Ctrl-C, or the end
        env.close()
        eval_env.close()


def _check_spaces(env: VecEnv, eval_env: VecEnv) -> None:
    """The evaluation env (``--eval-env-kwargs``) must take the policy the training env trains."""
    for what in ("observation_space", "action_space"):
        train_space, eval_space = getattr(env, what), getattr(eval_env, what)
        if train_space != eval_space:  # the caller closes both
            raise ValueError(
                f"--eval-env-kwargs: the evaluation game's {what.replace('_', ' ')} "
                f"{eval_space} differs from training's {train_space}: the policy cannot play "
                "it; change only options that keep the spaces (e.g. success_rule, hold_steps, "
                "max_cycles)"
            )


def _save_final(
    model: BaseAlgorithm,
    model_path: Path,
    stats_path: Path,
    curriculum_callback: CurriculumCallback | None,
) -> None:
    """The last save of a run (also on Ctrl-C): statistics, model, curriculum state."""
    norm = model.get_env()
    if isinstance(norm, VecNormalize):
        save_vecnormalize(norm, stats_path, num_timesteps=model.num_timesteps)
    save_model(model, model_path)
    if curriculum_callback is not None:
        curriculum_callback.save_state()


def _start_from(
    model: BaseAlgorithm, env: VecEnv, init_model: Path, env_id: str, trust_pickle: bool = False
) -> None:
    """Put ``init_model``'s weights in ``model`` and its VecNormalize statistics in ``env``
    (weights read with ``weights_only=True``; statistics from ``.npz``)."""
    if not init_model.is_file():
        raise ValueError(f"no model to start from at {str(init_model)!r}")
    try:
        model.set_parameters(load_weights(init_model), exact_match=True, device="cpu")
        speed_up(model)  # the zip's optimizer groups replaced the fused Adam's: fused again
    except (RuntimeError, KeyError) as error:  # torch's size mismatch, a missing state dict
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise ValueError(
            f"{str(init_model)!r} does not fit this run's model ({first[:200]}): start from a "
            "model of the same algorithm, game options and policy_kwargs"
        ) from None
    if isinstance(env, VecNormalize):
        stats = statistics_path(init_model, init_model.parent, env_id)
        if not load_statistics(env, stats, trust_pickle=trust_pickle):
            raise ValueError(
                f"{str(init_model)!r} has no VecNormalize statistics beside it ({stats.name}); "
                "a normalised run cannot start from it"
            )


def _load_for_resume(
    run_dir: Path, config: RunConfig, env: VecEnv, trust_pickle: bool = False
) -> BaseAlgorithm:
    """The newest saved model of an interrupted or killed run (``<env>.zip`` or the
    curriculum's ``latest_model.zip``, whichever has more ``num_timesteps``), loaded onto
    ``env`` without unpickling, with its VecNormalize statistics put into ``env``."""
    candidates = [run_dir / f"{config.env}.zip", run_dir / CURRICULUM_DIR / LATEST_MODEL_FILE]
    saved = []
    for order, path in enumerate(candidates):
        if path.is_file():
            saved.append((saved_timesteps(path), -order, path))
    if not saved:
        raise ValueError(
            f"nothing to resume in {str(run_dir)!r}: no model was saved yet ({candidates[0].name} "
            f"or curriculum/{LATEST_MODEL_FILE}); start the run again without --resume"
        )
    newest = max(saved)[2]
    if isinstance(env, VecNormalize):
        load_statistics(
            env, statistics_path(newest, run_dir, config.env), trust_pickle=trust_pickle
        )
    return load_model(config, newest, env=env, attach=True, trust_pickle=trust_pickle)
