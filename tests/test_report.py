"""`report`: the paper's tables and PNG plots from the smoke sweep's results."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from sb3_robust_cl.cli import main
from sb3_robust_cl.noise.levels import format_level
from sb3_robust_cl.report.statistics import bootstrap_ci, iqm, point_estimate, pooled
from sb3_robust_cl.report.writer import write_report
from sb3_robust_cl.run.results import ResultsStore, load_results

SMOKE = Path(__file__).resolve().parent.parent / "zoo_configs" / "sweeps" / "smoke.yml"
PNG = b"\x89PNG\r\n\x1a\n"


def _column(text, heading, column):
    """The table under ``### heading`` of a report: each row's first cell -> its
    ``column``-th cell after it (the header row left out)."""
    table = text.split(f"### {heading}")[1].split("###")[0]
    rows = [line.split("|") for line in table.splitlines() if line.startswith("| ")]
    return {row[1].strip(): row[column + 1].strip() for row in rows[1:]}


def test_report_has_the_papers_tables_and_png_plots(smoke_results, tmp_path):
    out = tmp_path / "report"
    path = write_report(smoke_results, out)
    text = path.read_text()
    assert text.startswith("# Sweep report: smoke")
    # Table 1 form per kind: levels as rows, one column per method
    assert "### observation mu" in text
    assert "| obs level | baseline | curriculum + SkipAhead |" in text
    assert "### reward epsilon" in text
    assert "| reward level | baseline | curriculum |" in text
    reward_table = text.split("### reward epsilon")[1].split("###")[0]
    # the one noise-free baseline run (obs0) is level 0 of the reward table too
    zero = [line for line in reward_table.splitlines() if line.startswith("| 0 |")]
    assert len(zero) == 1, reward_table
    # converged yes/no with the noise-free success it rests on, exactly
    frame = load_results(smoke_results).set_index("run_id")
    noise_free = frame.loc["simple_spread_v3-baseline-obs0-seed0"]
    p = noise_free["evaluations"][0]["success_mean"]
    verdict = "yes" if p > 0.02 else "no"
    assert (
        zero[0].split("|")[2].strip().strip("*")
        == f"{verdict}: {p:.2f} +- {math.sqrt(p * (1 - p)):.2f}"
    )
    # the obs table bolds exactly the baseline's highest level above the threshold
    cells = {k: v for k, v in _column(text, "observation mu", 1).items() if k.startswith("0")}
    success = {
        "0": p,
        "0.2": frame.loc["simple_spread_v3-baseline-obs0.2-seed0"]["evaluations"][0][
            "success_mean"
        ],
    }
    mastered = [level for level, q in success.items() if q > 0.02]
    for level, q in success.items():
        bold = bool(mastered) and level == max(mastered, key=float)
        expected = f"{q:.2f} +- {math.sqrt(q * (1 - q)):.2f}"
        assert cells[level] == (f"**{expected}**" if bold else expected), (level, cells)
    assert "Paper (MADDPG-family learner): baseline 0.5, lookahead CL 1.1." in text
    # two kinds, the (obs, action) grid, bar plot table with CIs over seeds
    assert "#### observation mu + action nu" in text
    assert "(obs, action) success grid" in text
    assert "| obs \\ action | 0 | 0.5 |" in text
    assert "95% CI over seeds" in text
    # what the pair's curriculum reached, by kind, in the figures a sentence can quote
    figures = json.loads((out / "figures.json").read_text())
    pair = frame[frame["kinds"] == "obs+action"].iloc[0]
    for kind in ("obs", "action"):
        level = (pair["mastered"] or {}).get(kind)
        key = f"simple_spread_v3/obs_action/curriculum_skipahead/reached/{kind}"
        assert figures[key] == ("none" if level is None else format_level(level))
    # a one-game report still names the game's own counts, as a several-game one does
    assert figures["simple_spread_v3/runs/ok"] == str(int((frame["status"] == "ok").sum()))
    if "masteries" in figures:
        assert figures["simple_spread_v3/masteries"] == figures["masteries"]
    images = [line.split("(")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")]
    expected = {
        "simple_spread_v3_highest_mastered.png",
        "simple_spread_v3_obs_success.png",
        "simple_spread_v3_grid_obs_action_curriculum_SkipAhead.png",
        "simple_spread_v3_curriculum_obs_curriculum_SkipAhead.png",
        "simple_spread_v3_curriculum_reward_curriculum.png",
        "simple_spread_v3_training_obs.png",
    }
    assert expected <= set(images)
    for name in images:
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 2000, name
    assert sorted(p.name for p in out.glob("*.png")) == sorted(images)


def test_report_cli_and_failed_runs(smoke_results, tmp_path, capsys):
    root = tmp_path / "sweep"
    shutil.copytree(smoke_results, root, ignore=shutil.ignore_patterns("runs"))
    store = ResultsStore(root)
    failed = dict(store.read_row("simple_spread_v3-baseline-obs0-seed0"))
    failed.update(run_id="x-failed", status="failed", error="RuntimeError: boom | bang")
    store.write_row(failed)
    store.rebuild_csv()
    assert len(load_results(root)) == 7
    # without run folders (moved results): tables still, no curriculum/TensorBoard plots
    assert main(["report", str(root), "-o", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed runs" in text and "x-failed" in text and r"boom \| bang" in text
    assert "Runs: 7 (6 ok, 1 failed)" in text
    assert main(["report", str(tmp_path / "missing"), "-o", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not found" in err


def test_a_curriculum_that_mastered_reward_0_counts_level_0(smoke_results, tmp_path):
    root = tmp_path / "sweep"
    shutil.copytree(smoke_results, root, ignore=shutil.ignore_patterns("runs"))
    store = ResultsStore(root)
    row = dict(store.read_row("simple_spread_v3-curriculum-reward-seed0"))
    row["mastered"] = {"reward": 0.0}  # mastered the noise-free stage, saturated at reward 1
    store.write_row(row)
    store.rebuild_csv()
    text = write_report(root, tmp_path / "out").read_text()
    cells = _column(text, "reward epsilon", 2)
    assert cells["0"] == "**yes**" and cells["5"] == "no", cells
    assert cells["highest mastered per seed"] == "0"


def test_bootstrap_and_aggregates_are_seeded_and_exact():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # middle 50%: 2, 3, 4, 5
    assert point_estimate([1.0, 2.0, 6.0]) == pytest.approx(3.0)  # mean below 4 seeds
    assert point_estimate([1.0, 2.0, 3.0, 100.0]) == pytest.approx(2.5)  # IQM from 4 seeds
    values = [0.5, 0.6, 0.9, 1.1, 0.7]
    low, high = bootstrap_ci(values)
    assert (low, high) == bootstrap_ci(values)  # seeded Generator
    # a reference percentile bootstrap written out here: resample, IQM each, 2.5/97.5%
    resamples = np.random.default_rng(0).choice(values, size=(2000, 5), replace=True)
    middle = np.sort(resamples, axis=1)[:, 1:4]  # 5 values: IQM drops one at each end
    reference = np.quantile(middle.mean(axis=1), [0.025, 0.975])
    assert (low, high) == pytest.approx(tuple(reference), abs=1e-12)
    assert low < point_estimate(values) < high and low > min(values) and high < max(values)
    # and agrees with scipy's percentile bootstrap of the mean on a larger sample
    from scipy import stats

    sample = np.random.default_rng(1).normal(0.6, 0.2, 40)
    ours = bootstrap_ci(sample, np.mean, n_boot=20000)
    theirs = stats.bootstrap(
        (sample,), np.mean, n_resamples=20000, method="percentile", random_state=2
    ).confidence_interval
    assert ours == pytest.approx((theirs.low, theirs.high), abs=0.01)
    assert bootstrap_ci([0.4]) == (0.4, 0.4)
    assert all(math.isnan(v) for v in bootstrap_ci([]))
    p, sd, n = pooled(
        [{"success_mean": 1.0, "episodes": 30}, {"success_mean": 0.5, "episodes": 10}]
    )
    assert (p, n) == (pytest.approx(0.875), 40) and sd == pytest.approx(np.sqrt(0.875 * 0.125))


def _row(
    run_id,
    method,
    seed,
    *,
    levels=None,
    mastered=None,
    evals=(),
    converged=None,
    game="simple_spread_v3",
):
    evaluations = [
        {
            "role": role,
            "noise_obs": obs,
            "noise_action": 0.0,
            "success_mean": p,
            "success_std": 0.0,
            "return_mean": 0.0,
            "episodes": 1000,
        }
        for role, obs, p in evals
    ]
    main_p = evaluations[0]["success_mean"]
    return {
        "run_id": run_id,
        "game": game,
        "method": method,
        "kinds": "obs",
        "levels": levels,
        "mastered": mastered,
        "skip_ahead": method == "curriculum",
        "seed": seed,
        "budget": 1000,
        "timesteps": 1000,
        "wall_seconds": 1.0,
        "threshold": 0.9,
        "success_mean": main_p,
        "success_std": 0.0,
        "return_mean": 0.0,
        "converged": main_p > 0.9 if converged is None else converged,
        "evaluations": evaluations,
        "status": "ok",
        "error": "",
        "run_dir": "",
        "tensorboard_dir": "",
        "spec": {},
    }


def test_cells_count_the_seeds_they_hold_and_bold_what_the_final_evaluation_masters(tmp_path):
    store = ResultsStore(tmp_path)
    rows = [
        _row("b0-s0", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.96)]),
        _row("b0-s1", "baseline", 1, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.94)]),
        _row("b2-s0", "baseline", 0, levels={"obs": 0.2}, evals=[("fixed", 0.2, 0.92)]),
        _row("b4-s0", "baseline", 0, levels={"obs": 0.4}, evals=[("fixed", 0.4, 0.90)]),
        # declared 0.4 and 0.2; the final evaluation holds 0.4 for seed 0 only
        _row(
            "c-s0",
            "curriculum",
            0,
            mastered={"obs": 0.4},
            evals=[("mastered", 0.4, 0.93), ("grid", 0.0, 0.97), ("grid", 0.2, 0.95)],
        ),
        _row(
            "c-s1",
            "curriculum",
            1,
            mastered={"obs": 0.2},
            evals=[("mastered", 0.2, 0.85), ("grid", 0.0, 0.99), ("grid", 0.2, 0.85)],
        ),
    ]
    rows.append(_row("pre-s0", "pretrain", 0, levels={}, evals=[("fixed", 0.0, 0.958)]))
    for row in rows:
        store.write_row(row)
    store.rebuild_csv()
    text = write_report(tmp_path, tmp_path / "out").read_text()
    assert "Runs: 7 (7 ok, 0 failed)" in text  # the shared model is a run, not a table cell
    assert (
        "one shared\nnoise-free model" in text.replace("shared noise-free", "shared\nnoise-free")
        or "noise-free model trained for that seed; its final success: seed 0 0.958" in text
    )
    table = text.split("### observation mu")[1].split("###")[0]
    cells = {
        line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:4]]
        for line in table.splitlines()
        if line.startswith("| ") and not line.startswith("| obs level")
    }
    # level 0: two seeds each; 0.2: one baseline seed (no n), two curriculum seeds pooled
    assert cells["0"] == ["0.95 +- 0.22 (n=2)", "0.98 +- 0.14 (n=2)"]
    assert cells["0.2"] == ["**0.92 +- 0.27**", "0.90 +- 0.30 (n=2)"]
    # 0.90 is not above the threshold: not mastered, not bold; the curriculum's 0.4 is one
    # seed's 0.93 (its grid has no 0.4, so its own-level evaluation fills the cell)
    assert cells["0.4"] == ["0.90 +- 0.30", "**0.93 +- 0.26**"]
    # the curriculum's grid ends at 0.4; seed 1's baseline ladder was never tried above 0
    assert cells["highest mastered per seed"] == ["0.2, >= 0", ">= 0.4, 0"]
    assert cells["declared by the curriculum per seed"] == ["", "0.4, 0.2"]
    assert "Declared masteries that hold in the final evaluation: 1 of 2 (50%)." in text
    # beside the paper: the mean of each seed's highest level (0 for none), its interval, and
    # how many seeds sit at their highest level (a lower bound there)
    beside = text.split("## Beside the paper")[1]
    assert (
        "| Cooperative Navigation | observation mu | 0.5 / 1.1 | own (`held`) | baseline 0.1 "
        "[0, 0.2] (>= on 1 of 2 seeds); curriculum + SkipAhead 0.2 [0, 0.4] (>= on 1 of 2 seeds) |"
    ) in beside
    # seed by seed against the baseline (the same shared model): seed 0's curriculum 0.4 (a
    # lower bound: its grid ends there) against the baseline's 0.2, seed 1 0 against 0 (the
    # baseline's a lower bound: that seed's ladder stops there)
    against = text.split("## The curriculum against the baseline, seed by seed")[1]
    against = against.split("## ")[0]
    assert (
        "| Cooperative Navigation | observation mu | own | curriculum + SkipAhead | baseline | "
        ">= +0.2, <= 0 | ? +0.1 [+0, +0.2] | 1 / 1 / 0 of 2 |"  # bounds both ways: a "?" mean
    ) in against
    assert "domain randomisation |" not in against  # none ran


def test_at_the_declared_level_one_model_meets_one_where_the_best_of_a_ladder_would_win(
    tmp_path,
):
    """A reward ladder whose success does not fall with the level: the baseline's highest
    mastered level is its luckiest run (seed 1: 4, the top of its ladder), so the seed-by-seed
    table of highest levels puts it ahead on seeds 0 and 1. Seed 2's ladder is still at 3,
    where it holds: a lower bound on that seed although the method's ladder reaches 4.
    At the level the curriculum declared, its final model meets the one baseline run trained
    there: seed 0 at 3 (0.88 against 0.93), seed 1 at 2 (0.95 against 0.91); seed 2 declared
    a level no baseline trained at, seed 3 declared nothing: both are left out, and say why."""
    store = ResultsStore(tmp_path)
    ladder = {0: (0.95, 0.85, 0.93, 0.80), 1: (0.92, 0.91, 0.86, 0.94), 2: (0.97, 0.95, 0.95)}
    for seed, successes in ladder.items():
        for level, p in enumerate(successes, start=1):
            row = _row(
                f"b{level}-s{seed}",
                "baseline",
                seed,
                levels={"reward": float(level)},
                evals=[("fixed", 0.0, p)],
            )
            row["kinds"] = "reward"
            store.write_row(row)
    for seed, declared, p in ((0, 3.0, 0.88), (1, 2.0, 0.95), (2, 7.0, 0.99), (3, None, 0.5)):
        row = _row(
            f"c-s{seed}",
            "curriculum",
            seed,
            mastered={"reward": declared},
            evals=[("mastered", 0.0, p)],
        )
        row["kinds"], row["skip_ahead"] = "reward", False
        store.write_row(row)
    store.rebuild_csv()
    text = write_report(tmp_path, tmp_path / "out").read_text()
    against = text.split("## The curriculum against the baseline, seed by seed")[1]
    assert "| curriculum | baseline | -3, <= -2, ? +4 | ? -0.333 [" in against.split("## ")[0]
    section = text.split("## At the level the curriculum declared, seed by seed")[1]
    section = section.split("## ")[0]
    assert (
        "| Cooperative Navigation | reward epsilon | own | curriculum | baseline | 0, 1 | 3, 2 | "
        "0.880 / 0.930, 0.950 / 0.910 | -0.050, +0.040 | -0.005 [-0.050, +0.040] | 1 / 0 / 1 of 2 "
        "| 2 (no run at 7), 3 (declared none) |"
    ) in section
    figures = (tmp_path / "out" / "figures.json").read_text()
    assert '"simple_spread_v3/reward/curriculum/at_declared/baseline/difference": "-0.005"' in (
        figures
    )


def test_at_the_declared_level_reads_the_grid_and_the_randomisation_run_topping_out_there(
    tmp_path,
):
    """Observation noise acts at evaluation: the curriculum's number is its grid cell at the
    declared level, not its evaluation elsewhere; domain randomisation's is its run whose
    range tops out at that level (not the wider one), evaluated there. A level a curriculum
    reached by adding steps (0.1 + 0.05) is the ladder's 0.15."""
    store = ResultsStore(tmp_path)
    rows = [
        _row("b15-s1", "baseline", 1, levels={"obs": 0.15}, evals=[("fixed", 0.15, 0.95)]),
        _row(
            "c-s1",
            "curriculum",
            1,
            mastered={"obs": 0.1 + 0.05},
            evals=[("mastered", 0.1 + 0.05, 0.92)],
        ),
        _row("b2-s0", "baseline", 0, levels={"obs": 0.2}, evals=[("fixed", 0.2, 0.91)]),
        _row("b4-s0", "baseline", 0, levels={"obs": 0.4}, evals=[("fixed", 0.4, 0.5)]),
        _row(
            "c-s0",
            "curriculum",
            0,
            mastered={"obs": 0.2},
            evals=[("mastered", 0.2, 0.97), ("grid", 0.2, 0.93), ("grid", 0.4, 0.6)],
        ),
        _row(
            "r2-s0",
            "randomisation",
            0,
            levels={"obs": [0.0, 0.2]},
            evals=[("randomised", 0.1, 0.99), ("grid", 0.2, 0.89)],
        ),
        _row(
            "r4-s0",
            "randomisation",
            0,
            levels={"obs": [0.0, 0.4]},
            evals=[("randomised", 0.2, 0.99), ("grid", 0.2, 0.99)],
        ),
    ]
    for row in rows:  # both rules recorded: held = the run's own, any-step a little higher
        for e in row["evaluations"]:
            e["success_held_mean"] = e["success_mean"]
            e["success_any_mean"] = min(1.0, e["success_mean"] + 0.05)
        store.write_row(row)
    store.rebuild_csv()
    text = write_report(tmp_path, tmp_path / "out").read_text()
    section = text.split("## At the level the curriculum declared, seed by seed")[1]
    held = "| observation mu | held | curriculum + SkipAhead "
    assert (
        f"{held}| baseline | 0, 1 | 0.2, 0.15 | 0.930 / 0.910, 0.920 / 0.950 | +0.020, -0.030 |"
        in (section)
    )
    assert f"{held}| domain randomisation | 0 | 0.2 | 0.930 / 0.890 | +0.040 |" in section
    assert "| 1 (no run at 0.15) |" in section  # no randomisation run of seed 1
    any_step = "| observation mu | any-step (the paper's) | curriculum + SkipAhead "
    assert f"{any_step}| baseline | 0, 1 | 0.2, 0.15 | 0.980 / 0.960, 0.970 / 1.000 |" in section
    assert f"{any_step}| domain randomisation | 0 | 0.2 | 0.980 / 0.940 | +0.040 |" in section


