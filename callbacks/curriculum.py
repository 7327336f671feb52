"""Stable-Baselines3 callback that runs a curriculum during ``model.learn``
(:class:`CurriculumCallback`; ``LookaheadCurriculumCallback`` is its earlier name).

The curriculum logic lives in a schedule: by default the lookahead curriculum,
:class:`~sb3_cl_callbacks.schedule.CurriculumSchedule`, or any object implementing
:class:`~sb3_cl_callbacks.protocol.Schedule` (such as
:class:`~sb3_cl_callbacks.ramp.LinearRampSchedule`). This module is the glue: it evaluates
the model, moves the difficulty levels of the training and evaluation environments, keeps
and restores the models that mastered each level set, and saves enough state to resume an
interrupted run.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import json
import os
import re
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    unwrap_vec_normalize,
)

from .evaluation import evaluate_success_rate
from .persist import (
    atomic_write_text,
    legacy_vecnormalize_path,
    load_weights,
    read_vecnormalize,
    save_model,
    save_vecnormalize,
    vecnormalize_path,
)
from .protocol import (
    Schedule,
    SupportsConfirmation,
    SupportsProbes,
    SupportsTimesteps,
    missing_members,
)
from .registry import schedule_class
from .schedule import CurriculumSchedule, KindSchedule
from .settings import SETTINGS, defaults
from .state_file import read_state_file
from .vec_chain import Setter, find_level_holders, resolve_setter

__all__ = ["LATEST_MODEL_FILE", "STATE_FILE", "CurriculumCallback", "LookaheadCurriculumCallback"]

#: Name of the curriculum state file written in ``save_path``.
STATE_FILE = "curriculum_state.json"
#: SkipAhead probes after one mastery before the callback stops with an error: a policy
#: that passes this many levels in a row without training is not being perturbed.
MAX_PROBES_IN_A_ROW = 1000
#: Name of the model saved at every evaluation in ``save_path``.
LATEST_MODEL_FILE = "latest_model.zip"
_STATE_VERSION = 1

#: The callback's arguments that only build the lookahead schedule (with ``kinds``): a ready
#: ``schedule`` has its own settings, so they must stay at their defaults then.
_LOOKAHEAD_ARGS = tuple(name for name, s in SETTINGS.items() if s.schedule)
_D = defaults()  # the signature's defaults: the one table of sb3_cl_callbacks.settings

EvaluateFn = Callable[[BaseAlgorithm, Any, int, bool], float]


def _take_setters(kinds: Any) -> tuple[Any, dict[str, Any]]:
    """``kinds`` without the ``"setter"`` of their specs, and those setters by kind name (a
    schedule is pure: setters belong to the callback)."""
    if not isinstance(kinds, Mapping):
        return kinds, {}  # the schedule's from_config says what is wrong with it
    specs, setters = {}, {}
    for name, spec in kinds.items():
        if isinstance(spec, Mapping) and "setter" in spec:
            spec = dict(spec)
            setters[name] = spec.pop("setter")
        specs[name] = spec
    return specs, setters


def _class_path(obj: Any) -> str:
    """``module.Class`` of a class or of an object's class, for messages and the state file."""
    cls = obj if isinstance(obj, type) else type(obj)
    return f"{cls.__module__}.{cls.__qualname__}"


def _file_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", text)


def _levels_text(levels: dict[str, Any]) -> str:
    """``obs 0.1, action 0.5`` for the console (a kind not mastered reads ``obs none``)."""
    parts = [f"{k} {'none' if v is None else format(float(v), 'g')}" for k, v in levels.items()]
    return ", ".join(parts) or "none"


