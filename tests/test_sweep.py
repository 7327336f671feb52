"""Sweeps on a real local Ray: the smoke grid end to end, kill and resume, failures, bad files."""

import importlib.metadata
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import Quiet, lock_held_elsewhere, tiny_curriculum, tiny_sweep

from sb3_robust_cl.cli import main
from sb3_robust_cl.config.sweep_file import load_sweep, parse_sweep
from sb3_robust_cl.run.results import ResultsStore, load_results
from sb3_robust_cl.run.sweep_driver import check_configs, plan, run_sweep
from sb3_robust_cl.run.sweep_run import base_row, build_run_config

ray = pytest.importorskip("ray")

SWEEPS = Path(__file__).resolve().parent.parent / "zoo_configs" / "sweeps"
SMOKE = SWEEPS / "smoke.yml"


@pytest.fixture(scope="module")
def ray_address():
    """One local Ray for the whole module (start-up is ~10 s); 2 CPUs at most."""
    context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield context.address_info["address"]
    ray.shutdown()


def test_smoke_sweep_end_to_end_then_rerun_skips_everything(ray_address, tmp_path):
    sweep = load_sweep(SMOKE)
    ids = [run.run_id for run in sweep.runs]
    assert len(ids) == len(set(ids)) == 6
    console = Quiet()
    summary = run_sweep(sweep, tmp_path, console=console)
    assert (summary.ok, summary.failed, summary.skipped) == (6, 0, 0)
    # progress: done / running / failed; 2 CPUs keep 2 running until the queue is empty
    progress = [line for line in console.lines if line.startswith("[")]
    assert [p.split(" done")[0] for p in progress] == [f"[{i}/6" for i in range(1, 7)]
    running = [int(p.split("| ")[1].split(" running")[0]) for p in progress]
    assert running == [2, 2, 2, 2, 1, 0], progress
    assert all("| 0 failed]" in p for p in progress)

    frame = load_results(tmp_path)
    assert sorted(frame["run_id"]) == sorted(ids)
    assert set(frame["status"]) == {"ok"}
    for _, row in frame.iterrows():
        run_dir = tmp_path / row["run_dir"]
        assert (run_dir / "simple_spread_v3.zip").is_file()
        assert (run_dir / "simple_spread_v3" / "config.yml").is_file()
        assert (tmp_path / row["tensorboard_dir"]).is_dir()
        assert row["timesteps"] > 0 and row["wall_seconds"] > 0
        assert row["evaluations"], row["run_id"]
        assert row["evaluations"][0]["episodes"] == 50
        versions = row["versions"]  # what made it, down to the worker's mpe2 and Ray
        assert versions["mpe2"] == importlib.metadata.version("mpe2")
        assert versions["ray"] == importlib.metadata.version("ray")
        run_versions = (run_dir / "simple_spread_v3" / "versions.yml").read_text()
        assert yaml.safe_load(run_versions) == versions
    by_id = frame.set_index("run_id")
    # baseline: evaluated at its fixed level; reward noise is evaluated noise-free
    obs = by_id.loc["simple_spread_v3-baseline-obs0.2-seed0"]
    assert obs["levels"] == {"obs": 0.2} and obs["evaluations"][0]["noise_obs"] == 0.2
    reward = by_id.loc["simple_spread_v3-baseline-reward5-seed0"]
    assert reward["evaluations"][0]["noise_obs"] == 0.0
    assert reward["budget"] == 300
    # curriculum: mastered levels recorded, evaluated there and on the (obs, action) grid
    pair = by_id.loc["simple_spread_v3-curriculum-obs+action-skip-seed0"]
    assert set(pair["mastered"]) == {"obs", "action"} and pair["budget"] == 400
    grid = [e for e in pair["evaluations"] if e["role"] == "grid"]
    assert {(e["noise_obs"], e["noise_action"]) for e in grid} == {
        (0.0, 0.0),
        (0.0, 0.5),
        (0.2, 0.0),
        (0.2, 0.5),
    }
    config = yaml.safe_load(
        (tmp_path / pair["run_dir"] / "simple_spread_v3" / "config.yml").read_text()
    )
    assert config["env_kwargs"]["N"] == 1  # the sweep's overrides are in the run's config
    assert config["curriculum"]["skip_ahead"] is True

    mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "rows").iterdir()}
    again = run_sweep(sweep, tmp_path, console=Quiet())
    assert (again.ok, again.failed, again.skipped) == (0, 0, 6)
    assert mtimes == {p.name: p.stat().st_mtime_ns for p in (tmp_path / "rows").iterdir()}