def test_a_reward_ladder_of_domain_randomisation_counts_seeds_not_runs(tmp_path):
    """Several randomisation runs per seed (a ladder of ranges [0, L]): a reward level's
    cell says on how many *seeds* their run over [0, L] converged, as a baseline's cell is its
    run at the level (it counted runs: 'yes (6/8)'; then any run that covered the level)."""
    store = ResultsStore(tmp_path)
    for seed in (0, 1, 2):
        # seed 2's run over [0, 1] fails, its run over [0, 2] converges: level 1 is not
        # credited to it (no run of it converged there)
        ladder = ((1, 0.7 if seed == 2 else 0.95), (2, 0.93), (3, 0.7))
        for top, p in ladder:
            row = _row(
                f"r{top}-s{seed}",
                "randomisation",
                seed,
                levels={"reward": [0.0, float(top)]},
                evals=[("randomised", 0.0, p)],
            )
            row["kinds"] = "reward"
            store.write_row(row)
    store.rebuild_csv()
    text = write_report(tmp_path, tmp_path / "out").read_text()
    cells = _column(text, "reward epsilon", 1)
    assert cells["1"] == "yes (2/3)"  # the levels are the ranges' tops
    assert cells["2"] == "**yes (3/3)**" and cells["3"] == "no (0/3)"
    assert "0" not in cells  # no run over [0, 0]: an empty cell, as a baseline without a run
    assert cells["highest mastered per seed"] == "2, 2, 2"


