"""CurriculumSchedule driven by scripted success rates: exact event trajectories."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable

import pytest

from sb3_cl_callbacks import CurriculumSchedule, KindSchedule

Levels = dict[str, float]


def drive(
    schedule: CurriculumSchedule, success_of: Callable[[Levels, int], float], max_evals: int = 50
) -> None:
    """Evaluate like a driver would: train-eval at ``levels``, then run every probe."""
    evals = 0
    while not schedule.done and evals < max_evals:
        evals += 1
        schedule.report(success_of(schedule.levels, evals), timesteps=evals)
        while (probe := schedule.next_probe()) is not None:
            schedule.report_probe(success_of(probe, evals), timesteps=evals)
    assert schedule.done, "the scripted run did not finish"


def scripted(successes: Iterable[float]) -> Callable[[Levels, int], float]:
    it = iter(successes)
    return lambda levels, evals: next(it)


def passes_below(**limits: float) -> Callable[[Levels, int], float]:
    """Success 1.0 when every level is at most its limit, else 0.0."""
    return lambda levels, evals: float(all(levels[k] <= v for k, v in limits.items()))


def trace(schedule: CurriculumSchedule) -> list[tuple]:
    return [(e["event"], e["kind"], *e["levels"].values()) for e in schedule.history]


def test_algorithm1_without_skip_ahead():
    s = CurriculumSchedule({"obs": {"step": 0.1, "skip_ahead": False}}, patience=2)
    drive(s, passes_below(obs=0.2))
    assert trace(s) == [
        ("mastered", None, 0.0),
        ("raised", "obs", 0.1),
        ("mastered", "obs", 0.1),
        ("raised", "obs", 0.2),
        ("mastered", "obs", 0.2),
        ("raised", "obs", 0.3),
        ("not_mastered", "obs", 0.3),
        ("not_mastered", "obs", 0.3),
        ("saturated", "obs", 0.2),
        ("done", None, 0.2),
    ]
    assert s.mastered == {"obs": 0.2}
    assert s.levels == {"obs": 0.2}
    assert s.stage == 3
    assert s.skip_ahead_jumps == 0
    assert [e["success"] for e in s.history] == [1, None, 1, None, 1, None, 0, 0, 0, None]


def test_algorithm1_with_skip_ahead_and_limit():
    # Skill grows 0.15 per training evaluation: at eval t the model passes levels <= 0.15 t.
    s = CurriculumSchedule({"obs": {"step": 0.1, "limit": 0.6}}, patience=2)
    drive(s, lambda levels, t: float(round(levels["obs"] * 10) <= 1.5 * t))
    assert trace(s) == [
        ("mastered", None, 0.0),  # t=1
        ("probe_passed", "obs", 0.1),
        ("probe_failed", "obs", 0.2),
        ("raised", "obs", 0.2),
        ("mastered", "obs", 0.2),  # t=2
        ("probe_passed", "obs", 0.3),
        ("probe_failed", "obs", 0.4),
        ("raised", "obs", 0.4),
        ("mastered", "obs", 0.4),  # t=3
        ("probe_failed", "obs", 0.5),
        ("raised", "obs", 0.5),
        ("mastered", "obs", 0.5),  # t=4
        ("probe_passed", "obs", 0.6),  # 0.7 is above the limit: not probed
        ("limit", "obs", 0.6),
        ("done", None, 0.6),
    ]
    assert s.mastered == {"obs": 0.6}
    assert s.skip_ahead_jumps == 3
    assert s.stage == 3
    assert [e["timesteps"] for e in s.history] == [1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 4, 4, 4, 4]


def test_skip_ahead_then_saturation_steps_back_to_highest_passing_probe():
    s = CurriculumSchedule({"obs": {"step": 0.1}}, patience=2)
    drive(s, passes_below(obs=0.3))
    assert trace(s) == [
        ("mastered", None, 0.0),
        ("probe_passed", "obs", 0.1),
        ("probe_passed", "obs", 0.2),
        ("probe_passed", "obs", 0.3),
        ("probe_failed", "obs", 0.4),
        ("raised", "obs", 0.4),
        ("not_mastered", "obs", 0.4),
        ("not_mastered", "obs", 0.4),
        ("saturated", "obs", 0.3),
        ("done", None, 0.3),
    ]
    assert s.mastered == {"obs": 0.3}
    assert s.skip_ahead_jumps == 3


def test_reward_and_obs_alternate_and_a_kind_with_skip_ahead_false_never_probes():
    s = CurriculumSchedule(
        {"reward": {"step": 1.0, "skip_ahead": False}, "obs": {"step": 0.1}}, patience=1
    )
    assert [k.skip_ahead for k in s.kinds] == [False, True]
    drive(s, passes_below(reward=1.0, obs=0.2))
    assert trace(s) == [
        ("mastered", None, 0.0, 0.0),
        ("probe_passed", "obs", 0.0, 0.1),
        ("probe_passed", "obs", 0.0, 0.2),
        ("probe_failed", "obs", 0.0, 0.3),
        ("raised", "reward", 1.0, 0.2),
        ("mastered", "reward", 1.0, 0.2),
        ("raised", "obs", 1.0, 0.3),
        ("not_mastered", "obs", 1.0, 0.3),
        ("saturated", "obs", 1.0, 0.2),
        ("raised", "reward", 2.0, 0.2),
        ("not_mastered", "reward", 2.0, 0.2),
        ("saturated", "reward", 1.0, 0.2),
        ("done", None, 1.0, 0.2),
    ]
    assert s.mastered == {"reward": 1.0, "obs": 0.2}
    assert not [e for e in s.history if e["event"].startswith("probe") and e["kind"] == "reward"]


def test_the_schedule_names_no_kind_a_kind_called_reward_probes_by_default():
    """Whether a kind acts at evaluation is the caller's knowledge, not the schedule's."""
    s = CurriculumSchedule({"reward": {"step": 1.0, "limit": 2.0}}, patience=1)
    assert s.kinds[0].skip_ahead is True
    drive(s, passes_below(reward=1.0))
    assert trace(s)[:3] == [
        ("mastered", None, 0.0),
        ("probe_passed", "reward", 1.0),
        ("probe_failed", "reward", 2.0),
    ]


def test_obs_and_action_alternate_then_the_other_kind_keeps_rising():
    s = CurriculumSchedule(
        {"obs": {"step": 0.1, "skip_ahead": False}, "action": {"step": 0.1, "skip_ahead": False}},
        patience=1,
    )
    drive(s, passes_below(obs=0.3, action=0.1))
    assert trace(s) == [
        ("mastered", None, 0.0, 0.0),
        ("raised", "obs", 0.1, 0.0),
        ("mastered", "obs", 0.1, 0.0),
        ("raised", "action", 0.1, 0.1),
        ("mastered", "action", 0.1, 0.1),
        ("raised", "obs", 0.2, 0.1),
        ("mastered", "obs", 0.2, 0.1),
        ("raised", "action", 0.2, 0.2),
        ("not_mastered", "action", 0.2, 0.2),
        ("saturated", "action", 0.2, 0.1),
        ("raised", "obs", 0.3, 0.1),
        ("mastered", "obs", 0.3, 0.1),
        ("raised", "obs", 0.4, 0.1),  # action is saturated: obs is raised again
        ("not_mastered", "obs", 0.4, 0.1),
        ("saturated", "obs", 0.3, 0.1),
        ("done", None, 0.3, 0.1),
    ]
    assert s.saturated == {"obs": True, "action": True}


def test_stage0_probes_every_skippable_kind_in_order():
    s = CurriculumSchedule({"obs": {"step": 0.1}, "action": {"step": 0.5}}, patience=1)
    drive(s, lambda lv, t: float(round(lv["obs"] * 10) + round(lv["action"] * 2) <= 2))
    assert trace(s)[:6] == [
        ("mastered", None, 0.0, 0.0),
        ("probe_passed", "obs", 0.1, 0.0),
        ("probe_passed", "obs", 0.2, 0.0),
        ("probe_failed", "obs", 0.3, 0.0),
        ("probe_failed", "action", 0.2, 0.5),  # action probed with obs at its new level
        ("raised", "obs", 0.3, 0.0),
    ]


def test_three_kinds_round_robin():
    kinds = {name: {"step": 1, "skip_ahead": False} for name in ("a", "b", "c")}
    s = CurriculumSchedule(kinds, patience=1)
    drive(s, passes_below(a=1, b=2, c=1))
    assert trace(s) == [
        ("mastered", None, 0, 0, 0),
        ("raised", "a", 1, 0, 0),
        ("mastered", "a", 1, 0, 0),
        ("raised", "b", 1, 1, 0),
        ("mastered", "b", 1, 1, 0),
        ("raised", "c", 1, 1, 1),
        ("mastered", "c", 1, 1, 1),
        ("raised", "a", 2, 1, 1),
        ("not_mastered", "a", 2, 1, 1),
        ("saturated", "a", 1, 1, 1),
        ("raised", "b", 1, 2, 1),
        ("mastered", "b", 1, 2, 1),
        ("raised", "c", 1, 2, 2),
        ("not_mastered", "c", 1, 2, 2),
        ("saturated", "c", 1, 2, 1),
        ("raised", "b", 1, 3, 1),
        ("not_mastered", "b", 1, 3, 1),
        ("saturated", "b", 1, 2, 1),
        ("done", None, 1, 2, 1),
    ]
    assert s.mastered == {"a": 1.0, "b": 2.0, "c": 1.0}
    assert s.stage == 7


def test_limit_saturates_without_training_and_nonzero_start():
    s = CurriculumSchedule(
        {"obs": {"step": 0.25, "start": 0.5, "limit": 1.0, "skip_ahead": False}}, patience=1
    )
    drive(s, lambda levels, t: 1.0)
    assert trace(s) == [
        ("mastered", None, 0.5),
        ("raised", "obs", 0.75),
        ("mastered", "obs", 0.75),
        ("raised", "obs", 1.0),
        ("mastered", "obs", 1.0),
        ("limit", "obs", 1.0),
        ("done", None, 1.0),
    ]


def test_limit_on_one_kind_lets_the_other_continue():
    s = CurriculumSchedule(
        {"obs": {"step": 0.1, "limit": 0.1, "skip_ahead": False}, "action": {"step": 1.0}},
        patience=1,
    )
    drive(s, passes_below(action=1.0))
    assert trace(s) == [
        ("mastered", None, 0.0, 0.0),
        ("probe_passed", "action", 0.0, 1.0),
        ("probe_failed", "action", 0.0, 2.0),
        ("raised", "obs", 0.1, 1.0),
        ("mastered", "obs", 0.1, 1.0),
        ("raised", "action", 0.1, 2.0),
        ("not_mastered", "action", 0.1, 2.0),
        ("saturated", "action", 0.1, 1.0),
        ("limit", "obs", 0.1, 1.0),
        ("done", None, 0.1, 1.0),
    ]


def test_patience_counts_failures_per_level_and_resets_after_raise():
    s = CurriculumSchedule({"obs": {"step": 0.1, "skip_ahead": False}}, patience=3)
    drive(s, scripted([1.0, 0.5, 0.95, 0.1, 0.2, 0.3]))
    assert trace(s) == [
        ("mastered", None, 0.0),
        ("raised", "obs", 0.1),
        ("not_mastered", "obs", 0.1),
        ("mastered", "obs", 0.1),
        ("raised", "obs", 0.2),
        ("not_mastered", "obs", 0.2),
        ("not_mastered", "obs", 0.2),
        ("not_mastered", "obs", 0.2),
        ("saturated", "obs", 0.1),
        ("done", None, 0.1),
    ]


def test_per_kind_patience_overrides_the_default():
    s = CurriculumSchedule(
        {
            "a": {"step": 1, "skip_ahead": False, "patience": 1},
            "b": {"step": 1, "skip_ahead": False},
        },
        patience=2,
    )
    drive(s, passes_below(a=0, b=0))
    assert [e["event"] for e in s.history] == [
        "mastered",
        "raised",  # a
        "not_mastered",
        "saturated",  # a after 1 failure
        "raised",  # b
        "not_mastered",
        "not_mastered",
        "saturated",  # b after 2 failures
        "done",
    ]


def test_stage0_failure_saturates_everything():
    s = CurriculumSchedule({"obs": {"step": 0.1}, "action": {"step": 0.1}}, patience=2)
    drive(s, lambda levels, t: 0.5)
    assert trace(s) == [
        ("not_mastered", None, 0.0, 0.0),
        ("not_mastered", None, 0.0, 0.0),
        ("saturated", None, 0.0, 0.0),
        ("done", None, 0.0, 0.0),
    ]
    assert s.mastered == {"obs": None, "action": None}
    assert s.stage == 0


def test_stage0_patience_gives_learning_the_task_longer_than_a_raised_level():
    s = CurriculumSchedule(
        {"obs": {"step": 0.1, "skip_ahead": False}}, patience=1, stage0_patience=3
    )
    drive(s, scripted([0.1, 0.2, 0.95, 0.5]))
    assert trace(s) == [
        ("not_mastered", None, 0.0),
        ("not_mastered", None, 0.0),
        ("mastered", None, 0.0),
        ("raised", "obs", 0.1),
        ("not_mastered", "obs", 0.1),
        ("saturated", "obs", 0.0),
        ("done", None, 0.0),
    ]
    again = CurriculumSchedule.from_dict(s.to_dict())
    assert (again.patience, again.stage0_patience) == (1, 3)
    gives_up = CurriculumSchedule({"obs": {"step": 0.1}}, patience=5, stage0_patience=2)
    drive(gives_up, lambda levels, t: 0.5)
    assert [e["event"] for e in gives_up.history] == [
        "not_mastered",
        "not_mastered",
        "saturated",
        "done",
    ]


def test_success_must_beat_the_threshold():
    s = CurriculumSchedule({"obs": {"step": 0.1}}, threshold=0.9, patience=1)
    assert s.report(0.9) == "saturated"  # exactly 0.9 is not "> 90%"
    s = CurriculumSchedule({"obs": {"step": 0.1}}, threshold=0.9, patience=1)
    assert s.report(0.9001) == "mastered"
    assert s.report_probe(0.9) is False


def test_a_lucky_evaluation_is_rejected_by_its_confirmation():
    s = CurriculumSchedule({"obs": {"step": 0.1, "skip_ahead": False}}, patience=2, confirm=True)
    assert s.report(0.95, timesteps=10) == "confirm"
    assert s.confirming and s.confirmation_levels == {"obs": 0.0}
    with pytest.raises(RuntimeError, match="confirmation is due"):
        s.report(0.95)
    assert s.report_confirmation(0.85, timesteps=10) == "not_mastered"
    assert s.mastered == {"obs": None} and not s.confirming
    assert s.report(0.93, timesteps=20) == "confirm"
    assert s.report_confirmation(0.91, timesteps=20) == "mastered"
    assert s.mastered == {"obs": 0.0} and s.levels == {"obs": 0.1}
    assert [(e["event"], e["success"]) for e in s.history] == [
        ("confirming", 0.95),
        ("unconfirmed", 0.85),
        ("not_mastered", 0.85),
        ("confirming", 0.93),
        ("mastered", 0.91),
        ("raised", None),
    ]
    # the rejection counted toward patience: one more failure at obs 0.1 would not saturate
    # stage 0, it is a new level; two unconfirmed evaluations there saturate it
    assert s.report(0.95) == "confirm" and s.report_confirmation(0.5) == "not_mastered"
    assert s.report(0.95) == "confirm" and s.report_confirmation(0.5) == "saturated"
    assert s.mastered == {"obs": 0.0} and s.done


def test_a_probe_rejected_by_its_confirmation_steps_back():
    s = CurriculumSchedule({"obs": {"step": 0.1, "limit": 1.0}}, confirm=True)
    assert s.report(0.99) == "confirm" and s.report_confirmation(0.97) == "mastered"
    assert s.next_probe() == {"obs": 0.1}
    assert s.report_probe(0.96) is False and s.confirming
    assert s.confirmation_levels == {"obs": 0.1}
    assert s.report_confirmation(0.95) == "probe_passed"
    assert s.mastered == {"obs": 0.1} and s.next_probe() == {"obs": 0.2}
    assert s.report_probe(0.92) is False
    assert s.report_confirmation(0.88) == "probe_failed"  # 0.2 looked mastered; it is not
    assert s.mastered == {"obs": 0.1} and s.levels == {"obs": 0.2} and s.next_probe() is None
    assert [e["event"] for e in s.history][-4:] == [
        "confirming",
        "unconfirmed",
        "probe_failed",
        "raised",
    ]
    again = CurriculumSchedule.from_dict(s.to_dict())
    assert again.confirm and again.to_dict() == s.to_dict()


def test_a_pending_confirmation_survives_a_save():
    s = CurriculumSchedule({"obs": {"step": 0.1}}, confirm=True)
    assert s.report(0.95) == "confirm"
    again = CurriculumSchedule.from_dict(s.to_dict())
    assert again.confirming and again.report_confirmation(0.96) == "mastered"


def test_float_steps_are_exact():
    s = CurriculumSchedule({"obs": {"step": 0.1, "limit": 0.3, "skip_ahead": False}}, patience=1)
    drive(s, lambda levels, t: 1.0)
    assert [e["levels"]["obs"] for e in s.history if e["event"] == "mastered"] == [
        0.0,
        0.1,
        0.2,
        0.3,
    ]
    assert s.mastered["obs"] == 0.3
    assert KindSchedule("obs", 0.05).level(7) == 0.35


@pytest.mark.parametrize("snapshot_after", [1, 3, 4, 7])
def test_round_trip_mid_run_continues_identically(snapshot_after):
    kinds = {
        "reward": {"step": 1.0, "skip_ahead": False},
        "obs": {"step": 0.1, "limit": 0.5},
        "action": {"step": 0.2},
    }
    success_of = passes_below(reward=2.0, obs=0.3, action=0.4)
    s = CurriculumSchedule(kinds, threshold=0.8, patience=2)
    calls = 0
    # Stop after `snapshot_after` reports of either type (possibly mid-probe).
    while calls < snapshot_after:
        if s.probing:
            s.report_probe(success_of(s.next_probe(), 0), timesteps=calls)
        else:
            s.report(success_of(s.levels, 0), timesteps=calls)
        calls += 1
    restored = CurriculumSchedule.from_dict(json.loads(json.dumps(s.to_dict())))
    assert restored.to_dict() == s.to_dict()
    assert restored.probing == s.probing
    for schedule in (s, restored):
        while schedule.probing:
            schedule.report_probe(success_of(schedule.next_probe(), 0), timesteps=99)
        drive(schedule, success_of)
    assert restored.history == s.history
    assert restored.to_dict() == s.to_dict()
    assert s.mastered == {"reward": 2.0, "obs": 0.3, "action": 0.4}


def test_misuse_raises():
    s = CurriculumSchedule({"obs": {"step": 0.1}}, patience=1)
    with pytest.raises(RuntimeError, match="no SkipAhead probe"):
        s.report_probe(1.0)
    with pytest.raises(ValueError, match="1.5"):
        s.report(1.5)
    s.report(1.0)
    with pytest.raises(RuntimeError, match="report_probe"):
        s.report(1.0)
    s.report_probe(0.0)
    s.report(0.0)
    assert s.done
    with pytest.raises(RuntimeError, match="done"):
        s.report(1.0)


@pytest.mark.parametrize(
    ("kinds", "kwargs", "match"),
    [
        ({"obs": {"stpe": 0.1}}, {}, r"'stpe'.*did you mean 'step'"),
        ({"obs": {"step": 0.1, "limt": 1}}, {}, r"'limt'.*did you mean 'limit'"),
        ({"obs": {"step": 0}}, {}, r"`step` must be > 0, got 0"),
        ({"obs": {"step": -0.1}}, {}, r"got -0\.1"),
        ({"obs": {"step": 0.1, "start": 1.0, "limit": 0.5}}, {}, r"`limit` must be >= start.*0\.5"),
        ({"obs": {"step": 0.1}}, {"threshold": 0}, r"`threshold`.*got 0"),
        ({"obs": {"step": 0.1}}, {"threshold": 1.5}, r"`threshold`.*got 1\.5"),
        ({"obs": {"step": 0.1}}, {"patience": 0}, r"`patience`.*got 0"),
        ({"obs": {"step": 0.1, "patience": 0}}, {}, r"kind 'obs': `patience`.*got 0"),
        ({}, {}, r"non-empty mapping.*got \{\}"),
        ({"": {"step": 0.1}}, {}, r"non-empty string, got ''"),
        ({"obs": {"limit": 1.0}}, {}, r"`step` is required"),
        ({"obs": 0.1}, {}, r"expected a mapping.*got 0\.1"),
        ({"obs": {"step": 0.1, "skip_ahead": "no"}}, {}, r"`skip_ahead` must be True or False"),
        ({"obs": {"step": 0.1, "skip_ahead": None}}, {}, r"True or False, got None"),
    ],
)
def test_bad_schedules_raise_value_error(kinds, kwargs, match):
    with pytest.raises(ValueError, match=match):
        CurriculumSchedule(kinds, **kwargs)


def test_wilson_confirmation_needs_the_lower_bound_above_the_threshold():
    """With confirm_z, 0.91 over 500 episodes (Wilson lower bound 0.882) does not confirm;
    0.93 over 500 (lower bound 0.905) does; a probe is judged the same way; the test and its
    setting survive a save."""
    from scipy.stats import binomtest

    from sb3_cl_callbacks.schedule import wilson_lower_bound

    for k, n in ((455, 500), (90, 100), (999, 1000), (0, 10)):
        want = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson").low
        assert wilson_lower_bound(k / n, n, 1.959963984540054) == pytest.approx(want, abs=1e-12)
    plain = CurriculumSchedule({"obs": {"step": 0.1}}, patience=2, confirm=True)
    assert plain.report(0.95) == "confirm" and plain.report_confirmation(0.91, 0, 500) == "mastered"
    s = CurriculumSchedule({"obs": {"step": 0.1}}, patience=3, confirm=True, confirm_z=1.96)
    assert s.report(0.95, 10) == "confirm"
    with pytest.raises(ValueError, match="episode count"):
        s.confirms(0.95)
    assert s.report_confirmation(0.91, 10, episodes=500) == "not_mastered"
    assert s.history[-2]["event"] == "unconfirmed" and s.mastered == {"obs": None}
    assert s.report(0.95, 20) == "confirm"
    assert s.report_confirmation(0.93, 20, episodes=500) == "mastered"
    # SkipAhead probes obs 0.1: passed, then confirmed at 0.91 of 500: rejected, steps back
    assert s.next_probe() == {"obs": 0.1}
    s.report_probe(0.99, 20)
    assert s.confirming and s.report_confirmation(0.91, 20, episodes=500) == "probe_failed"
    assert s.mastered == {"obs": 0.0}
    again = CurriculumSchedule.from_dict(s.to_dict())
    assert again.confirm_z == 1.96 and again.to_dict() == s.to_dict()
    with pytest.raises(ValueError, match="confirm_z"):
        CurriculumSchedule({"obs": {"step": 0.1}}, confirm=True, confirm_z=-1)