def test_kill_mid_sweep_and_resume_repeats_and_loses_nothing(ray_address, tmp_path):
    """SIGKILL the `sweep` CLI (joined to the module's Ray with --address) once rows exist."""
    command = [
        sys.executable,
        "-m",
        "sb3_robust_cl.cli",
        "sweep",
        str(SMOKE),
        "-f",
        str(tmp_path),
        "--address",
        ray_address,
        "--max-concurrent",
        "1",
    ]
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    rows = tmp_path / "rows"
    deadline = time.monotonic() + 300  # generous: a loaded 2-core machine is slow
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if rows.is_dir() and len(list(rows.glob("*.json"))) >= 2:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    time.sleep(2)  # Ray stops the dead driver's task
    before = {p.name: p.stat().st_mtime_ns for p in rows.glob("*.json")}
    assert 2 <= len(before) < 6, f"kill came too late or too early: {sorted(before)}"

    summary = run_sweep(load_sweep(SMOKE), tmp_path, console=Quiet())
    assert summary.skipped == len(before)
    assert summary.ok == 6 - len(before) and summary.failed == 0
    after = {p.name: p.stat().st_mtime_ns for p in rows.glob("*.json")}
    assert len(after) == 6
    assert all(after[name] == mtime for name, mtime in before.items())
    frame = load_results(tmp_path)
    assert sorted(frame["run_id"]) == sorted(r.run_id for r in load_sweep(SMOKE).runs)
    assert frame["run_id"].is_unique and set(frame["status"]) == {"ok"}
    # every run folder is the run's own, however many attempts it took
    assert all(p.name == "simple_spread_v3_1" for p in tmp_path.glob("runs/*/ppo/*"))


def test_failed_run_is_recorded_does_not_stop_others_and_is_retried(ray_address, tmp_path):
    # a run that fails on Ray only (the configuration builds; its callback cannot save)
    failing = {
        "callback": {
            "stable_baselines3.common.callbacks.CheckpointCallback": {
                "save_freq": 1000,
                "save_path": "/proc/sb3-robust-cl-no-folder",
            }
        }
    }
    data = {
        "games": {"simple_spread_v3": None, "simple_push_v3": {"hyperparams": failing}},
        "seeds": [0],
        "budget": 64,
        "eval_episodes": 4,
        "env_kwargs": {"max_cycles": 10},
        "hyperparams": {"n_envs": 1, "policy_kwargs": "dict(net_arch=[8])", "n_steps": 16},
        "methods": {"baseline": {"levels": {"obs": [0.1]}}},
    }
    sweep = parse_sweep(data)
    summary = run_sweep(sweep, tmp_path, console=Quiet())
    assert (summary.ok, summary.failed) == (1, 1)
    frame = load_results(tmp_path).set_index("run_id")
    failed = frame.loc["simple_push_v3-baseline-obs0.1-seed0"]
    assert failed["status"] == "failed" and "sb3-robust-cl-no-folder" in failed["error"]
    assert (tmp_path / "runs" / "simple_push_v3-baseline-obs0.1-seed0" / "error.txt").is_file()
    assert frame.loc["simple_spread_v3-baseline-obs0.1-seed0", "status"] == "ok"
    states = dict((run.run_id, state) for run, state in plan(sweep, tmp_path))
    assert sorted(states.values()) == ["failed", "finished"]

    again = run_sweep(sweep, tmp_path, console=Quiet())  # retries the failed run only
    assert (again.skipped, again.failed) == (1, 1)
    assert len(ResultsStore(tmp_path).rows()) == 2


def write(tmp_path, text):
    path = tmp_path / "bad.yml"
    path.write_text(text)
    return path


GOOD = """
games: [simple_spread_v3]
seeds: [0]
budget: 100
methods:
  baseline: {levels: {obs: [0.0, 0.1]}}
"""