def test_results_are_read_from_the_rows_so_a_deleted_row_is_gone_at_once(tmp_path):
    """results.csv is rebuilt only when a sweep ends: while one runs, or after a row is deleted
    to redo its run, the rows are the truth the report reads."""
    store = ResultsStore(tmp_path)

    def row(run_id, success):
        return {
            "run_id": run_id,
            "game": "simple_spread_v3",
            "method": "baseline",
            "status": "ok",
            "success_mean": success,
            "threshold": 0.9,
            "evaluations": [],
        }

    for run_id, success in (("a-seed0", 0.5), ("b-seed0", 0.9)):
        store.write_row(row(run_id, success))
    store.rebuild_csv()
    (tmp_path / "rows" / "a-seed0.json").unlink()
    store.write_row(row("c-seed0", 0.7))
    frame = load_results(tmp_path)
    assert sorted(frame["run_id"]) == ["b-seed0", "c-seed0"]
    assert sorted(frame["success_mean"]) == [0.7, 0.9]


def test_one_report_of_several_sweep_folders_counts_each_game_and_refuses_a_run_twice(
    tmp_path, capsys
):
    """The paper's three games are three sweeps: one report puts them side by side, in the
    order given, with the masteries that hold counted per game and together."""
    cn, ka = tmp_path / "cn", tmp_path / "ka"
    for root, game, held in ((cn, "simple_spread_v3", 0.85), (ka, "simple_push_v3", 0.95)):
        store = ResultsStore(root)
        for row in (
            _row(
                "b0-s0", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.96)], game=game
            ),
            _row(
                "c-s0",
                "curriculum",
                0,
                mastered={"obs": 0.2},
                evals=[("mastered", 0.2, held), ("grid", 0.0, 0.97)],
                game=game,
            ),
            _row("pre-s0", "pretrain", 0, levels={}, evals=[("fixed", 0.0, 0.99)], game=game),
        ):
            store.write_row(row)
    text = write_report([ka, cn], tmp_path / "out").read_text()
    assert f"Results: `{ka}`, `{cn}`. Runs: 6 (6 ok, 0 failed)." in text
    assert (
        "its final success: simple_push_v3: seed 0 0.990 (1,000 agent-steps); "
        "simple_spread_v3: seed 0 0.990 (1,000 agent-steps)." in text
    )
    assert text.index("## Keep Away") < text.index("## Cooperative Navigation")
    assert (
        "Declared masteries that hold in the final evaluation: 1 of 2 (50%): "
        "simple_push_v3 1 of 1, simple_spread_v3 0 of 1." in text
    )
    assert "simple_push_v3 baseline 1,000; simple_push_v3 curriculum + SkipAhead 1,000" in text
    # the CLI takes several folders
    assert main(["report", str(cn), str(ka), "-o", str(tmp_path / "cli")]) == 0
    assert "## Cooperative Navigation" in (tmp_path / "cli" / "report.md").read_text()
    # the same run in two folders is ambiguous; different thresholds have no one "mastered"
    ResultsStore(ka).write_row(_row("b0-s0", "baseline", 0, levels={}, evals=[("fixed", 0.0, 0.9)]))
    with pytest.raises(ValueError, match="'b0-s0' is in more than one sweep folder"):
        write_report([cn, ka], tmp_path / "o2")
    (ka / "rows" / "b0-s0.json").unlink()
    row = _row("b1-s0", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.9)])
    ResultsStore(ka).write_row(dict(row, threshold=0.8))
    with pytest.raises(ValueError, match="different thresholds \\(0.8, 0.9\\)"):
        write_report([cn, ka], tmp_path / "o3")
    assert main(["report", str(cn), str(tmp_path / "nowhere"), "-o", str(tmp_path / "o4")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_iqm_is_rliables_trimmed_mean_at_every_seed_count():
    """rliable's IQM is scipy's trim_mean(x, 0.25): int(n / 4) values cut from each end. At 6
    and 7 seeds rounding would cut two (the old mutation), so every count up to 12 is checked."""
    from scipy.stats import trim_mean

    rng = np.random.default_rng(3)
    for n in range(1, 13):
        values = rng.normal(size=n) * 10
        assert iqm(values) == pytest.approx(trim_mean(values, 0.25), abs=1e-12), n


@pytest.fixture
def figures(monkeypatch):
    """The report's figures by file name, kept open for their artists to be read."""
    from sb3_robust_cl.report.plots import ReportPlots

    kept = {}
    save = ReportPlots._save

    def keep(self, fig, name, caption):
        kept[name] = fig
        fig.savefig = lambda *a, **k: None  # the artists are what is checked, not the PNG
        save(self, fig, name, caption)  # closed, its artists stay readable
        (self.out / name).write_bytes(PNG)

    monkeypatch.setattr(ReportPlots, "_save", keep)
    return kept


def _one_seed_sweep(root):
    """Baseline at obs 0 and 0.2, a curriculum's grid at both: one seed each."""
    store = ResultsStore(root)
    for row in (
        _row("b0-s0", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.96)]),
        _row("b2-s0", "baseline", 0, levels={"obs": 0.2}, evals=[("fixed", 0.2, 0.80)]),
        _row(
            "c-s0",
            "curriculum",
            0,
            mastered={"obs": 0.2},
            evals=[("mastered", 0.2, 0.80), ("grid", 0.0, 0.96), ("grid", 0.2, 0.80)],
        ),
    ):
        store.write_row(row)
    store.rebuild_csv()


