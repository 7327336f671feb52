"""A finished run's evaluation grid widened by its sweep file: the new cells are evaluated with
the run's own final model, exactly as a first pass would, and nothing is retrained."""

import copy
import json
from pathlib import Path

import pytest
from conftest import Quiet, tiny_curriculum, tiny_sweep

from sb3_robust_cl.config.sweep_file import parse_sweep
from sb3_robust_cl.run.evaluation import evaluate_run
from sb3_robust_cl.run.grid_extension import missing_cells
from sb3_robust_cl.run.results import ResultsStore
from sb3_robust_cl.run.sweep_driver import run_sweep
from sb3_robust_cl.run.sweep_run import FINAL_EVAL_SEED, execute_run


def grid_sweep(obs_levels, **curriculum):
    return parse_sweep(
        tiny_sweep(
            "grid",
            {"curriculum": tiny_curriculum(eval_levels={"obs": obs_levels}, **curriculum)},
            budget=128,
            grid_episodes=6,
            eval_episodes=6,
        )
    )


def grid_cells(row):
    return [e["noise_obs"] for e in row["evaluations"] if e["role"] == "grid"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One curriculum run evaluated on obs 0 and 0.1, executed in this process."""
    root = tmp_path_factory.mktemp("grid")
    (run,) = grid_sweep([0.0, 0.1]).runs
    row = execute_run(run, root)
    assert row["status"] == "ok", row["error"]
    return root, run.run_id


def copy_of(finished, tmp_path):
    import shutil

    root, run_id = finished
    shutil.copytree(root, tmp_path / "sweep")
    return tmp_path / "sweep", run_id


def test_a_wider_grid_evaluates_only_the_new_cells_without_retraining(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    before = store.read_row(run_id)
    model = root / before["model"]
    model_bytes = model.read_bytes()
    assert grid_cells(before) == [0.0, 0.1]

    wider = grid_sweep([0.0, 0.1, 0.2, 0.3])
    (run,) = wider.runs
    assert missing_cells(run, before) == [{"obs": 0.2}, {"obs": 0.3}]
    console = Quiet()
    summary = run_sweep(wider, root, console=console)  # nothing to train: no Ray
    assert (summary.ok, summary.failed, summary.skipped, summary.extended) == (0, 0, 1, 1)
    assert f"extended {run_id}: 2 more cell(s)" in "\n".join(console.lines)
    assert not [line for line in console.lines if line.startswith("warning:")]

    after = store.read_row(run_id)
    assert model.read_bytes() == model_bytes  # not retrained
    assert after["timesteps"] == before["timesteps"]
    assert after["wall_seconds"] == before["wall_seconds"]
    assert after["evaluations"][: len(before["evaluations"])] == before["evaluations"]
    assert grid_cells(after) == [0.0, 0.1, 0.2, 0.3]
    assert after["spec"] == run.to_dict()
    (added,) = after["evaluations_added"]
    assert added["cells"] == 2 and "stable-baselines3" in added["versions"]
    # the run folder's grid file holds the whole grid, the earlier cells first
    grid = json.loads((root / after["run_dir"] / "eval_grid" / "evaluation.json").read_text())
    assert [r["noise_obs"] for r in grid["rows"]] == [0.0, 0.1, 0.2, 0.3]
    csv_lines = (root / after["run_dir"] / "eval_grid" / "evaluation.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + 4

    # an added cell is what a first pass gives: the same episodes, seeded for the cell alone
    fresh = evaluate_run(
        model,
        {"obs": [0.3]},
        n_episodes=6,
        seed=FINAL_EVAL_SEED + run.seed,
        n_envs=6,
        output=tmp_path / "fresh",
        print_table=False,
    )
    new = [e for e in after["evaluations"] if e["role"] == "grid"][-1]
    for key in ("success_mean", "success_any_mean", "success_held_mean", "return_mean"):
        assert new[key] == fresh[0][key]
    assert new["episodes"] == 6

    # the same sweep again: nothing left to add, nothing to warn about
    console = Quiet()
    summary = run_sweep(wider, root, console=console)
    assert summary.extended == 0
    assert store.read_row(run_id) == after


def test_an_interrupted_extension_is_redone_without_duplicate_cells(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    before = store.read_row(run_id)
    wider = grid_sweep([0.0, 0.1, 0.2])
    run_sweep(wider, root, console=Quiet())
    store.write_row(before)  # as if stopped after the grid files, before the row (rows last)
    summary = run_sweep(wider, root, console=Quiet())
    assert summary.extended == 1
    after = store.read_row(run_id)
    assert grid_cells(after) == [0.0, 0.1, 0.2]
    grid = json.loads((root / after["run_dir"] / "eval_grid" / "evaluation.json").read_text())
    assert [r["noise_obs"] for r in grid["rows"]] == [0.0, 0.1, 0.2]


def test_a_narrower_or_otherwise_changed_run_is_kept_with_the_warning(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    before = store.read_row(run_id)
    for changed in (grid_sweep([0.0]), grid_sweep([0.0, 0.1, 0.2], n_eval_episodes=11)):
        (run,) = changed.runs
        assert missing_cells(run, before) == []
        console = Quiet()
        summary = run_sweep(changed, root, console=console)
        assert summary.extended == 0
        assert [line for line in console.lines if line.startswith("warning:")]
        assert store.read_row(run_id) == before


def test_missing_cells_of_a_pair_grid_in_grid_order():
    sweep = parse_sweep(
        tiny_sweep(
            "pair",
            {
                "curriculum": tiny_curriculum(
                    kinds=[["obs", "action"]],
                    steps={"obs": 0.1, "action": 0.5},
                    limits={"obs": 0.1, "action": 0.5},
                    eval_levels={"obs": [0.0, 0.1], "action": [0.0, 0.5, 1.0]},
                )
            },
        )
    )
    (run,) = sweep.runs
    narrow = copy.deepcopy(run.to_dict())
    narrow["eval_levels"] = {"obs": [0.0], "action": [0.0, 0.5]}
    row = {
        "status": "ok",
        "spec": narrow,
        "evaluations": [
            {"role": "mastered", "noise_obs": 0.1, "noise_action": 1.0},  # not the grid's
            {"role": "grid", "noise_obs": 0.0, "noise_action": 0.0},
            {"role": "grid", "noise_obs": 0.0, "noise_action": 0.5},
        ],
    }
    assert missing_cells(run, row) == [
        {"obs": 0.0, "action": 1.0},
        {"obs": 0.1, "action": 0.0},
        {"obs": 0.1, "action": 0.5},
        {"obs": 0.1, "action": 1.0},
    ]
    assert missing_cells(run, {**row, "status": "failed"}) == []
    # the grid the run was made with: nothing to add, whatever its row holds
    assert missing_cells(run, {**row, "spec": run.to_dict()}) == []
    assert missing_cells(run, {**row, "spec": {**narrow, "seed": 1}}) == []
    # one kind fewer is another grid (another episode count per cell), not a wider one
    assert missing_cells(run, {**row, "spec": {**narrow, "eval_levels": {"obs": [0.0]}}}) == []


def test_a_model_outside_its_run_folder_is_refused(finished, tmp_path):
    from sb3_robust_cl.run.grid_extension import extend_grid
    from sb3_robust_cl.run.storage import Storage

    root, run_id = copy_of(finished, tmp_path)
    row = ResultsStore(root).read_row(run_id)
    (run,) = grid_sweep([0.0, 0.1, 0.2]).runs
    row["model"] = str(Path("runs") / "elsewhere.zip")
    with pytest.raises(ValueError, match="is not in its own run folder"):
        extend_grid(run, row, Storage(root))
    # nor a folder of another run: its grid files would be overwritten
    row["run_dir"], row["model"] = "runs/other/ppo", "runs/other/ppo/model.zip"
    with pytest.raises(ValueError, match="is not in its own run folder"):
        extend_grid(run, row, Storage(root))


def test_dry_run_says_how_many_cells_a_finished_run_would_get(finished, tmp_path, capsys):
    import yaml

    from sb3_robust_cl.cli import main

    root, run_id = copy_of(finished, tmp_path)
    mapping = tiny_sweep(
        "grid",
        {"curriculum": tiny_curriculum(eval_levels={"obs": [0.0, 0.1, 0.2]})},
        budget=128,
        grid_episodes=6,
        eval_episodes=6,
    )
    path = tmp_path / "wider.yml"
    path.write_text(yaml.safe_dump(mapping))
    before = ResultsStore(root).read_row(run_id)
    assert main(["sweep", str(path), "-f", str(root), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"finished {run_id}  (128 agent-steps; 1 grid cell(s) to evaluate)" in out
    assert ResultsStore(root).read_row(run_id) == before  # a dry run evaluates nothing


def assert_kept_with_one_warning(root, run_id, reason):
    """A sweep with a wider grid extends nothing in ``root``, warns once giving ``reason``
    and leaves the run's row as it was."""
    store = ResultsStore(root)
    before = store.read_row(run_id)
    console = Quiet()
    summary = run_sweep(grid_sweep([0.0, 0.1, 0.2]), root, console=console)
    assert summary.extended == 0
    warnings = [line for line in console.lines if line.startswith("warning:")]
    assert len(warnings) == 1 and reason in warnings[0]
    assert store.read_row(run_id) == before


def test_a_finished_run_without_its_model_keeps_its_grid_with_a_warning(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    before = store.read_row(run_id)
    (root / before["model"]).unlink()  # a copy of a sweep folder without model zips
    assert_kept_with_one_warning(root, run_id, "is not in the sweep folder")


def test_a_missing_grid_file_is_rebuilt_from_the_row_and_names_the_sweeps_model(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    before = store.read_row(run_id)
    grid_dir = root / before["run_dir"] / "eval_grid"
    for name in ("evaluation.json", "evaluation.csv"):
        (grid_dir / name).unlink()  # a copy of a sweep folder without its grid files
    assert run_sweep(grid_sweep([0.0, 0.1, 0.2]), root, console=Quiet()).extended == 1
    grid = json.loads((grid_dir / "evaluation.json").read_text())
    assert [r["noise_obs"] for r in grid["rows"]] == [0.0, 0.1, 0.2]
    assert grid["model"] == before["model"]  # not the scratch copy it was evaluated from
    assert not list((root / ".incoming").glob("*"))  # the scratch copy is gone


def test_a_row_without_its_folder_is_kept_and_the_others_are_extended(finished, tmp_path):
    root, run_id = copy_of(finished, tmp_path)
    store = ResultsStore(root)
    broken = {**store.read_row(run_id)}
    broken.pop("run_dir")
    store.write_row(broken)
    assert_kept_with_one_warning(root, run_id, "names no run folder or model")
