"""Ladders raised until failure: a sweep stops a baseline or randomisation ladder once the
levels right below failed on every seed under every rule, and a curriculum over n kinds gets n
times ``budget_per_kind``. Real rows in a real store; one real sweep on a local Ray."""

import pytest
from conftest import Quiet

from sb3_robust_cl.config.sweep_file import parse_sweep
from sb3_robust_cl.report.writer import write_report
from sb3_robust_cl.run.ladders import Ladders, level_failed
from sb3_robust_cl.run.results import ResultsStore, load_results
from sb3_robust_cl.run.sweep_driver import plan, run_sweep
from sb3_robust_cl.run.sweep_run import base_row

TINY = {"n_envs": 2, "policy_kwargs": "dict(net_arch=[8])", "n_steps": 16, "batch_size": 32}


def ladder_sweep(**extra):
    return {
        "games": ["simple_spread_v3"],
        "seeds": [0, 1],
        "budget": 64,
        "threshold": 0.9,
        "eval_episodes": 10,
        "env_kwargs": {"max_cycles": 10, "N": 1},
        "hyperparams": {**TINY, "n_epochs": 1},
        "skip_after_failed_levels": 2,
        "methods": {
            "baseline": {"levels": {"obs": {"step": 0.1, "stop": 0.4}, "action": [0.5]}},
            "randomisation": {"levels": {"obs": [0.2, 0.4]}},
            "curriculum": {"kinds": ["obs", ["obs", "action"]], "budget_per_kind": 100},
        },
        **extra,
    }


def row(run, success, *, any_rule=None, status="ok"):
    evaluation = {"success_mean": success, "episodes": 10, "role": "fixed"}
    if any_rule is not None:
        evaluation["success_any_mean"] = any_rule
    return {**base_row(run), "status": status, "success_mean": success, "evaluations": [evaluation]}


def test_a_level_fails_only_when_every_rule_is_at_or_below_the_threshold():
    run = parse_sweep(ladder_sweep()).runs[0]
    assert level_failed(row(run, 0.5)) is True
    assert level_failed(row(run, 0.9)) is True  # mastered means above the threshold
    assert level_failed(row(run, 0.5, any_rule=0.95)) is False  # the paper's rule holds it
    assert level_failed(row(run, 0.95)) is False
    assert level_failed({**base_row(run), "status": "failed"}) is None  # crashed: no verdict
    assert level_failed({**base_row(run), "status": "skipped"}) is True


def test_a_ladder_level_waits_for_every_seed_below_and_stops_after_two_failures(tmp_path):
    sweep = parse_sweep(ladder_sweep())
    runs = {run.run_id: run for run in sweep.runs}
    ladders = Ladders(sweep.runs, sweep.skip_after_failed_levels)
    store = ResultsStore(tmp_path)
    game = "simple_spread_v3"

    def put(level, seed, success, **kw):
        run = runs[f"{game}-baseline-obs{level}-seed{seed}"]
        store.write_row(row(run, success, **kw))

    def verdict(level, seed=0):
        return ladders.verdict(runs[f"{game}-baseline-obs{level}-seed{seed}"], store.read_row)

    assert [ladders.position(runs[f"{game}-baseline-obs{x}-seed0"]) for x in (0, 0.1, 0.4)] == [
        0,
        1,
        4,
    ]
    assert verdict(0) == verdict(0.1) == "run"  # nothing below two levels
    assert verdict(0.2) == "wait"  # levels 0 and 0.1 unknown
    put(0, 0, 0.5)
    put(0, 1, 0.5)
    put(0.1, 0, 0.2)
    assert verdict(0.2) == "wait"  # seed 1 has not finished 0.1
    put(0.1, 1, 0.95)  # seed 1 holds 0.1: go on
    assert verdict(0.2) == "run"
    put(0.1, 1, 0.3)
    assert verdict(0.2) == "skip" and verdict(0.2, seed=1) == "skip"
    assert ladders.reason(runs[f"{game}-baseline-obs0.2-seed0"]) == (
        "obs levels 0, 0.1 failed on every seed"
    )
    put(0.1, 1, 0.3, any_rule=0.97)  # the any-step rule holds it on seed 1
    assert verdict(0.2) == "run"
    # a skipped level counts as failed for the levels above it; a crash never stops a ladder
    put(0.1, 1, 0.3)
    store.write_row({**row(runs[f"{game}-baseline-obs0.2-seed0"], 0.0), "status": "skipped"})
    store.write_row({**row(runs[f"{game}-baseline-obs0.2-seed1"], 0.0), "status": "skipped"})
    assert verdict(0.3) == "skip"
    store.write_row({**base_row(runs[f"{game}-baseline-obs0.2-seed1"]), "status": "failed"})
    assert verdict(0.3) == "run"
    # other ladders are their own: action has one level, randomisation its own levels
    assert ladders.verdict(runs[f"{game}-baseline-action0.5-seed0"], store.read_row) == "run"
    dr = runs[f"{game}-randomisation-obs0-0.4-seed0"]
    assert ladders.position(dr) == 1 and ladders.verdict(dr, store.read_row) == "run"
    # without the setting nothing is ever skipped
    assert (
        Ladders(sweep.runs, None).verdict(runs[f"{game}-baseline-obs0.3-seed0"], store.read_row)
        == "run"
    )