def test_success_plot_has_the_tables_interval_and_lines_that_stay_visible(tmp_path, figures):
    """One seed: the error bars are the table's +- std over episodes (cut at 1), not a
    zero-width bootstrap; equal lines are shifted apart, with their own marker and dashes."""
    from matplotlib.container import ErrorbarContainer

    _one_seed_sweep(tmp_path)
    text = write_report(tmp_path, tmp_path / "out").read_text()
    table = text.split("### observation mu")[1].split("###")[0]
    assert "| 0.2 | 0.80 +- 0.40 | 0.80 +- 0.40 |" in table
    ax = figures["simple_spread_v3_obs_success.png"].axes[0]
    bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert [c.get_label() for c in bars] == ["baseline", "curriculum + SkipAhead"]
    for container in bars:
        line, _, (vertical,) = container.lines
        assert list(line.get_ydata()) == pytest.approx([0.96, 0.80])
        spans = [tuple(seg[:, 1]) for seg in vertical.get_segments()]
        sd0, sd2 = math.sqrt(0.96 * 0.04), math.sqrt(0.8 * 0.2)
        assert spans == [pytest.approx((0.96 - sd0, 1.0)), pytest.approx((0.8 - sd2, 1.0))]
    (base, _, _), (curr, _, _) = bars[0].lines, bars[1].lines
    assert base.get_xdata()[0] < 0 < curr.get_xdata()[0]  # the same point, shifted apart
    assert base.get_xdata()[1] < 0.2 < curr.get_xdata()[1]
    assert base.get_marker() != curr.get_marker() and base.get_marker() not in ("None", "")
    assert base.get_linestyle() != curr.get_linestyle()
    assert ax.get_xlabel() == "observation noise level (std)"
    assert ax.get_ylabel() == "success rate (final evaluation)"
    assert ax.get_title() == "Cooperative Navigation: success against observation noise"
    assert "error bars +- std over episodes" in text


