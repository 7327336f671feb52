"""LinearRampSchedule alone: exact levels over time, evaluations that only get recorded,
saving and resuming mid-ramp, building from a config block, and bad input."""

from __future__ import annotations

import json
import re

import pytest

from sb3_cl_callbacks import (
    SCHEDULES,
    CurriculumSchedule,
    KindRamp,
    LinearRampSchedule,
    Schedule,
    SupportsConfirmation,
    SupportsProbes,
    SupportsTimesteps,
    schedule_class,
)


@pytest.mark.parametrize(
    ("kind", "schedule", "expected"),
    [
        # continuous from 0 to 0.5 over 1000 agent-steps, then held
        (
            {"target": 0.5},
            {"ramp_steps": 1000},
            {0: 0.0, 1: 0.0005, 300: 0.15, 500: 0.25, 999: 0.4995, 1000: 0.5, 10**9: 0.5},
        ),
        # a non-zero start, after a warm-up of 200 agent-steps at it
        (
            {"target": 2.0, "start": 1.0},
            {"ramp_steps": 400, "warmup_steps": 200},
            {0: 1.0, 200: 1.0, 300: 1.25, 500: 1.75, 600: 2.0, 700: 2.0},
        ),
        # a staircase of 0.1 steps under the line: round levels, exactly the target at the end
        (
            {"target": 0.45, "step": 0.1},
            {"ramp_steps": 900},
            {0: 0.0, 199: 0.0, 200: 0.1, 599: 0.2, 600: 0.3, 800: 0.4, 899: 0.4, 900: 0.45},
        ),
        # downwards: a knob that gets harder as it falls
        (
            {"target": 0.2, "start": 1.0, "step": 0.2},
            {"ramp_steps": 800},
            {0: 1.0, 199: 1.0, 200: 0.8, 400: 0.6, 799: 0.4, 800: 0.2},
        ),
        # the kind's own warm-up and length win over the schedule's
        (
            {"target": 1.0, "warmup_steps": 100, "ramp_steps": 100},
            {"ramp_steps": 10_000},
            {100: 0.0, 150: 0.5, 200: 1.0},
        ),
        # ramp_steps 0 jumps to the target when the warm-up ends
        ({"target": 0.3}, {"ramp_steps": 0, "warmup_steps": 50}, {49: 0.0, 50: 0.3, 51: 0.3}),
    ],
)
def test_levels_at_given_timesteps_are_exact(kind, schedule, expected):
    ramp = LinearRampSchedule({"obs": kind}, **schedule)
    assert {t: ramp.levels_at(t)["obs"] for t in expected} == expected
    for t, level in expected.items():  # the same through set_timesteps and `levels`
        ramp.set_timesteps(t)
        assert ramp.levels == {"obs": level} and ramp.timesteps == t


def test_kinds_rise_one_after_the_other_with_their_own_warmups():
    ramp = LinearRampSchedule(
        {"obs": {"target": 0.4}, "action": {"target": 0.2, "warmup_steps": 100}}, ramp_steps=100
    )
    assert ramp.names == ["obs", "action"] and ramp.end_steps == 200
    assert [ramp.levels_at(t) for t in (0, 50, 100, 150, 200)] == [
        {"obs": 0.0, "action": 0.0},
        {"obs": 0.2, "action": 0.0},
        {"obs": 0.4, "action": 0.0},
        {"obs": 0.4, "action": 0.1},
        {"obs": 0.4, "action": 0.2},
    ]