@pytest.mark.parametrize(
    "text, message",
    [
        (
            GOOD.replace("baseline:", "baselin:"),
            "unknown method 'baselin': did you mean 'baseline'?",
        ),
        (GOOD.replace("seeds: [0]", "seeds: []"), "`seeds` must be a non-empty list"),
        (GOOD.replace("[simple_spread_v3]", "[]"), "`games` must be a non-empty list"),
        (GOOD.replace("[0.0, 0.1]", "[0.0, -0.1]"), "bad level -0.1"),
        (GOOD.replace("[0.0, 0.1]", "0.5"), "must be a list of levels"),
        (GOOD.replace("[0.0, 0.1]", "[]"), "must be a list of levels"),
        (GOOD.replace("[0.0, 0.1]", "[0.1, 0.1]"), "lists level 0.1 twice"),
        (GOOD.replace("obs:", "obz:"), "unknown noise kind 'obz'"),
        (GOOD.replace("seeds:", "seed:"), "did you mean 'seeds'?"),
        (GOOD.replace("budget: 100", "budget: -5"), "`budget` must be a positive integer"),
        (GOOD.replace("budget: 100", ""), "no budget for baseline"),
        (GOOD.replace("{levels: {obs: [0.0, 0.1]}}", "{}"), "`methods.baseline` has no levels"),
        ("methods: {}\n", "`games` must be a non-empty list"),
        ("- a list\n", "must be a mapping"),
        (GOOD + "hyperparams: {n_stepz: 8}\n", "did you mean 'n_steps'?"),
        (GOOD + "hyperparams: {n_timesteps: 8}\n", "must not set 'n_timesteps'"),
    ],
)
def test_malformed_sweep_exits_2_with_one_line(tmp_path, capsys, text, message):
    code = main(["sweep", str(write(tmp_path, text)), "-f", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not (tmp_path / "out" / "rows").exists()


def test_run_ids_are_deterministic_and_paper_sweeps_are_valid(capsys):
    first = [r.run_id for r in load_sweep(SMOKE).runs]
    assert first == [r.run_id for r in load_sweep(SMOKE).runs]
    assert "simple_spread_v3-curriculum-reward-seed0" in first  # no SkipAhead tag for reward
    # obs 0 and reward 0 are the same noise-free training: one run
    assert "simple_spread_v3-baseline-obs0-seed0" in first
    assert "simple_spread_v3-baseline-reward0-seed0" not in first
    counts = {}
    for name in ("paper_cn", "paper_ka", "paper_pd", "paper_cn_small"):
        sweep = load_sweep(SWEEPS / f"{name}.yml")
        check_configs(sweep)
        ids = [r.run_id for r in sweep.runs]
        assert len(ids) == len(set(ids))
        seeds = {0, 1, 2} if name == "paper_cn_small" else {0, 1, 2, 3, 4}
        assert {r.seed for r in sweep.runs} == seeds
        counts[name] = len(ids)
    cn = load_sweep(SWEEPS / "paper_cn.yml")
    kinds = {r.kinds for r in cn.runs if r.method == "curriculum"}
    assert kinds == {
        ("obs",),
        ("action",),
        ("reward",),
        ("reward", "obs"),
        ("reward", "action"),
        ("obs", "action"),
        ("obs", "action", "reward"),
    }
    budgets = {r.kinds: r.budget for r in cn.runs if r.method == "curriculum"}
    assert budgets[("obs",)] == 3_000_000 and budgets[("obs", "action", "reward")] == 9_000_000
    assert cn.skip_after_failed_levels == 2
    steps = {
        k: v["step"] for r in cn.runs if r.curriculum for k, v in r.curriculum["kinds"].items()
    }
    assert steps == {"obs": 0.05, "action": 0.1, "reward": 1.0}
    assert counts == {"paper_cn": 443, "paper_ka": 593, "paper_pd": 683, "paper_cn_small": 30}
    methods = {m: sum(r.method == m for r in cn.runs) for m in {r.method for r in cn.runs}}
    assert methods == {
        "pretrain": 5,
        "baseline": 183,  # ladders on seeds 0-2: obs 0-1 by 0.05, action 0.1-2, reward 1-20
        "baseline_scratch": 5,
        "curriculum": 70,  # every kind under each success rule
        "randomisation": 180,
    }
    ladder_seeds = {r.seed for r in cn.runs if r.method in ("baseline", "randomisation")}
    assert ladder_seeds == {0, 1, 2}
    assert all(
        r.init_run == f"simple_spread_v3-pretrain-seed{r.seed}"
        for r in cn.runs
        if r.method not in ("pretrain", "baseline_scratch")
    )
    # budgets in agent-steps become patience in evaluations (eval_freq 50k)
    small = load_sweep(SWEEPS / "paper_cn_small.yml")
    curriculum = next(r for r in small.runs if r.method == "curriculum")
    block = build_run_config(curriculum).raw["curriculum"]
    assert (block["patience"], block["stage0_patience"]) == (4, 16)
    assert build_run_config(curriculum).raw["env_kwargs"]["N"] == 2
    assert main(["sweep", str(SMOKE), "-f", "/nonexistent/x", "--dry-run"]) == 0
    assert capsys.readouterr().out.count("todo ") == 6


#: A PPO that trains in seconds (nothing is learnt): the sweep tests' hyperparameters.


SHARED_START = tiny_sweep(
    "shared_start",
    {
        "baseline": {"levels": {"obs": [0.2]}},
        "baseline_scratch": {"levels": {"obs": [0.2]}},
        "randomisation": {"levels": {"obs": [0.3]}},
        "curriculum": tiny_curriculum(confirm_episodes=20),
    },
    eval_episodes=20,
    pretrain={"budget": 300},
)


def test_runs_of_a_seed_start_from_its_shared_noise_free_model(ray_address, tmp_path):
    sweep = parse_sweep(SHARED_START)
    by_id = {run.run_id: run for run in sweep.runs}
    pre = "simple_spread_v3-pretrain-seed0"
    assert by_id[pre].method == "pretrain" and by_id[pre].budget == 300
    starts = {run.run_id: run.init_run for run in sweep.runs}
    assert starts == {
        pre: None,
        "simple_spread_v3-baseline-obs0.2-seed0": pre,
        "simple_spread_v3-baseline_scratch-obs0.2-seed0": None,
        "simple_spread_v3-randomisation-obs0-0.3-seed0": pre,
        "simple_spread_v3-curriculum-obs-noskip-seed0": pre,
    }
    dr = by_id["simple_spread_v3-randomisation-obs0-0.3-seed0"]
    assert dr.levels == {"obs": [0.0, 0.3]} and dr.eval_levels == {"obs": [0.2]}
    config = build_run_config(dr)
    assert config.noise["obs"] == (0.0, 0.3)

    console = Quiet()
    summary = run_sweep(sweep, tmp_path, console=console)
    assert (summary.ok, summary.failed) == (5, 0)
    progress = [line for line in console.lines if line.startswith("[")]
    # the scratch baseline may run beside the shared model; nothing that starts from it may
    assert {p.split("] ")[1].split(":")[0] for p in progress[:2]} <= {
        pre,
        "simple_spread_v3-baseline_scratch-obs0.2-seed0",
    }
    frame = load_results(tmp_path).set_index("run_id")
    for run_id, init in starts.items():
        assert (frame.loc[run_id, "init_run"] or None) == init
    # the budget of a continuing run is its own, on top of nothing (a fresh schedule)
    assert frame.loc["simple_spread_v3-baseline-obs0.2-seed0", "timesteps"] >= 200
    dr_row = frame.loc["simple_spread_v3-randomisation-obs0-0.3-seed0"]
    assert [e["role"] for e in dr_row["evaluations"]] == ["randomised", "grid"]
    assert dr_row["evaluations"][1]["noise_obs"] == 0.2
    cl = frame.loc["simple_spread_v3-curriculum-obs-noskip-seed0"]
    assert cl["timesteps"] >= 200  # trained on to the budget once the curriculum was done
    assert set(cl["confirmed_at"]) <= {"obs"}
    # final evaluations are seeded apart from training: evaluate_run got 1_000_000 + seed
    args = yaml.safe_load((tmp_path / cl["run_dir"] / "eval" / "evaluation.json").read_text())
    assert args["seed"] == 1_000_000


def finished_rows(sweep, root, changed=()):
    """Rows with status ok for every run of ``sweep`` (no Ray needed to skip them); the runs
    in ``changed`` are recorded with another budget."""
    store = ResultsStore(root)
    for run in sweep.runs:
        row = {**base_row(run), "status": "ok"}
        if run.run_id in changed:
            row["spec"] = {**row["spec"], "budget": run.budget + 1}
        store.write_row(row)


def test_one_driver_per_folder_and_the_lock_dies_with_its_process(tmp_path, capsys):
    sweep = load_sweep(SMOKE)
    finished_rows(sweep, tmp_path)
    with lock_held_elsewhere(tmp_path / ".sweep.lock"):
        assert main(["sweep", str(SMOKE), "-f", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert f"another sweep is running on {str(tmp_path)!r}" in err
        assert len(err.strip().splitlines()) == 1
        assert not (tmp_path / "sweep.yml").exists()  # refused before touching the folder
    assert main(["sweep", str(SMOKE), "-f", str(tmp_path)]) == 0  # every run finished: no Ray
    assert (tmp_path / "sweep.yml").read_text() == SMOKE.read_text()


def test_finished_runs_with_other_settings_are_kept_with_a_warning(tmp_path):
    sweep = load_sweep(SMOKE)
    changed = sweep.runs[2].run_id
    finished_rows(sweep, tmp_path, changed=[changed])
    before = ResultsStore(tmp_path).read_row(changed)
    console = Quiet()
    summary = run_sweep(sweep, tmp_path, console=console)
    assert (summary.skipped, summary.ok, summary.failed) == (6, 0, 0)
    warnings = [line for line in console.lines if line.startswith("warning:")]
    assert warnings == [
        f"warning: 1 finished run(s) were made with other settings (e.g. {changed}); they are "
        "kept. Delete rows/<run_id>.json to redo one."
    ]
    assert ResultsStore(tmp_path).read_row(changed) == before  # kept as it was
    # the same settings: no warning
    finished_rows(sweep, tmp_path)
    console = Quiet()
    run_sweep(sweep, tmp_path, console=console)
    assert not [line for line in console.lines if line.startswith("warning:")]


RAMP_SWEEP = tiny_sweep(
    "ramp",
    {
        "curriculum": {
            "algorithm": "ramp",
            "kinds": ["obs"],
            "targets": {"obs": 0.2},
            "ramp_steps": 256,
            "eval_freq": 64,
            "n_eval_episodes": 10,
            "eval_levels": {"obs": [0.0, 0.2]},
        }
    },
    budget=400,
    grid_episodes=10,
)


def test_the_linear_ramp_runs_from_a_sweep_file(ray_address, tmp_path):
    """`methods.curriculum.algorithm: ramp` makes ramp runs (labelled so in the report) that
    really train with the ramp; without a target the file is refused before anything runs."""
    sweep = parse_sweep(RAMP_SWEEP)
    (run,) = sweep.runs
    assert run.run_id == "simple_spread_v3-curriculum-ramp-obs-seed0"
    config = build_run_config(run)
    assert config.curriculum["algorithm"] == "ramp"
    assert config.curriculum["kinds"]["obs"]["target"] == 0.2
    summary = run_sweep(sweep, tmp_path, console=Quiet())
    assert (summary.ok, summary.failed) == (1, 0)
    (row,) = load_results(tmp_path).to_dict("records")
    from sb3_robust_cl.report.statistics import method_label

    assert method_label(row) == "linear ramp"
    state = tmp_path / "runs" / run.run_id / "ppo" / "simple_spread_v3_1" / "curriculum"
    assert '"algorithm": "ramp"' in (state / "curriculum_state.json").read_text()
    bad = {**RAMP_SWEEP, "methods": {"curriculum": {**RAMP_SWEEP["methods"]["curriculum"]}}}
    del bad["methods"]["curriculum"]["targets"]
    with pytest.raises(ValueError, match="targets.obs"):
        parse_sweep(bad)


def test_a_curriculum_can_decide_by_another_success_rule_as_a_run_of_its_own(ray_address, tmp_path):
    """`methods.curriculum.success_rule: [any, held]` makes one curriculum run per rule: the
    sweep's own (any here) keeps its plain id, the other gets the rule in its id and its
    env_kwargs, trains and evaluates by it, and the report shows it as a method of its own;
    a rule that does not exist is refused with the choices."""
    data = tiny_sweep("rules", {"curriculum": tiny_curriculum(success_rule=["any", "held"])})
    sweep = parse_sweep(data)
    ids = [run.run_id for run in sweep.runs]
    assert ids == [
        "simple_spread_v3-curriculum-obs-noskip-seed0",
        "simple_spread_v3-curriculum-obs-noskip-held-seed0",
    ]
    own, held = sweep.runs
    assert own.env_kwargs["success_rule"] == "any" and held.env_kwargs["success_rule"] == "held"
    assert build_run_config(held).env_kwargs["success_rule"] == "held"
    summary = run_sweep(sweep, tmp_path, console=Quiet())
    assert (summary.ok, summary.failed) == (2, 0)
    rows = {r["run_id"]: r for r in load_results(tmp_path).to_dict("records")}
    assert rows[own.run_id]["success_rule"] == "any"
    assert rows[held.run_id]["success_rule"] == "held"
    from sb3_robust_cl.report.statistics import method_label

    assert method_label(rows[own.run_id]) == "curriculum"
    assert method_label(rows[held.run_id]) == "curriculum (held rule)"
    bad = tiny_sweep("rules", {"curriculum": tiny_curriculum(success_rule=["any", "sometimes"])})
    with pytest.raises(
        ValueError, match=r"success_rule` must be one of \['held', 'any', 'final'\]"
    ):
        parse_sweep(bad)