def test_one_seed_gives_no_interval_and_no_error_bar(tmp_path, figures):
    _one_seed_sweep(tmp_path)
    text = write_report(tmp_path, tmp_path / "out").read_text()
    table = text.split("### Highest mastered level")[1].split("![")[0]
    assert "| observation mu | baseline | 0 (mean) | 1 seed: no interval | 1 |" in table
    assert "[0, 0]" not in table  # was a zero-width "95% CI" from one seed
    fig = figures["simple_spread_v3_highest_mastered.png"]
    (ax,) = fig.axes
    assert ax.containers and not [c for c in ax.containers if hasattr(c, "has_yerr")]
    assert ax.get_title() == "observation noise"
    assert ax.get_ylabel() == "highest mastered level (std)"
    assert fig._suptitle.get_text() == (
        "Cooperative Navigation: highest mastered level (1 seed: no interval)"
    )


def test_the_papers_numbers_get_a_caveat_when_the_game_is_not_the_papers(smoke_results, tmp_path):
    """The smoke game (10 steps, 1 agent) is not the paper's (100 steps, 3 agents); a sweep on
    the zoo file's game (no overrides) is, and gets no caveat."""
    text = write_report(smoke_results, tmp_path / "out").read_text()
    paper = "Paper (MADDPG-family learner): baseline 0.5, lookahead CL 1.1."
    line = next(line for line in text.splitlines() if paper in line)
    assert line.endswith(
        f"{paper} Caveat: these runs play another game than the paper's (here max_cycles=10, "
        "N=1; the paper's: max_cycles=100, N=3), so the paper's levels are not comparable "
        "with these."
    )
    _one_seed_sweep(tmp_path / "zoo")
    text = write_report(tmp_path / "zoo", tmp_path / "o2").read_text()
    assert "Paper (MADDPG-family learner): baseline 0.5" in text and "Caveat" not in text