def test_a_randomisation_ladder_is_its_own_curve_and_one_top_is_evaluated_on_the_grid():
    runs = {run.run_id: run for run in parse_sweep(ladder_sweep()).runs}
    assert runs["simple_spread_v3-randomisation-obs0-0.4-seed0"].eval_levels == {}
    data = ladder_sweep()
    data["methods"]["randomisation"]["levels"] = {"obs": [0.2]}
    one = {run.run_id: run for run in parse_sweep(data).runs}
    assert one["simple_spread_v3-randomisation-obs0-0.2-seed0"].eval_levels == {
        "obs": [0.0, 0.1, 0.2, 0.3, 0.4]
    }


def test_budget_per_kind_scales_with_the_kinds_and_bad_settings_are_refused():
    runs = {run.run_id: run for run in parse_sweep(ladder_sweep()).runs}
    assert runs["simple_spread_v3-curriculum-obs-skip-seed0"].budget == 100
    assert runs["simple_spread_v3-curriculum-obs+action-skip-seed0"].budget == 200
    both = ladder_sweep()
    both["methods"]["curriculum"]["budget"] = 50
    with pytest.raises(ValueError, match="budget_per_kind"):
        parse_sweep(both)
    with pytest.raises(ValueError, match="skip_after_failed_levels"):
        parse_sweep(ladder_sweep(skip_after_failed_levels=0))
    assert parse_sweep(ladder_sweep(skip_after_failed_levels=None)).skip_after_failed_levels is None


def test_a_ladder_may_run_on_fewer_seeds_than_the_curricula():
    data = ladder_sweep(seeds=[0, 1, 2])
    data["methods"]["baseline"]["seeds"] = [0, 2]
    data["methods"]["randomisation"]["seeds"] = [1]
    runs = parse_sweep(data).runs
    seeds = {
        m: sorted({r.seed for r in runs if r.method == m})
        for m in ("baseline", "randomisation", "curriculum")
    }
    assert seeds == {"baseline": [0, 2], "randomisation": [1], "curriculum": [0, 1, 2]}
    for bad in ([3], [], [True], "0"):
        data["methods"]["baseline"]["seeds"] = bad
        with pytest.raises(ValueError, match="methods.baseline.seeds"):
            parse_sweep(data)


@pytest.fixture(scope="module")
def ray_address():
    ray = pytest.importorskip("ray")
    context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield context.address_info["address"]
    ray.shutdown()


def test_a_sweep_skips_the_levels_above_two_failed_ones_and_the_report_lists_them(
    ray_address, tmp_path
):
    # 64 agent-steps learn nothing: at threshold 0.99 every level fails on every seed
    data = ladder_sweep(threshold=0.99)
    data["methods"] = {"baseline": {"levels": {"obs": {"step": 0.1, "stop": 0.3}}}}
    sweep = parse_sweep(data)
    console = Quiet()
    summary = run_sweep(sweep, tmp_path, console=console)
    assert (summary.ok, summary.failed, summary.skipped_levels) == (4, 0, 4)
    frame = load_results(tmp_path).set_index("run_id")
    status = {run_id: frame.loc[run_id, "status"] for run_id in frame.index}
    for seed in (0, 1):
        assert status[f"simple_spread_v3-baseline-obs0-seed{seed}"] == "ok"
        assert status[f"simple_spread_v3-baseline-obs0.1-seed{seed}"] == "ok"
        assert status[f"simple_spread_v3-baseline-obs0.2-seed{seed}"] == "skipped"
        assert status[f"simple_spread_v3-baseline-obs0.3-seed{seed}"] == "skipped"
    assert frame.loc["simple_spread_v3-baseline-obs0.3-seed1", "error"] == (
        "obs levels 0.1, 0.2 failed on every seed"
    )
    # lower levels ran first on every seed: no skipped level was ever trained
    assert not (tmp_path / "runs" / "simple_spread_v3-baseline-obs0.2-seed0").exists()
    assert any("not trained (obs levels 0, 0.1 failed" in line for line in console.lines)
    assert [state for _, state in plan(sweep, tmp_path)].count("skipped") == 4
    again = run_sweep(sweep, tmp_path, console=Quiet())  # decided again, the same way
    assert (again.ok, again.failed, again.skipped, again.skipped_levels) == (0, 0, 4, 4)
    report = write_report([tmp_path], tmp_path / "report").read_text()
    assert "4 ladder levels not trained" in report and "## Ladder levels not trained" in report
    assert "Runs: 8 (4 ok, 0 failed, 4 ladder levels not trained" in report
    assert "Seeds: 0, 1. Mastered: success > 0.99." in report
    assert "## Failed runs" not in report


def test_the_report_marks_a_mastery_at_the_top_of_a_ladder_as_censored(tmp_path):
    data = ladder_sweep(seeds=[0])
    data["methods"] = {"baseline": {"levels": {"obs": [0.0, 0.1, 0.2]}}}
    runs = {run.run_id: run for run in parse_sweep(data).runs}
    store = ResultsStore(tmp_path)
    for level, success in ((0.0, 0.99), (0.1, 0.95)):  # 0.2 not run (yet): 0.1 is the top
        run = runs[f"simple_spread_v3-baseline-obs{level:g}-seed0"]
        evaluation = {
            "role": "fixed",
            "noise_obs": level,
            "noise_action": 0.0,
            "noise_dynamics": 0.0,
            "success_mean": success,
            "success_std": 0.1,
            "return_mean": -1.0,
            "episodes": 10,
        }
        store.write_row(
            {
                **base_row(run),
                "status": "ok",
                "success_mean": success,
                "success_std": 0.1,
                "return_mean": -1.0,
                "converged": True,
                "evaluations": [evaluation],
            }
        )
    store.rebuild_csv()
    report = write_report([tmp_path], tmp_path / "report").read_text()
    assert "| highest mastered per seed | >= 0.1 |" in report
    assert "Highest mastered here: baseline >= 0.1." in report