def test_evaluations_are_recorded_and_never_move_a_level():
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=1000, threshold=0.8)
    assert ramp.mastered == {"obs": None}
    outcomes = [ramp.report(success, t) for success, t in [(0.9, 200), (0.1, 400), (0.85, 600)]]
    assert outcomes == ["mastered", "not_mastered", "mastered"]
    assert ramp.levels == {"obs": 0.3} == ramp.levels_at(600)  # where the clock says
    assert ramp.mastered == {"obs": 0.3}  # the last evaluation that beat the threshold
    assert ramp.report(0.8, 800) == "not_mastered"  # 0.8 does not beat 0.8
    assert ramp.mastered == {"obs": 0.3} and not ramp.done
    assert ramp.report(0.2, 1000) == "not_mastered"  # the evaluation at the target ends it
    assert ramp.done and ramp.mastered == {"obs": 0.3} and ramp.levels == {"obs": 0.5}
    assert [
        (e["event"], e["levels"]["obs"], e["success"], e["timesteps"]) for e in ramp.history
    ] == [
        ("mastered", 0.1, 0.9, 200),
        ("not_mastered", 0.2, 0.1, 400),
        ("mastered", 0.3, 0.85, 600),
        ("not_mastered", 0.4, 0.8, 800),
        ("not_mastered", 0.5, 0.2, 1000),
        ("done", 0.5, None, 1000),
    ]
    with pytest.raises(RuntimeError, match="done"):
        ramp.report(1.0, 1100)


def test_it_is_a_schedule_that_follows_time_without_probes_or_confirmations():
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=10)
    assert isinstance(ramp, Schedule) and isinstance(ramp, SupportsTimesteps)
    assert not isinstance(ramp, SupportsProbes) and not isinstance(ramp, SupportsConfirmation)
    lookahead = CurriculumSchedule({"obs": {"step": 0.1}})
    assert isinstance(lookahead, SupportsProbes) and isinstance(lookahead, SupportsConfirmation)
    assert not isinstance(lookahead, SupportsTimesteps)


@pytest.mark.parametrize("snapshot_at", [0, 1, 2, 3])
def test_a_saved_ramp_resumed_mid_way_continues_the_same_levels(snapshot_at):
    def run(ramp: LinearRampSchedule, evaluations) -> None:
        for success, t in evaluations:
            ramp.set_timesteps(t - 50)  # the callback tells the time between evaluations too
            ramp.report(success, t)

    script = [(0.95, 100), (0.5, 200), (0.97, 300), (0.1, 400), (0.99, 500)]
    kinds = {"obs": {"target": 0.5, "step": 0.05}, "action": {"target": 1.0, "start": 0.5}}
    full = LinearRampSchedule(kinds, ramp_steps=400, warmup_steps=100, threshold=0.9)
    run(full, script)

    first = LinearRampSchedule(kinds, ramp_steps=400, warmup_steps=100, threshold=0.9)
    run(first, script[:snapshot_at])
    first.set_timesteps(script[snapshot_at][1] - 10)  # saved between two evaluations
    saved = json.loads(json.dumps(first.to_dict()))
    again = LinearRampSchedule.from_dict(saved)
    assert again.to_dict() == first.to_dict()
    assert again.levels == first.levels and again.mastered == first.mastered
    assert [again.levels_at(t) for t in range(0, 700, 7)] == [
        full.levels_at(t) for t in range(0, 700, 7)
    ]
    run(again, script[snapshot_at:])
    assert again.history == full.history and again.to_dict() == full.to_dict()
    assert again.done and again.mastered == {"obs": 0.5, "action": 1.0}


def test_from_dict_refuses_what_to_dict_did_not_write():
    with pytest.raises(ValueError, match="not a saved LinearRampSchedule"):
        LinearRampSchedule.from_dict({"config": {}})