def test_training_and_curriculum_plots_have_human_labels_and_distinct_lines(
    smoke_results, tmp_path, figures
):
    write_report(smoke_results, tmp_path / "out")
    ax = figures["simple_spread_v3_training_obs.png"].axes[0]
    assert ax.get_ylabel() == "training success rate"
    assert "simple_spread_v3" not in ax.get_title() and "Cooperative Navigation" in ax.get_title()
    named = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
    styles = [(line.get_marker(), line.get_linestyle(), line.get_color()) for line in named]
    assert len(named) >= 2 and len(set(styles)) == len(styles)
    assert all(m not in ("None", "") for m, _, _ in styles)
    fig = figures["simple_spread_v3_curriculum_obs_curriculum_SkipAhead.png"]
    assert fig.axes[0].get_ylabel() == "observation noise level (std)"
    assert "Cooperative Navigation" in fig._suptitle.get_text()
    grid = figures["simple_spread_v3_grid_obs_action_curriculum_SkipAhead.png"].axes[0]
    assert (grid.get_xlabel(), grid.get_ylabel()) == (
        "action noise level (std)",
        "observation noise level (std)",
    )


def test_the_paired_difference_pairs_the_seeds_both_methods_ran():
    from sb3_robust_cl.report.statistics import paired_difference

    differences, mean, low, high = paired_difference(
        {0: 0.3, 1: None, 2: 0.5}, {0: 0.1, 1: 0.2, 3: 0.9}
    )
    assert differences == {0: pytest.approx(0.2), 1: -0.2}  # seed 1 mastered nothing: 0
    assert mean == pytest.approx(0.0)
    assert (low, high) == (pytest.approx(-0.2), pytest.approx(0.2))
    assert paired_difference({0: 0.1}, {1: 0.1})[0] == {}  # no seed in common


