"""One model-selection rule for every method, both success rules from one evaluation pass, and
level ladders in sweep files: real tiny runs in this process (no Ray), rows, and the report."""

import json
import math

import numpy as np
import pytest
import torch
import yaml
from conftest import TINY_PPO, tiny_curriculum, tiny_sweep

from sb3_cl_callbacks import STATE_FILE
from sb3_cl_callbacks.persist import load_weights
from sb3_robust_cl.config.sweep_file import MAX_RUNGS, ladder, parse_sweep
from sb3_robust_cl.report.writer import write_report
from sb3_robust_cl.run.episodes import evaluate_games
from sb3_robust_cl.run.results import ResultsStore, check_row, load_results
from sb3_robust_cl.run.sweep_run import CONFIRMED_ROLE, execute_run

#: a curriculum that masters obs 0 and 0.1 at once (threshold 0.02 under the any-step rule:
#: untrained policies pass it) and then trains on for most of its budget; a constant learning
#: rate, so the update after its last confirmation (the run's last step) moves the weights
SELECTION = tiny_sweep(
    "selection",
    {"baseline": {"levels": {"obs": [0.1]}}, "curriculum": tiny_curriculum(n_eval_episodes=40)},
    budget=640,
    eval_episodes=40,
    hyperparams={**TINY_PPO, "learning_rate": 1e-3},
)


@pytest.fixture(scope="module")
def selection_rows(tmp_path_factory):
    root = tmp_path_factory.mktemp("selection")
    rows = {}
    for run in parse_sweep(SELECTION).runs:
        row = execute_run(run, root)
        assert row["status"] == "ok", row["error"]
        rows[run.method] = row
    ResultsStore(root).rebuild_csv()
    return root, rows


def test_every_method_returns_its_final_model_and_a_curriculum_also_evaluates_its_confirmed_one(
    selection_rows,
):
    root, rows = selection_rows
    for method, row in rows.items():
        assert row["selection"] == "final" and row["success_rule"] == "any", method
        run_dir = root / row["run_dir"]
        assert row["model"] == str((run_dir / "simple_spread_v3.zip").relative_to(root))
        assert CONFIRMED_ROLE not in {e["role"] for e in row["evaluations"]} or (
            method == "curriculum"
        )
        assert check_row(json.loads(json.dumps(row)), root, root / "x.json") is not None
    curriculum = rows["curriculum"]
    run_dir = root / curriculum["run_dir"]
    config = yaml.safe_load((run_dir / "simple_spread_v3" / "config.yml").read_text())
    assert config["curriculum"]["restore_at_end"] is False  # so training ends as trained
    state = json.loads((run_dir / "curriculum" / STATE_FILE).read_text())
    assert curriculum["mastered"] == {"obs": 0.1}, curriculum["mastered"]
    confirmed = state["last_model_path"]
    # the returned model is the final one, not the checkpoint that last held obs 0.1
    final = load_weights(root / curriculum["model"])["policy"]
    kept = load_weights(confirmed)["policy"]
    assert not all(torch.equal(final[k], kept[k]) for k in kept)
    roles = [e["role"] for e in curriculum["evaluations"]]
    assert roles == ["mastered", CONFIRMED_ROLE, "grid"], roles
    point, other = curriculum["evaluations"][:2]
    assert {k: v for k, v in point.items() if k.startswith("noise_")} == {
        k: v for k, v in other.items() if k.startswith("noise_")
    }
    assert point["noise_obs"] == 0.1 and point["episodes"] == other["episodes"] == 40
    assert curriculum["success_mean"] == point["success_mean"]  # the row is the returned model's


def test_each_final_evaluation_records_both_rules_from_the_same_episodes(selection_rows):
    _, rows = selection_rows
    for row in rows.values():
        for e in row["evaluations"]:
            # the run's own rule is `any`: its success is the any-step rule's, exactly
            assert e["success_mean"] == e["success_any_mean"], e
            assert e["success_std"] == e["success_any_std"]
            # held implies met at some step: never more held successes than any-step ones
            assert e["success_held_mean"] <= e["success_any_mean"]
            p = e["success_held_mean"]
            assert e["success_held_std"] == pytest.approx(math.sqrt(p * (1 - p)))


@pytest.mark.parametrize("rule", ["held", "any"])
def test_evaluate_games_reads_every_rule_from_each_episode(spread, rule):
    """Per episode: the run's verdict is its rule's; held episodes are a subset of any-step
    ones; a scripted solver makes both rules succeed often, so the check has teeth."""
    from sb3_robust_cl.envs.games.scripted import spread_assignment_actions

    venv = spread(4, seed=3, N=2, max_cycles=25, success_rule=rule)

    class Solver:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return spread_assignment_actions(venv), None

    stats = evaluate_games(Solver(), venv, 12)
    venv.close()
    assert set(stats.by_rule) == {"any", "held"}
    assert np.array_equal(stats.success, stats.by_rule[rule])
    assert not (stats.by_rule["held"] & ~stats.by_rule["any"]).any()
    assert stats.by_rule["held"].mean() >= 0.5
    summary = stats.summary()
    assert summary["success_mean"] == summary[f"success_{rule}_mean"]
    assert summary["success_any_mean"] == stats.by_rule["any"].mean()


