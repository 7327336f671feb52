"""The ``curriculum:`` block of a zoo entry: its keys, and the settings for the kinds a run
puts on the curriculum, each checked once here."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sb3_cl_callbacks.registry import DEFAULT_ALGORITHM, can_probe, schedule_class
from sb3_cl_callbacks.settings import SETTINGS
from sb3_robust_cl.config.checks import check_count, check_real, numeric, suggest
from sb3_robust_cl.config.zoo import RunConfig
from sb3_robust_cl.noise.levels import check_level
from sb3_robust_cl.noise.registry import NOISE_KINDS, get_kind

__all__ = ["CURRICULUM_KEYS", "curriculum_settings"]


#: The block's keys: the schedule's choice and kinds, the ramp's, and every setting of the
#: callback (``sb3_cl_callbacks.settings.SETTINGS``: defaults and bounds, declared there once).
CURRICULUM_KEYS = ("algorithm", "kinds", "ramp_steps", "warmup_steps", *SETTINGS)


_KIND_SPEC_KEYS = ("step", "start", "limit", "skip_ahead", "patience")
#: A ramp kind's keys (``sb3_cl_callbacks.ramp.KindRamp``).
_RAMP_KIND_KEYS = ("target", "start", "staircase", "warmup_steps", "ramp_steps")
#: Settings only the lookahead has: a ramp ignores them when the entry's block holds them.
_LOOKAHEAD_ONLY = tuple(name for name, setting in SETTINGS.items() if setting.lookahead_only)


def _lookahead_block(block: dict[str, Any], spec: Mapping[str, Any], chosen: list[str]) -> None:
    """The lookahead's block: each chosen kind's step and limit; no ramp keys."""
    for key in ("ramp_steps", "warmup_steps"):
        if key in block:
            raise ValueError(f"`curriculum.{key}` belongs to `algorithm: ramp`: remove it")
    block["kinds"] = {k: _check_kind_spec(k, spec.get(k)) for k in chosen}


def _ramp_block(block: dict[str, Any], spec: Mapping[str, Any], chosen: list[str]) -> None:
    """The linear ramp's block: its steps and each chosen kind's start and target; the
    lookahead's own settings dropped."""
    for key in _LOOKAHEAD_ONLY:
        block.pop(key, None)
    if block.get("ramp_steps") is None:
        raise ValueError(
            "`curriculum.ramp_steps` is needed by `algorithm: ramp`: the agent-steps from "
            "each kind's start to its target, e.g. 1000000"
        )
    for key in ("ramp_steps", "warmup_steps"):
        if block.get(key) is not None:
            block[key] = check_count(block[key], f"curriculum.{key}", low=0)
    block["kinds"] = {k: _check_ramp_kind(k, spec.get(k)) for k in chosen}


def _check_kind_spec(kind: str, spec: Any) -> dict[str, Any]:
    where = f"curriculum.kinds.{kind}"
    defaults = get_kind(kind).curriculum_spec()
    if spec is None:
        return defaults
    if not isinstance(spec, Mapping):
        raise ValueError(
            f"`{where}` must be a mapping like {{step: 0.05, limit: 2.0}}, got {spec!r}"
        )
    spec = dict(spec)
    for key in spec:
        if key not in _KIND_SPEC_KEYS:
            raise ValueError(
                f"unknown key {key!r} in `{where}`: {suggest(key, _KIND_SPEC_KEYS)}"
                f"use {', '.join(_KIND_SPEC_KEYS)}"
            )
    if spec.get("skip_ahead") and not defaults["skip_ahead"]:
        raise ValueError(
            f"`{where}.skip_ahead` is true, but {kind} noise does not act at evaluation: a "
            "probe without training would tell nothing about its level; remove it"
        )
    spec = {**defaults, **spec}
    spec["step"] = check_real(spec["step"], f"{where}.step", low=0.0, low_open=True)
    check_level(kind, spec["step"], f"{where}.step")
    for key in ("start", "limit"):
        if spec.get(key) is not None:
            spec[key] = check_level(kind, spec[key], f"{where}.{key}")
    if spec.get("patience") is not None:
        spec["patience"] = check_count(spec["patience"], f"{where}.patience")
    return spec