def test_a_randomisation_ladder_still_running_marks_each_seed_at_its_own_top(tmp_path):
    """Domain randomisation's ladder has reached 0.4 on seed 0 but only 0.2 on seed 1, and each
    seed masters its highest: both are lower bounds (before, only the method's overall top,
    0.4, was marked, so seed 1's 0.2 read as a settled level)."""
    store = ResultsStore(tmp_path)
    runs = [(0, 0.2, 0.95), (0, 0.4, 0.93), (1, 0.2, 0.96)]
    for seed, top, p in runs:
        row = _row(
            f"r{top}-s{seed}",
            "randomisation",
            seed,
            levels={"obs": [0.0, top]},
            evals=[("randomised", top / 2, 0.99), ("grid", top, p)],
        )
        store.write_row(row)
    store.write_row(_row("b0-s0", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.97)]))
    store.rebuild_csv()
    text = write_report(tmp_path, tmp_path / "out").read_text()
    cells = _column(text, "observation mu", 2)
    assert cells["highest mastered per seed"] == ">= 0.4, >= 0.2"


@pytest.mark.parametrize(
    "change, message",
    [
        ({"kinds": "obs+bogus"}, "`kinds` 'obs+bogus' names no noise kind"),
        ({"levels": {"obs": "0.05"}}, "`levels.obs` '0.05' is not a noise level"),
        ({"method": "foo"}, "`method` 'foo' must be one of pretrain, baseline"),
        ({"evaluations": [{"success_mean": 0.5}]}, "`evaluations[0].episodes` None must be"),
        (
            {"evaluations": [{"success_mean": 0.5, "episodes": 5, "noise_obs": None}]},
            "`evaluations[0].noise_obs` None is not a noise level",
        ),
    ],
)
def test_a_crafted_row_is_one_line_naming_its_file(tmp_path, capsys, change, message):
    store = ResultsStore(tmp_path / "sweep")
    row = {**_row("a", "baseline", 0, levels={"obs": 0.0}, evals=[("fixed", 0.0, 0.95)])}
    store.write_row({**row, **change})
    assert main(["report", str(tmp_path / "sweep"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rows/a.json" in err[0] and message in err[0], err


def test_a_report_is_never_written_into_a_sweeps_rows_and_drops_an_earlier_reports_plots(
    smoke_results, tmp_path, capsys
):
    root = tmp_path / "sweep"
    shutil.copytree(smoke_results, root)
    assert main(["report", str(root), "-o", str(root / "rows")]) == 2
    assert "inside the sweep folder's rows/" in capsys.readouterr().err
    assert not (root / "rows" / "figures.json").exists()
    out = tmp_path / "out"
    out.mkdir()
    stale = out / "simple_spread_v3_gone_plot.png"  # a plot an earlier report drew
    mine = out / "my_notes.png"  # not a report's: kept
    stale.write_bytes(b"png")
    mine.write_bytes(b"png")
    (root / "runs" / "empty_tb" / "tb" / "PPO_1").mkdir(parents=True)  # no scalars in it
    row = ResultsStore(root).read_row("simple_spread_v3-baseline-obs0-seed0")
    ResultsStore(root).write_row({**row, "tensorboard_dir": "runs/empty_tb/tb"})
    assert main(["report", str(root), "-o", str(out)]) == 0  # an empty TensorBoard folder: no curve
    assert not stale.exists() and mine.exists()
    assert (out / "simple_spread_v3_obs_success.png").is_file()


def test_the_noise_free_run_is_shared_per_method():
    """A from-scratch baseline at 0 keeps its own level-0 cell under every kind, beside the
    shared model's copy (both keyed by method)."""
    import pandas as pd

    from sb3_robust_cl.report.statistics import share_noise_free

    rows = [
        {"seed": s, "kinds": kinds, "method": method, "levels": {kinds: 0.0}}
        for s in (0, 1)
        for kinds, method in (("obs", "baseline"), ("obs", "baseline_scratch"))
    ] + [{"seed": 0, "kinds": "action", "method": "baseline", "levels": {"action": 0.1}}]
    shared = share_noise_free(pd.DataFrame(rows))
    at_zero = shared[shared["kinds"] == "action"]
    at_zero = at_zero[[not any(levels.values()) for levels in at_zero["levels"]]]
    assert sorted(zip(at_zero["method"], at_zero["seed"])) == [
        ("baseline", 0),
        ("baseline", 1),
        ("baseline_scratch", 0),
        ("baseline_scratch", 1),
    ]