def test_evaluate_writes_both_rules_beside_the_runs_own(run_folder, capsys):
    import csv

    from sb3_robust_cl.cli import main

    assert main(["evaluate", str(run_folder), "--n-episodes", "6", "--noise", "obs=0,0.3"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # rich wraps at the console's width
    assert "columns success_any_mean, success_held_mean" in out
    with (run_folder / "evaluation.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    for row in rows:  # the tiny entry's rule is the default, held
        assert row["success_mean"] == row["success_held_mean"]
        assert float(row["success_held_mean"]) <= float(row["success_any_mean"])
    meta = json.loads((run_folder / "evaluation.json").read_text())
    assert meta["success_rule"] == "held" and "success_any_std" in meta["rows"][0]


def test_the_report_gives_both_rules_and_the_effect_of_selection(selection_rows, tmp_path):
    root, rows = selection_rows
    text = write_report(root, tmp_path / "out").read_text()
    assert "Model selection: every method returns its final model (the budget spent)." in text
    assert "also records the held rule" in text and "record only that rule" not in text
    table = text.split("### observation mu")[1].split("\n### ")[0]
    lines = {line.split("|")[1].strip(): line for line in table.splitlines() if "|" in line}
    assert "highest mastered per seed, held rule" in lines
    assert "highest mastered per seed, any-step (the paper's) rule" in lines
    assert "Under the any-step (the paper's) rule: baseline" in table
    # the highest-mastered table: one line per method and rule
    top = text.split("### Highest mastered level")[1].split("\n### ")[0]
    assert "| noise | method | success rule | level |" in top
    assert top.count("| observation mu | curriculum | any-step (the paper's) |") == 1
    assert top.count("| observation mu | curriculum | held |") == 1
    # selection: the final and the confirmed model at the mastered level, and the difference
    section = text.split("### Model selection: the final model against the last confirmed one")[1]
    row = next(line for line in section.splitlines() if line.startswith("| observation mu"))
    cells = [c.strip() for c in row.split("|")[1:-1]]
    point, other = rows["curriculum"]["evaluations"][:2]
    p, q = point["success_mean"], other["success_mean"]
    assert cells[:4] == ["observation mu", "curriculum", "final", "1"]
    assert cells[4] == f"{p:.2f} +- {math.sqrt(p * (1 - p)):.2f}"
    assert cells[5] == f"{q:.2f} +- {math.sqrt(q * (1 - q)):.2f}"
    assert cells[6] == f"{q - p:+.3f}"
    assert cells[7] == f"{int(p > 0.02)} / {int(q > 0.02)} of 1"
    # and summed over the table: what the selection rule does to the masteries that hold
    total = f"{int(p > 0.02)} / {int(q > 0.02)} of 1"
    assert f"at their mastered levels: {total} (final / last confirmed)" in section


def _old_row(run_id, method, p, role):
    """A row as sweeps wrote them before selection and both rules were recorded."""
    return {
        "run_id": run_id,
        "game": "simple_spread_v3",
        "method": method,
        "kinds": "obs",
        "levels": {"obs": 0.1} if method == "baseline" else None,
        "mastered": {"obs": 0.1} if method == "curriculum" else None,
        "skip_ahead": False if method == "curriculum" else None,
        "seed": 0,
        "budget": 1000,
        "timesteps": 1000,
        "wall_seconds": 1.0,
        "threshold": 0.9,
        "success_mean": p,
        "success_std": math.sqrt(p * (1 - p)),
        "return_mean": 0.0,
        "converged": p > 0.9,
        "evaluations": [{"role": role, "noise_obs": 0.1, "success_mean": p, "episodes": 100}],
        "status": "ok",
        "error": "",
        "run_dir": "",
        "tensorboard_dir": "",
        "spec": {"env_kwargs": {}},
    }


def test_old_rows_load_and_report_their_one_rule_and_the_old_selection(tmp_path):
    store = ResultsStore(tmp_path)
    store.write_row(_old_row("b", "baseline", 0.95, "fixed"))
    store.write_row(_old_row("c", "curriculum", 0.93, "mastered"))
    store.rebuild_csv()
    frame = load_results(tmp_path)
    assert len(frame) == 2
    text = write_report(tmp_path, tmp_path / "out").read_text()
    assert "Success rule: each run's own (`held`); these rows record only that rule" in text
    assert (
        "Model selection (rows from before the `selection` setting): a curriculum returned its "
        "last confirmed model, every other method its final one." in text
    )
    assert "per seed, held rule" not in text and "| noise | method | success rule |" not in text
    assert "### Model selection: the final model" not in text


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"selection": "best"}, "`selection` must be one of final, got 'best'"),
        ({"selection": "confirmed"}, "`selection: confirmed` is not available yet"),
        (
            {"evaluations": [{"role": "fixed", "success_mean": 0.5, "success_any_mean": 1.5}]},
            "`evaluations[0].success_any_mean` 1.5 must be in [0, 1]",
        ),
        ({"success_rule": 3}, "`success_rule` 3 must be str"),
    ],
)
def test_bad_selection_and_rule_fields_are_refused(tmp_path, change, message):
    row = {**_old_row("b", "baseline", 0.95, "fixed"), **change}
    if "evaluations" in change or "success_rule" in change:
        with pytest.raises(ValueError, match=__import__("re").escape(message)):
            check_row(row, tmp_path, tmp_path / "b.json")
    else:
        with pytest.raises(ValueError, match=__import__("re").escape(message)):
            parse_sweep({**SELECTION, **change})