def _check_ramp_kind(kind: str, spec: Any) -> dict[str, Any]:
    """A kind of ``algorithm: ramp``: its ``target`` and optional ``start``, ``staircase`` (a
    level step: the ramp then rises in whole steps; the ramp's own ``step``), ``warmup_steps``
    and ``ramp_steps`` (agent-steps). The lookahead's ``step``, ``limit``, ``skip_ahead`` and
    ``patience`` that an entry's block (or a sweep's defaults) may hold are ignored: a ramp is
    continuous unless it says ``staircase``."""
    where = f"curriculum.kinds.{kind}"
    if spec is not None and not isinstance(spec, Mapping):
        raise ValueError(f"`{where}` must be a mapping like {{target: 0.3}}, got {spec!r}")
    spec = dict(spec or {})
    for key in spec:
        if key not in (*_RAMP_KIND_KEYS, *_KIND_SPEC_KEYS):
            raise ValueError(
                f"unknown key {key!r} in `{where}`: {suggest(key, _RAMP_KIND_KEYS)}"
                f"use {', '.join(_RAMP_KIND_KEYS)}"
            )
    if "target" not in spec:
        raise ValueError(
            f"`{where}.target` is needed by `algorithm: ramp` (the level the ramp ends at), "
            "e.g. {target: 0.3}"
        )
    out: dict[str, Any] = {"target": check_level(kind, spec["target"], f"{where}.target")}
    if spec.get("start") is not None:
        out["start"] = check_level(kind, spec["start"], f"{where}.start")
    if spec.get("staircase") is not None:
        out["step"] = check_level(kind, spec["staircase"], f"{where}.staircase")
    for key in ("warmup_steps", "ramp_steps"):
        if spec.get(key) is not None:
            out[key] = check_count(spec[key], f"{where}.{key}", low=0)
    return out


def curriculum_settings(
    config: RunConfig, kinds: Sequence[str] | None, skip_ahead: bool | None
) -> dict[str, Any] | None:
    """The entry's curriculum settings for ``kinds`` (CLI ``--curriculum``), or None without
    kinds: the YAML block only supplies settings, so a baseline run never runs a curriculum.
    Every value is checked here (types, ranges, the highest noise levels)."""
    if config.curriculum is not None and not isinstance(config.curriculum, Mapping):
        raise ValueError(f"`curriculum` must be a mapping of settings, got {config.curriculum!r}")
    block = dict(config.curriculum or {})
    for key in block:
        if key not in CURRICULUM_KEYS:
            raise ValueError(
                f"unknown key {key!r} in `curriculum`: {suggest(key, CURRICULUM_KEYS)}"
                f"use {', '.join(CURRICULUM_KEYS)}"
            )
    if not kinds:
        return None
    chosen = list(kinds)
    for kind in chosen:
        if kind not in NOISE_KINDS:
            raise ValueError(f"unknown curriculum kind {kind!r}: use {', '.join(NOISE_KINDS)}")
    backend = config.env_kwargs.get("backend", "batched")
    for kind in chosen:
        backends = get_kind(kind).backends
        if backends is not None and backend not in backends:
            raise ValueError(
                f"--curriculum {kind}: {kind} noise needs the {' or '.join(backends)} backend, "
                f"and this run uses {backend!r}: drop env_kwargs.backend or the kind"
            )
    if len(set(chosen)) != len(chosen):
        twice = next(k for k in chosen if chosen.count(k) > 1)
        raise ValueError(f"--curriculum lists {twice!r} twice: give each kind once")
    spec = block.get("kinds") or {}
    if not isinstance(spec, Mapping):
        raise ValueError(f"`curriculum.kinds` must be a mapping of kinds, got {spec!r}")
    algorithm = block.setdefault("algorithm", DEFAULT_ALGORITHM)
    schedule_class(algorithm)  # an unknown name: "did you mean ...?"
    _ALGORITHM_BLOCKS[algorithm](block, spec, chosen)
    for key, setting in SETTINGS.items():
        if key not in block or (block[key] is None and setting.type is not bool):
            continue
        value = block[key]
        if setting.type is not bool and numeric(value) is not None:
            value = numeric(value)  # YAML reads 3e6 as text
        block[key] = setting.check(value, f"curriculum.{key}")
    if block.get("confirm_z") is not None and block.get("confirm_episodes") is None:
        raise ValueError(
            "`curriculum.confirm_z` tests the confirmation evaluation: set "
            "`confirm_episodes` too (e.g. 500)"
        )
    if skip_ahead is not None and can_probe(algorithm):
        block["skip_ahead"] = skip_ahead
    return block


#: How each algorithm of ``sb3_cl_callbacks.SCHEDULES`` reads its block (one row per entry).
_ALGORITHM_BLOCKS = {DEFAULT_ALGORITHM: _lookahead_block, "ramp": _ramp_block}