class CurriculumCallback(BaseCallback):
    """Curriculum learning: move difficulty levels as a schedule says, by default the
    lookahead curriculum, which raises them as the model masters them.

    Every ``eval_freq`` calls the model is evaluated on ``eval_env`` at the current levels.
    A success rate above ``threshold`` (and, with ``confirm_episodes``, a confirmation
    evaluation above it too) masters the level set: the model is kept, SkipAhead
    probes (if enabled) evaluate it at higher levels without training, and then the next
    kind is raised by its step (round robin). ``patience`` evaluations below threshold
    saturate the kind being raised: its level goes back to the last mastered one and the
    model that mastered it is restored. When every kind is saturated, the mastered model is
    restored and training stops (``learn`` returns early).

    By default a kind's level is set by assigning ``std`` on every object in the
    VecEnvWrapper chains of the training env and of ``eval_env`` whose ``noise_kind`` equals
    the kind's name. A kind spec may carry ``"setter"`` instead (or ``setters`` name one): a
    callable ``setter(level)`` or a dotted name ``"pkg.module:func"``, for any other knob.

    Any other curriculum algorithm plugs in as ``schedule=``, an object implementing
    :class:`~sb3_cl_callbacks.protocol.Schedule`; the callback uses SkipAhead probes,
    confirmations and levels that move between evaluations only when the schedule has the
    matching capability (:mod:`sb3_cl_callbacks.protocol`). Keeping the model at each
    ``"mastered"``, restoring it at ``"saturated"`` and when done, ``train_on``, videos,
    ``latest_model.zip`` and the state file work with every schedule.

    Example::

        callback = CurriculumCallback(
            eval_env, {"obs": {"step": 0.05, "limit": 2.0}}, eval_freq=5_000, skip_ahead=True
        )
        model.learn(1_000_000, callback=callback)
        callback.mastered  # {'obs': 0.35}

        ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=500_000)
        callback = CurriculumCallback(eval_env, schedule=ramp, eval_freq=5_000)

    :param eval_env: the evaluation env (a VecEnv, or a gym.Env that is wrapped in a
        DummyVecEnv); may be ``None`` only when ``evaluate_fn`` is given.
    :param kinds: ordered mapping from kind name to its schedule, e.g.
        ``{"obs": {"step": 0.05, "limit": 2.0}, "action": {"step": 0.1}}``; keys are those of
        :class:`~sb3_cl_callbacks.schedule.KindSchedule` plus ``setter``. Builds the lookahead
        :class:`~sb3_cl_callbacks.schedule.CurriculumSchedule`; give ``kinds`` or ``schedule``.
    :param schedule: a ready schedule object instead of ``kinds``: any curriculum algorithm
        implementing :class:`~sb3_cl_callbacks.protocol.Schedule`. Its settings are its own,
        so ``threshold``, ``patience``, ``stage0_patience`` and ``skip_ahead`` must then be
        left at their defaults; ``confirm_episodes`` is required exactly when the schedule
        asks for confirmations (:class:`~sb3_cl_callbacks.protocol.SupportsConfirmation`).
    :param setters: kind name -> setter (callable or dotted name), for kinds without a noise
        wrapper; the same as a kind spec's ``"setter"``, and the way to give one with
        ``schedule``.
    :param threshold: success rate in (0, 1) that a level set's success must beat.
    :param eval_freq: evaluate every ``eval_freq`` callback calls (as in ``EvalCallback``;
        one call is one step of the whole VecEnv). Calls are counted from the model's
        ``num_timesteps``, so a resumed run evaluates at the same agent-steps as the run it
        continues.
    :param update_freq: for a schedule whose levels move with the timesteps
        (:class:`~sb3_cl_callbacks.protocol.SupportsTimesteps`, e.g. the ramp): tell it the
        timesteps and set its levels on the envs every ``update_freq`` calls (and before
        each evaluation); other schedules move levels only at evaluations and ignore it.
    :param n_eval_episodes: episodes per evaluation.
    :param skip_ahead: enable SkipAhead probes; a kind may still opt out with
        ``"skip_ahead": False``. The callback names no kind: a kind that does not act at
        evaluation (reward noise) must be given ``"skip_ahead": False`` by the caller.
    :param probe_episodes: episodes per SkipAhead probe.
    :param patience: evaluations at one level set without mastering before the kind being
        raised saturates; a kind may override it with ``"patience"``.
    :param stage0_patience: evaluations at stage 0 (no noise raised yet) without mastering
        before the curriculum gives up; ``None`` uses ``patience``.
    :param confirm_episodes: with a number, a level counts as mastered (and a probe as
        passed) only when a second evaluation of that many episodes (>= 500 recommended)
        also beats ``threshold``: one lucky evaluation no longer masters a level. ``None``
        masters on the first evaluation, as the paper does.
    :param train_on: when the schedule is done (lookahead: every kind has saturated), keep
        training at its levels (lookahead: the mastered ones; ramp: the targets) until
        ``learn``'s budget is spent (so a curriculum and a baseline use the same agent-steps)
        instead of stopping. Evaluations go on every ``eval_freq`` at the mastered levels;
        each that beats the threshold (and its confirmation) keeps the model as the mastered
        one, and training ends with the last such model, so the masteries a run declares
        hold in the model it returns (unless ``restore_at_end`` is False).
    :param restore_at_end: with ``train_on``, whether training ends by restoring the last
        model confirmed at the mastered levels (True) or with the model as trained (False:
        the model a fixed-level run would return; the confirmed one stays in
        :attr:`last_model_path`).
    :param video_steps: with a number, every confirmed mastery (and passed probe) logs a video
        of one evaluation episode of that many steps at the newly mastered levels to
        TensorBoard (``curriculum/mastery_video``, SB3's ``Video``; frames from
        ``eval_env.render()``, shrunk to at most 240 pixels a side). 0 turns it off.
    :param deterministic: whether evaluation uses deterministic actions.
    :param save_path: directory for mastered checkpoints, ``latest_model.zip`` and
        ``curriculum_state.json``; ``None`` saves nothing. Every file is written atomically
        (:mod:`sb3_cl_callbacks.persist`); ``VecNormalize`` statistics go beside each
        checkpoint as ``<name>_vecnormalize.npz`` (:func:`vecnormalize_path`).
    :param evaluate_fn: ``evaluate_fn(model, eval_env, n_episodes, deterministic) -> float``
        returning a success rate in [0, 1]; replaces :func:`evaluate_success_rate`.
    :param resume: continue from ``save_path/curriculum_state.json`` if it exists. The model
        itself is loaded by the caller (e.g. from ``state["latest_model_path"]``).
    :param trust_pickle: let :meth:`restore_mastered` read a checkpoint's statistics from the
        pickled ``_vecnormalize.pkl`` of older versions when there is no ``.npz`` (unpickling
        can run code: only for files you trust). Weights are always read with
        ``weights_only=True``.
    :param verbose: 1 prints curriculum events.
    """

    def __init__(
        self,
        eval_env: VecEnv | gym.Env | None,
        kinds: Mapping[str, Mapping[str, Any] | KindSchedule] | None = None,
        *,
        schedule: Schedule | None = None,
        setters: Mapping[str, Setter | str] | None = None,
        threshold: float = _D["threshold"],
        eval_freq: int = _D["eval_freq"],
        update_freq: int = 1,
        n_eval_episodes: int = _D["n_eval_episodes"],
        skip_ahead: bool = _D["skip_ahead"],
        probe_episodes: int = _D["probe_episodes"],
        patience: int = _D["patience"],
        stage0_patience: int | None = _D["stage0_patience"],
        confirm_episodes: int | None = _D["confirm_episodes"],
        confirm_z: float | None = _D["confirm_z"],
        train_on: bool = _D["train_on"],
        restore_at_end: bool = _D["restore_at_end"],
        video_steps: int = _D["video_steps"],
        deterministic: bool = _D["deterministic"],
        save_path: str | os.PathLike[str] | None = None,
        evaluate_fn: EvaluateFn | None = None,
        resume: bool = False,
        trust_pickle: bool = False,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=verbose)
        for name, value in (
            ("eval_freq", eval_freq),
            ("update_freq", update_freq),
            ("n_eval_episodes", n_eval_episodes),
            ("probe_episodes", probe_episodes),
            *([("confirm_episodes", confirm_episodes)] if confirm_episodes is not None else []),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"`{name}` must be an integer >= 1, got {value!r}")
        if eval_env is None and evaluate_fn is None:
            raise ValueError("`eval_env` may be None only when `evaluate_fn` is given")
        if evaluate_fn is not None and not callable(evaluate_fn):
            raise ValueError(f"`evaluate_fn` must be callable, got {evaluate_fn!r}")
        if resume and save_path is None:
            raise ValueError("`resume=True` needs `save_path`, the folder of the interrupted run")
        if isinstance(eval_env, gym.Env):
            eval_env = DummyVecEnv([lambda env=eval_env: env])  # type: ignore[misc]
        self.eval_env = eval_env
        self.eval_freq = eval_freq
        self.update_freq = update_freq
        self.n_eval_episodes = n_eval_episodes
        self.skip_ahead = bool(skip_ahead)
        self.probe_episodes = probe_episodes
        self.confirm_episodes = confirm_episodes
        self.train_on = bool(train_on)
        self.restore_at_end = bool(restore_at_end)
        self._shown_success: dict[str, float] = {}  # per levels, the best "not mastered" printed
        if isinstance(video_steps, bool) or not isinstance(video_steps, int) or video_steps < 0:
            raise ValueError(f"`video_steps` must be an integer >= 0, got {video_steps!r}")
        self.video_steps = video_steps
        self.deterministic = deterministic
        self.evaluate_fn: EvaluateFn = evaluate_fn or evaluate_success_rate
        # absolute: the paths the state records must not depend on the working directory
        self.save_path = None if save_path is None else Path(save_path).absolute()
        self.trust_pickle = bool(trust_pickle)

        if (kinds is None) == (schedule is None):
            raise ValueError(
                "give either `kinds` (the lookahead curriculum, e.g. {'obs': {'step': 0.05}}) "
                "or `schedule` (a ready schedule object), "
                + ("not both" if kinds is not None else "got neither")
            )
        self.setters: dict[str, Setter] = {}
        if kinds is not None:
            self.schedule: Schedule = self._lookahead(
                kinds, threshold, patience, stage0_patience, confirm_episodes, confirm_z
            )
        else:
            given = dict(
                threshold=threshold,
                patience=patience,
                stage0_patience=stage0_patience,
                skip_ahead=skip_ahead,
                confirm_z=confirm_z,
            )
            self.schedule = self._check_schedule(schedule, confirm_episodes, given)
        for name, setter in (setters or {}).items():
            if name in self.setters:
                raise ValueError(
                    f"kind {name!r} has a setter in its spec and in `setters`: keep one"
                )
            if name not in self.schedule.levels:
                raise ValueError(
                    f"`setters` names kind {name!r}, which the schedule does not have "
                    f"({', '.join(self.schedule.levels)})"
                )
            self.setters[name] = resolve_setter(setter, name)

        self.n_evaluations = 0
        self.n_held = 0  # evaluations while training on that held the mastered levels
        self.last_model_path: str | None = None
        self.latest_model_path: str | None = None
        self._mastered_params: dict[str, Any] | None = None
        self._mastered_norm: tuple[Any, Any] | None = None  # VecNormalize obs_rms, ret_rms
        self._train_levels: dict[str, float] | None = None  # last levels set for training
        self._timed = False  # whether the schedule's levels move with the timesteps
        self._evaluated_blocks = 0  # blocks of eval_freq calls evaluated (set at training start)
        self._updated_blocks = 0
        self._evaluated_timesteps = 0  # the agent-steps of the last evaluation made whole
        # while an evaluation runs: the state as it was before it (what a stop inside it saves)
        self._state_before: dict[str, Any] | None = None
        self.resumed = False
        if resume:
            self._load_state()

    def _lookahead(
        self,
        kinds: Mapping[str, Mapping[str, Any] | KindSchedule],
        threshold: float,
        patience: int,
        stage0_patience: int | None,
        confirm_episodes: int | None,
        confirm_z: float | None = None,
    ) -> CurriculumSchedule:
        """The lookahead curriculum of ``kinds`` (their setters taken out and kept)."""
        if confirm_z is not None and confirm_episodes is None:
            raise ValueError(
                f"`confirm_z={confirm_z!r}` tests confirmation evaluations, but no "
                "`confirm_episodes` asks for any: give their number of episodes (>= 500 "
                "recommended), or leave confirm_z out"
            )
        if not isinstance(kinds, Mapping):
            raise ValueError(f"`kinds` must be a mapping of kind name to spec, got {kinds!r}")
        specs: dict[str, Mapping[str, Any] | KindSchedule] = {}
        for name, spec in kinds.items():
            if isinstance(spec, Mapping):
                spec = dict(spec)
                if "setter" in spec:
                    self.setters[name] = resolve_setter(spec.pop("setter"), name)
                if not self.skip_ahead:
                    spec["skip_ahead"] = False
            elif isinstance(spec, KindSchedule) and not self.skip_ahead:
                spec = copy.copy(spec)
                spec.skip_ahead = False
            specs[name] = spec
        return CurriculumSchedule(
            specs,
            threshold=threshold,
            patience=patience,
            stage0_patience=stage0_patience,
            confirm=confirm_episodes is not None,
            confirm_z=confirm_z,
        )

    @classmethod
    def _check_schedule(
        cls, schedule: Any, confirm_episodes: int | None, given: Mapping[str, Any]
    ) -> Schedule:
        """``schedule`` if it implements the protocol and fits the callback's arguments
        (``given``: the values of :data:`_LOOKAHEAD_ARGS`)."""
        missing = missing_members(schedule, Schedule)
        if missing:
            raise ValueError(
                f"`schedule` must implement sb3_cl_callbacks.Schedule; {type(schedule).__name__} "
                f"lacks {', '.join(missing)}"
            )
        name = type(schedule).__name__
        parameters = inspect.signature(cls).parameters
        for key, value in given.items():
            if value != parameters[key].default:
                raise ValueError(
                    f"`{key}={value!r}` is a setting of the schedule, and {name} is given ready: "
                    f"set it when building the schedule, and leave the callback's `{key}` out"
                )
        asks = isinstance(schedule, SupportsConfirmation) and bool(schedule.confirm)
        if asks and confirm_episodes is None:
            raise ValueError(
                f"{name} asks for confirmation evaluations (confirm=True): give "
                "`confirm_episodes`, their number of episodes (>= 500 recommended)"
            )
        if not asks and confirm_episodes is not None:
            raise ValueError(
                f"`confirm_episodes={confirm_episodes!r}` is given but {name} never asks for a "
                "confirmation: leave it out (or build the schedule with confirmations, if it "
                "has them)"
            )
        return schedule

    @classmethod
    def from_config(
        cls, eval_env: VecEnv | gym.Env | None, config: Mapping[str, Any], **kwargs: Any
    ) -> CurriculumCallback:
        """Build the callback from one YAML-style block: ``algorithm`` (default
        ``"lookahead"``) picks the schedule class in :data:`~sb3_cl_callbacks.SCHEDULES`,
        the schedule's keys build it (for the lookahead, every key is the callback's
        argument, as today) and the other keys are the callback's arguments. A kind spec's
        ``"setter"`` goes to the callback whatever the algorithm.

        Example::

            CurriculumCallback.from_config(eval_env, {
                "algorithm": "ramp", "kinds": {"obs": {"target": 0.5}},
                "ramp_steps": 1_000_000, "eval_freq": 10_000, "threshold": 0.8,
            })

        :param config: the block; unknown keys raise ``ValueError`` (with "did you mean").
        :param kwargs: further callback arguments (``evaluate_fn``, ``save_path``, ...).
        """
        if not isinstance(config, Mapping):
            raise ValueError(f"a curriculum config must be a mapping, got {config!r}")
        rest = {**config, **kwargs}
        schedule_cls = schedule_class(rest.pop("algorithm", CurriculumSchedule.algorithm))
        lookahead = schedule_cls is CurriculumSchedule
        own: tuple[str, ...] = () if lookahead else tuple(schedule_cls.config_keys)  # type: ignore[attr-defined]
        builds_lookahead = ("kinds", *_LOOKAHEAD_ARGS)
        allowed = [
            key
            for key in inspect.signature(cls).parameters
            if key not in ("eval_env", "schedule") and (lookahead or key not in builds_lookahead)
        ]
        allowed += own
        for key in rest:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise ValueError(
                    f"unknown key {key!r} in a {schedule_cls.algorithm} curriculum config: "
                    f"{hint}use {', '.join(allowed)}"
                )
        if lookahead:
            return cls(eval_env, **rest)
        setters = dict(rest.pop("setters", None) or {})
        if "kinds" in rest:
            rest["kinds"], in_specs = _take_setters(rest["kinds"])
            for name in set(in_specs) & set(setters):
                raise ValueError(
                    f"kind {name!r} has a setter in its spec and in `setters`: keep one"
                )
            setters.update(in_specs)
        schedule = schedule_cls.from_config({k: rest.pop(k) for k in own if k in rest})
        return cls(eval_env, schedule=schedule, setters=setters, **rest)

    # ------------------------------------------------------------------ public state
    @property
    def levels(self) -> dict[str, float]:
        """Current level of each kind (what the training env sees)."""
        return self.schedule.levels

    @property
    def mastered(self) -> dict[str, float | None]:
        """Highest mastered level of each kind, ``None`` if none was mastered."""
        return self.schedule.mastered

    @property
    def history(self) -> list[dict[str, Any]]:
        """The schedule's event list (see :data:`~sb3_cl_callbacks.schedule.EVENTS`)."""
        return self.schedule.history

    @property
    def done(self) -> bool:
        """Whether the schedule is done (lookahead: every kind is saturated)."""
        return self.schedule.done

    @property
    def skip_ahead_jumps(self) -> int:
        """Total number of levels jumped by SkipAhead probes (0 for a schedule without)."""
        return int(getattr(self.schedule, "skip_ahead_jumps", 0))

    @property
    def state_path(self) -> Path | None:
        """Where the curriculum state JSON is written, ``None`` without ``save_path``."""
        return None if self.save_path is None else self.save_path / STATE_FILE

    # ------------------------------------------------------------------ SB3 hooks
    def _init_callback(self) -> None:
        if self.save_path is not None:
            self.save_path.mkdir(parents=True, exist_ok=True)

    def _on_training_start(self) -> None:
        missing = [
            name
            for name in self.schedule.levels
            if name not in self.setters and not find_level_holders(self.training_env, name)
        ]
        if missing:
            raise ValueError(
                f"no way to set the level of kind(s) {missing}: the training env's VecEnvWrapper "
                f"chain has no object with noise_kind == {missing[0]!r} and a `std` attribute, "
                f"and the kind has no 'setter'; wrap the env in a noise wrapper for that kind "
                "or give the kind a setter"
            )
        if self.evaluate_fn is evaluate_success_rate and self.eval_env is not None:
            unheld = [
                name
                for name in self.schedule.levels
                if name not in self.setters and not find_level_holders(self.eval_env, name)
            ]
            if unheld:
                warnings.warn(
                    f"the evaluation env has no level holder for kind(s) {unheld} (no wrapper "
                    "with that noise_kind and a `std`): evaluations run without that noise",
                    stacklevel=2,
                )
            train_norm = unwrap_vec_normalize(self.training_env)
            if train_norm is not None and unwrap_vec_normalize(self.eval_env) is None:
                raise ValueError(
                    "the training env is a VecNormalize but the evaluation env is not: the "
                    "policy would be evaluated on raw observations; wrap the eval env in "
                    "VecNormalize too (as SB3's EvalCallback asks)"
                )
        # checked once here, not at every step (a runtime Protocol check costs microseconds)
        self._timed = isinstance(self.schedule, SupportsTimesteps)
        if self._timed:
            self.schedule.set_timesteps(self.num_timesteps)  # type: ignore[attr-defined]
        self._set_levels(self.schedule.levels)
        self._evaluated_blocks = self._blocks(self.eval_freq)  # the blocks already behind
        if self.resumed:  # an evaluation a stop cut short is made at the first step (the
            # same model: no update comes before it)
            done = self._evaluated_timesteps // (
                self.eval_freq * max(self.training_env.num_envs, 1)
            )
            self._evaluated_blocks = min(self._evaluated_blocks, done)
        self._updated_blocks = self._blocks(self.update_freq)
        self.save_state()

    def _blocks(self, every: int) -> int:
        """How many blocks of ``every`` calls of all the sub-envs the run has stepped: the
        grid is counted from ``num_timesteps``, so a resumed run keeps the uninterrupted
        run's, and a callback called only now and then (under ``EveryNTimesteps`` or
        ``EvalCallback(callback_after_eval=...)``) fires once per block it crossed."""
        return self.model.num_timesteps // (every * max(self.training_env.num_envs, 1))

    def _on_step(self) -> bool:
        if self.schedule.done and not self.train_on:
            return False
        evaluations, updates = self._blocks(self.eval_freq), self._blocks(self.update_freq)
        evaluate = evaluations > self._evaluated_blocks
        self._evaluated_blocks = evaluations
        if self._timed and (evaluate or updates > self._updated_blocks):
            self._follow_timesteps()
        self._updated_blocks = updates
        if not evaluate:
            return True
        self._state_before = self.state_dict()
        if self.schedule.done:
            self._evaluate_held()
            self._evaluation_made()
            return True
        self._evaluate_and_update()
        return self.train_on or not self.schedule.done

    def _evaluation_made(self) -> None:
        """The evaluation is whole: a save from now on is of the state after it."""
        self._evaluated_timesteps = int(self.num_timesteps)
        self._state_before = None

    def _follow_timesteps(self) -> None:
        """Tell a time-driven schedule the timesteps; set its levels if they moved."""
        self.schedule.set_timesteps(self.num_timesteps)  # type: ignore[attr-defined]
        levels = self.schedule.levels
        if levels != self._train_levels:
            self._set_levels(levels)

    def _on_training_end(self) -> None:
        """Training on ends with the last model that was confirmed at the mastered levels:
        what a run returns is a model whose masteries hold, however the extra training went
        (with ``restore_at_end=False``, it ends with the model as trained)."""
        if not self.restore_at_end:
            return
        if self.train_on and self.schedule.done and self.restore_mastered():
            if self.verbose >= 1:
                print(
                    "Curriculum: ended with the last model that held "
                    + _levels_text(self.schedule.mastered)
                )

    # ------------------------------------------------------------------ curriculum
    def _evaluate(self, n_episodes: int) -> float:
        self._sync_normalization()
        success = float(self.evaluate_fn(self.model, self.eval_env, n_episodes, self.deterministic))
        if not 0.0 <= success <= 1.0:
            raise ValueError(f"evaluate_fn must return a success rate in [0, 1], got {success!r}")
        return success

    def _evaluate_and_update(self) -> None:
        schedule = self.schedule
        timesteps = self.num_timesteps
        success = self._evaluate(self.n_eval_episodes)
        self.n_evaluations += 1
        start = len(schedule.history)
        outcome = schedule.report(success, timesteps)
        if outcome == "confirm":
            outcome = self._confirming_schedule().report_confirmation(
                self._confirm(), timesteps, self.confirm_episodes
            )
        self._print_events(start)
        if outcome == "mastered":
            self._keep_mastered()
            if isinstance(schedule, SupportsProbes):
                self._probe(schedule, timesteps)
            if self.video_steps:
                self._log_mastery_video()
        if (outcome == "saturated" or schedule.done) and self.restore_mastered():
            if self.verbose >= 1:
                print(
                    f"Curriculum: restored the model that mastered {_levels_text(schedule.mastered)}"
                )
        self._set_levels(schedule.levels)
        self._record(success)
        self._save_latest()

    def _probe(self, schedule: SupportsProbes, timesteps: int) -> None:
        """SkipAhead: evaluate without training at each level set the schedule names (only
        the evaluation env moves); keep the model again if the probes raised the mastery."""
        mastered_before = self.schedule.mastered
        probes = 0
        while (probe := schedule.next_probe()) is not None:
            probes += 1
            if probes > MAX_PROBES_IN_A_ROW:
                raise RuntimeError(
                    f"SkipAhead passed {MAX_PROBES_IN_A_ROW} probes in a row, up to {probe}: "
                    "does the level reach the evaluation env (a noise wrapper of the kind, or a "
                    "setter)? Give the kind a `limit`, or skip_ahead: false"
                )
            self._set_levels(probe, eval_only=True)
            start = len(self.schedule.history)
            schedule.report_probe(self._evaluate(self.probe_episodes), timesteps)
            if isinstance(schedule, SupportsConfirmation) and schedule.confirming:
                schedule.report_confirmation(self._confirm(), timesteps, self.confirm_episodes)
            self._print_events(start)
        if self.schedule.mastered != mastered_before:
            self._keep_mastered()

    def _save_latest(self) -> None:
        """After an evaluation: the model as ``latest_model.zip`` (to resume from), then the
        state, last, so that it names only files already on disk."""
        if self.save_path is not None:
            latest = self.save_path / LATEST_MODEL_FILE
            self._save_model(latest)
            self.latest_model_path = str(latest)
        self._evaluation_made()
        self.save_state()

    def _confirms(self, success: float) -> bool:
        """Whether a confirmation at ``success`` passes, by the schedule's own test when it has
        one (the lookahead's ``confirm_z``), else above the threshold."""
        test = getattr(self.schedule, "confirms", None)
        if callable(test):
            return bool(test(success, self.confirm_episodes))
        return success > self.schedule.threshold

    def _evaluate_held(self) -> None:
        """While training on after the schedule is done: evaluate at the mastered levels, and
        keep the model as the mastered one when it beats the threshold again (confirmed like
        a mastery). The schedule's history is not touched: nothing new was mastered."""
        schedule = self.schedule
        mastered = {kind: level for kind, level in schedule.mastered.items() if level is not None}
        if not mastered:
            return  # nothing was mastered: nothing to hold
        self._set_levels({**schedule.levels, **mastered}, eval_only=True)
        success = self._evaluate(self.n_eval_episodes)
        self.n_evaluations += 1
        held = success > schedule.threshold
        if held and self.confirm_episodes is not None:
            confirmation = self._evaluate(self.confirm_episodes)
            self.logger.record("curriculum/confirmation_success", confirmation)
            held = self._confirms(confirmation)
        if held:
            self._keep_mastered()
        # a setter's knob is shared with the training env: back to the training levels
        training = self._train_levels if self._train_levels is not None else schedule.levels
        for kind, level in training.items():
            if kind in self.setters:
                self.setters[kind](level)
        self.n_held += int(held)
        self.logger.record("curriculum/held", int(held))
        self.logger.record("curriculum/held_count", self.n_held)
        self._record(success)
        self._save_latest()

    def _confirming_schedule(self) -> SupportsConfirmation:
        if not isinstance(self.schedule, SupportsConfirmation):
            raise RuntimeError(
                f"{type(self.schedule).__name__} asked for a confirmation ('confirm') but has no "
                "confirming, confirmation_levels or report_confirmation (SupportsConfirmation)"
            )
        return self.schedule

    def _confirm(self) -> float:
        """The confirmation evaluation at the levels the schedule names (set on the eval env)."""
        if self.confirm_episodes is None:
            raise RuntimeError(
                f"{type(self.schedule).__name__} asked for a confirmation, but the callback has "
                "no `confirm_episodes`"
            )
        levels = self._confirming_schedule().confirmation_levels
        assert levels is not None
        self._set_levels(levels, eval_only=True)
        success = self._evaluate(self.confirm_episodes)
        self.logger.record("curriculum/confirmation_success", success)
        return success

    def _log_mastery_video(self) -> None:
        """One evaluation episode at the mastered levels, as a TensorBoard video."""
        import torch
        from stable_baselines3.common.logger import Video

        assert self.eval_env is not None
        mastered = {k: v for k, v in self.schedule.mastered.items() if v is not None}
        self._set_levels(mastered, eval_only=True)
        self._sync_normalization()
        env = self.eval_env
        obs = env.reset()
        frames = []
        for _ in range(self.video_steps):
            image = env.render()
            if image is None:
                return  # the env draws nothing: no video
            image = np.asarray(image)
            stride = max(1, int(np.ceil(max(image.shape[:2]) / 240)))
            frames.append(image[::stride, ::stride, :3])
            actions, _ = self.model.predict(obs, deterministic=self.deterministic)
            obs, _, _, _ = env.step(actions)
        video = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2)[None]  # (1, T, C, H, W)
        self.logger.record(
            "curriculum/mastery_video",
            Video(video, fps=10),
            exclude=("stdout", "log", "json", "csv"),
        )

    def _sync_normalization(self) -> None:
        """Evaluate with the training ``VecNormalize`` statistics (as SB3's EvalCallback)."""
        train_norm = unwrap_vec_normalize(self.training_env)
        eval_norm = unwrap_vec_normalize(self.eval_env)
        if train_norm is not None and eval_norm is not None and eval_norm is not train_norm:
            eval_norm.obs_rms = copy.deepcopy(train_norm.obs_rms)
            eval_norm.ret_rms = copy.deepcopy(train_norm.ret_rms)

    def _save_model(self, path: Path) -> None:
        """Save the model at ``path`` and, with VecNormalize, its statistics beside it (the
        statistics first; each file atomically)."""
        norm = unwrap_vec_normalize(self.training_env)
        if norm is not None:
            save_vecnormalize(norm, vecnormalize_path(path), num_timesteps=self.num_timesteps)
        save_model(self.model, path)

    def _keep_mastered(self) -> None:
        """Keep the model that mastered the current mastered level set (memory and file),
        with its VecNormalize statistics when the training env normalises."""
        self._mastered_params = copy.deepcopy(self.model.policy.state_dict())
        norm = unwrap_vec_normalize(self.training_env)
        self._mastered_norm = (
            None if norm is None else (copy.deepcopy(norm.obs_rms), copy.deepcopy(norm.ret_rms))
        )
        if self.save_path is not None:
            levels = self.schedule.mastered
            name = "_".join(f"{_file_part(kind)}-{level}" for kind, level in levels.items())
            path = self.save_path / f"mastered_{name}.zip"
            self._save_model(path)
            self.last_model_path = str(path)

    def restore_mastered(self) -> bool:
        """Put the parameters of the model that mastered :attr:`mastered` back in the model.

        Uses the in-memory copy kept at the last mastery, or, after a resume, the checkpoint
        file recorded in the state. The policy's parameters are restored, and the training
        env's ``VecNormalize`` statistics when it has them (not optimizer state or replay
        buffers).

        :return: whether anything was restored (``False`` if nothing was mastered yet).
        :raises FileNotFoundError: when the state names a checkpoint that is gone.
        """
        norm = unwrap_vec_normalize(self.training_env)
        if self._mastered_params is not None:
            self.model.policy.load_state_dict(self._mastered_params)
        elif self.last_model_path is not None:
            path = self._recorded_file(self.last_model_path)
            weights = load_weights(path)  # weights_only: no code runs
            self.model.set_parameters({"policy": weights["policy"]}, exact_match=False)
            self._mastered_params = copy.deepcopy(self.model.policy.state_dict())
            if norm is not None:
                self._mastered_norm = self._read_statistics(path)
        else:
            return False
        if norm is not None and self._mastered_norm is not None:
            norm.obs_rms = copy.deepcopy(self._mastered_norm[0])
            norm.ret_rms = copy.deepcopy(self._mastered_norm[1])
        return True

    def _recorded_file(self, recorded: str) -> Path:
        """A checkpoint the state names: where it was written, or, for a run folder moved
        since, the file of that name in ``save_path``.

        :raises FileNotFoundError: when it is in neither place (keeping the model trained at
            a failed level while :attr:`mastered` names another would be silently wrong).
        """
        path = Path(recorded)
        if path.is_file():
            return path
        if self.save_path is not None and (self.save_path / path.name).is_file():
            return self.save_path / path.name
        raise FileNotFoundError(
            f"the mastered model {recorded!r} recorded in the curriculum state is gone (and "
            f"{path.name!r} is not in {str(self.save_path)!r}): restore it there to resume"
        )

    def _read_statistics(self, model_path: Path) -> tuple[Any, Any] | None:
        """The VecNormalize statistics saved beside ``model_path``: the ``.npz``, or under
        ``trust_pickle`` the ``.pkl`` of older versions; ``None`` if there are none."""
        stats = vecnormalize_path(model_path)
        if stats.exists():
            obs_rms, ret_rms, _ = read_vecnormalize(stats)
            return obs_rms, ret_rms
        legacy = legacy_vecnormalize_path(stats)
        if not legacy.exists():
            return None
        if not self.trust_pickle:
            raise ValueError(
                f"{str(legacy)!r} is a pickle (written by an older version), and unpickling "
                "can run code; pass trust_pickle=True (--trust-pickle) if you trust it"
            )
        import pickle

        with open(legacy, "rb") as file:
            saved = pickle.load(file)
        return saved.obs_rms, saved.ret_rms

    def _set_levels(self, levels: Mapping[str, float], eval_only: bool = False) -> None:
        if not eval_only:
            self._train_levels = dict(levels)
        for kind, level in levels.items():
            setter = self.setters.get(kind)
            if setter is not None:
                setter(level)
                continue
            envs = [self.eval_env] if eval_only else [self.training_env, self.eval_env]
            for env in envs:
                for holder in find_level_holders(env, kind):
                    holder.std = level

    def _record(self, success: float) -> None:
        for kind, level in self.schedule.levels.items():
            self.logger.record(f"curriculum/level/{kind}", level)
        for kind, level in self.schedule.mastered.items():
            if level is not None:
                self.logger.record(f"curriculum/mastered/{kind}", level)
        self.logger.record("curriculum/success_rate", success)
        for key in ("skip_ahead_jumps", "stage"):  # lookahead counters, when the schedule has them
            if hasattr(self.schedule, key):
                self.logger.record(f"curriculum/{key}", getattr(self.schedule, key))
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)

    def _print_events(self, start: int) -> None:
        """One line per event; at ``verbose=1`` an evaluation that did not master its levels
        is shown only when it is the first at those levels or beats the best shown there by
        0.05 (``verbose=2`` shows every one; TensorBoard has them all)."""
        if self.verbose < 1:
            return
        for event in self.schedule.history[start:]:
            levels = _levels_text(event["levels"])
            success = event["success"]
            if event["event"] == "not_mastered" and self.verbose < 2 and success is not None:
                best = self._shown_success.get(levels)
                if best is not None and success < best + 0.05:
                    continue
                self._shown_success[levels] = success
            text = "" if success is None else f", success {success:.3f}"
            kind = "" if event["kind"] is None else f" ({event['kind']})"
            print(
                f"Curriculum: {event['event'].replace('_', ' ')}{kind} at {levels}{text} "
                f"({event['timesteps']:,} agent-steps)"
            )

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """What ``curriculum_state.json`` holds."""
        return {
            "version": _STATE_VERSION,
            "algorithm": self.schedule.algorithm,
            "schedule_class": _class_path(self.schedule),
            "schedule": self.schedule.to_dict(),
            "num_timesteps": int(self.num_timesteps),
            "n_evaluations": self.n_evaluations,
            "n_held": self.n_held,
            "skip_ahead_jumps": self.skip_ahead_jumps,
            "last_model_path": self.last_model_path,
            "latest_model_path": self.latest_model_path,
            "evaluated_timesteps": self._evaluated_timesteps,
        }

    def save_state(self) -> None:
        """Write ``curriculum_state.json`` (atomically) if there is a ``save_path``."""
        path = self.state_path
        if path is None:
            return
        # a stop (Ctrl-C) inside an evaluation saves the state before it, never a half-made
        # update; the resumed run makes that evaluation again
        state = self._state_before if self._state_before is not None else self.state_dict()
        atomic_write_text(path, json.dumps(state, indent=2))

    def _load_state(self) -> None:
        path = self.state_path
        assert path is not None  # checked in __init__
        if not path.exists():
            return
        state = read_state_file(path)
        if state.get("version") != _STATE_VERSION:
            raise ValueError(
                f"{path}: state version {state.get('version')!r} is not {_STATE_VERSION}"
            )
        # states written before schedules were pluggable name none: they are the lookahead's
        algorithm = state.get("algorithm", CurriculumSchedule.algorithm)
        if algorithm != self.schedule.algorithm:
            written_by = state.get("schedule_class", _class_path(CurriculumSchedule))
            raise ValueError(
                f"{path} was written by the {algorithm!r} curriculum ({written_by}), but this "
                f"callback runs {self.schedule.algorithm!r} ({_class_path(self.schedule)}); "
                "resume with the same algorithm, or use a new save_path"
            )
        try:
            saved = type(self.schedule).from_dict(state["schedule"])
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
        if saved.to_dict()["config"] != self.schedule.to_dict()["config"]:
            raise ValueError(
                f"{path} was written for a different curriculum: saved "
                f"{saved.to_dict()['config']}, given {self.schedule.to_dict()['config']}; "
                "use the same kinds, threshold and patience, or a new save_path"
            )
        self.schedule = saved
        self.n_evaluations = int(state["n_evaluations"])
        self.n_held = int(state.get("n_held", 0))
        self.last_model_path = state["last_model_path"]
        self.latest_model_path = state["latest_model_path"]
        # states written before this field: every evaluation up to their save was made
        self._evaluated_timesteps = int(state.get("evaluated_timesteps", state["num_timesteps"]))
        self.resumed = True

    @staticmethod
    def load_state(save_path: str | os.PathLike[str]) -> dict[str, Any]:
        """Read ``save_path/curriculum_state.json`` (e.g. to find the model to resume from).

        :param save_path: the callback's ``save_path``.
        :return: the state dict; see :meth:`state_dict`.
        :raises ValueError: one line naming the file and what is wrong with it.
        """
        return read_state_file(Path(save_path) / STATE_FILE)


#: The callback's earlier name (it runs any schedule, not only the lookahead).
LookaheadCurriculumCallback = CurriculumCallback