def test_a_row_with_an_unknown_selection_is_refused(tmp_path):
    row = {**_old_row("b", "baseline", 0.95, "fixed"), "selection": "lucky"}
    with pytest.raises(ValueError, match="`selection` 'lucky' must be one of"):
        check_row(row, tmp_path, tmp_path / "b.json")


# --------------------------------------------------------------------------- ladders
@pytest.mark.parametrize(
    ("spec", "levels"),
    [
        (
            {"start": 0.0, "step": 0.05, "stop": 0.5},
            [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5],
        ),
        ({"step": 0.1, "stop": 0.3}, [0.0, 0.1, 0.2, 0.3]),
        ({"start": 0.7, "step": 0.1, "stop": 1.0}, [0.7, 0.8, 0.9, 1.0]),
        ({"start": 0, "step": 1, "stop": 4}, [0.0, 1.0, 2.0, 3.0, 4.0]),
        ({"start": 0.5, "step": 0.5, "stop": 0.5}, [0.5]),
    ],
)
def test_a_ladder_gives_exact_decimal_levels(spec, levels):
    assert ladder(spec) == levels  # exactly: 0.3, not 0.30000000000000004


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"step": 0, "stop": 1}, "`obs.step` must be > 0, got 0"),
        ({"step": -0.1, "stop": 1}, "`obs.step` must be > 0, got -0.1"),
        ({"start": 1.0, "step": 0.1, "stop": 0.5}, "`obs.stop` must be >= its start 1.0"),
        ({"step": 0.3, "stop": 1.0}, "is not on the ladder (start + k * step): it would end at"),
        ({"step": 0.001, "stop": 1.0}, f"has 1001 levels, more than {MAX_RUNGS}"),
        ({"stop": 1.0}, "the ladder `obs` has no `step`"),
        ({"step": 0.1}, "the ladder `obs` has no `stop`"),
        ({"step": 0.1, "stop": 1, "end": 2}, "unknown key 'end' in the ladder `obs`"),
        ({"step": "0.1", "stop": 1}, "`obs.step` must be a finite number, got '0.1'"),
        ({"step": True, "stop": 1}, "`obs.step` must be a finite number, got True"),
        ({"step": 0.1, "stop": float("inf")}, "`obs.stop` must be a finite number, got inf"),
    ],
)
def test_bad_ladders_are_refused_with_what_to_write(spec, message):
    with pytest.raises(ValueError, match=__import__("re").escape(message)):
        ladder(spec, "obs")


def test_ladders_stand_for_level_lists_in_baselines_randomisation_and_grids():
    sweep = parse_sweep(
        {
            **SELECTION,
            "methods": {
                "baseline": {"levels": {"obs": {"start": 0.0, "step": 0.05, "stop": 0.15}}},
                "randomisation": {"levels": {"action": {"start": 0.5, "step": 0.5, "stop": 1.0}}},
                "curriculum": {
                    **SELECTION["methods"]["curriculum"],
                    "eval_levels": {"obs": {"step": 0.1, "stop": 0.2}},
                },
            },
        }
    )
    ids = [run.run_id for run in sweep.runs]
    assert [i for i in ids if "-baseline-" in i] == [
        f"simple_spread_v3-baseline-obs{x}-seed0" for x in ("0", "0.05", "0.1", "0.15")
    ]
    assert [i for i in ids if "-randomisation-" in i] == [
        "simple_spread_v3-randomisation-action0-0.5-seed0",
        "simple_spread_v3-randomisation-action0-1-seed0",
    ]
    (curriculum,) = [run for run in sweep.runs if run.method == "curriculum"]
    assert curriculum.eval_levels == {"obs": [0.0, 0.1, 0.2]}
    # a ladder above a kind's highest level is refused by the one level check
    with pytest.raises(ValueError, match="methods.baseline.levels.obs"):
        parse_sweep(
            {**SELECTION, "methods": {"baseline": {"levels": {"obs": {"step": 5, "stop": 500}}}}}
        )