def test_from_config_builds_it_from_a_yaml_block():
    ramp = LinearRampSchedule.from_config(
        {
            "algorithm": "ramp",
            "kinds": {"obs": {"target": 0.5}, "action": {"target": 0.2, "step": 0.1}},
            "ramp_steps": 1_000_000,
            "threshold": 0.8,
        }
    )
    assert ramp.threshold == 0.8 and ramp.warmup_steps == 0 and ramp.end_steps == 1_000_000
    assert ramp.levels_at(600_000) == {"obs": 0.3, "action": 0.1}
    assert ramp.kinds[1] == KindRamp("action", target=0.2, step=0.1)
    assert SCHEDULES == {"lookahead": CurriculumSchedule, "ramp": LinearRampSchedule}
    assert schedule_class("ramp") is LinearRampSchedule
    with pytest.raises(
        ValueError, match=r"'rmap': did you mean 'ramp'\? use one of lookahead, ramp"
    ):
        schedule_class("rmap")


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"kinds": {"obs": {"target": 0.5}}}, r"`ramp_steps` is required"),
        ({"ramp_steps": 10}, r"`kinds` is required"),
        (
            {"kinds": {"obs": {"target": 0.5}}, "ramp_steps": 10, "ramp_step": 5},
            r"'ramp_step'.*did you mean 'ramp_steps'",
        ),
        (
            {"kinds": {"obs": {"target": 0.5}}, "ramp_steps": 10, "eval_freq": 5},
            r"unknown key 'eval_freq'",
        ),
        (
            {"algorithm": "lookahead", "kinds": {}, "ramp_steps": 1},
            r"builds `algorithm: ramp`, got 'lookahead'",
        ),
        ("ramp", r"must be a mapping, got 'ramp'"),
    ],
)
def test_bad_configs_raise_value_error(config, match):
    with pytest.raises(ValueError, match=match):
        LinearRampSchedule.from_config(config)


@pytest.mark.parametrize(
    ("kinds", "kwargs", "match"),
    [
        (
            {"obs": {"target": 0.5}},
            {"ramp_steps": -1},
            r"`ramp_steps` must be an integer >= 0.*got -1",
        ),
        ({"obs": {"target": 0.5}}, {"ramp_steps": 1.5}, r"`ramp_steps`.*got 1\.5"),
        (
            {"obs": {"target": 0.5}},
            {"ramp_steps": 10, "warmup_steps": True},
            r"`warmup_steps`.*got True",
        ),
        ({"obs": {"target": 0.5}}, {"ramp_steps": 10, "threshold": 1.0}, r"`threshold`.*got 1\.0"),
        ({"obs": {"target": 0.5}}, {"ramp_steps": 10, "threshold": 0}, r"`threshold`.*got 0"),
        ({}, {"ramp_steps": 10}, r"non-empty mapping.*got \{\}"),
        ({"obs": {"step": 0.1}}, {"ramp_steps": 10}, r"kind 'obs': `target` is required"),
        ({"obs": {"targte": 0.5}}, {"ramp_steps": 10}, r"'targte'.*did you mean 'target'"),
        (
            {"obs": {"target": "high"}},
            {"ramp_steps": 10},
            r"`target` must be a finite number, got 'high'",
        ),
        ({"obs": {"target": float("nan")}}, {"ramp_steps": 10}, r"`target`.*got nan"),
        ({"obs": {"target": 0.5, "step": 0}}, {"ramp_steps": 10}, r"`step` must be > 0, got 0\.0"),
        (
            {"obs": {"target": 0.5, "ramp_steps": -5}},
            {"ramp_steps": 10},
            r"kind 'obs': `ramp_steps`.*got -5",
        ),
        (
            {"obs": 0.5},
            {"ramp_steps": 10},
            r"expected a mapping such as \{'target': 0\.5\}.*got 0\.5",
        ),
        ({"": {"target": 0.5}}, {"ramp_steps": 10}, r"non-empty string, got ''"),
    ],
)
def test_bad_ramps_raise_value_error(kinds, kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinearRampSchedule(kinds, **kwargs)


def test_bad_reports_raise():
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=10)
    with pytest.raises(ValueError, match="1.5"):
        ramp.report(1.5, 5)
    with pytest.raises(ValueError, match=r"`timesteps`.*got -1"):
        ramp.set_timesteps(-1)


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("done", "false", "state['done'] must be true or false, got 'false'"),
        ("history", {"a": 1}, "state['history'] must be a list of evaluations"),
        ("timesteps", -5, "state['timesteps'] must be an integer >= 0"),
        ("mastered", {"obs": "x"}, "state['mastered'] must hold levels"),
    ],
)
def test_a_crafted_ramp_state_is_refused_by_name(key, value, message):
    """A hand-edited state must not resume as something else (``"false"`` read as true)."""
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=100)
    saved = json.loads(json.dumps(ramp.to_dict()))
    saved["state"][key] = value
    with pytest.raises(ValueError, match=re.escape(message)):
        LinearRampSchedule.from_dict(saved)
