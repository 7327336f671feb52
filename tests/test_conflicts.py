"""Flags and values that conflict or make no sense are refused up front: one line, exit 2,
nothing written."""

import json
import textwrap

import pytest

import sb3_robust_cl
from sb3_robust_cl.cli import main
from sb3_robust_cl.config.sweep_file import load_sweep
from sb3_robust_cl.run.results import ResultsStore


def refused(capsys, argv, match, tmp_path=None):
    code = main(argv)
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(err) == 1 and match in err[0], err
    if tmp_path is not None:
        assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--curriculum", "obs", "--noise", "obs=0.2"], "the curriculum sets the obs level itself"),
        (["--skip-ahead"], "--skip-ahead is a curriculum option"),
        (["-optimize", "--curriculum", "obs"], "--curriculum does not apply"),
        (["-optimize", "--algo", "a2c"], "--algo a2c is not supported"),
        (["-optimize", "--storage", "bogus://x"], "--storage 'bogus://x': use a database URL"),
        (["--hyperparams", "n_steps:64", "n_steps:32"], "gives 'n_steps' twice"),
        (["--hyperparams", "clip_range:-0.2"], "`clip_range` must be > 0, got -0.2"),
        (["--hyperparams", "n_timesteps:1.5"], "`n_timesteps` must be an integer"),
    ],
)
def test_train_flags_that_conflict(tmp_path, capsys, tiny_zoo, extra, match):
    conf = tiny_zoo()
    argv = ["train", "--env", "cn", "-conf", str(conf), "-f", str(tmp_path / "logs"), *extra]
    refused(capsys, argv, match, tmp_path)


def test_folder_names_that_cannot_be(tmp_path, capsys):
    refused(capsys, ["train", "--env", "cn", "-f", ""], "-f/--log-folder is empty")
    long = str(tmp_path / ("x" * 300))
    refused(capsys, ["train", "--env", "cn", "-f", long], "longer than 255 bytes")


def test_a_zoo_n_timesteps_that_is_not_whole(tmp_path, capsys, tiny_zoo):
    conf = tiny_zoo(steps=1.5)
    argv = ["train", "--env", "cn", "-conf", str(conf), "-f", str(tmp_path / "logs")]
    refused(capsys, argv, "`n_timesteps` must be an integer", tmp_path)


@pytest.mark.parametrize("name", ["../escape", "a/b", "x" * 300, "name with spaces"])
def test_a_sweep_name_must_be_a_plain_name(tmp_path, name):
    path = tmp_path / "sweep.yml"
    path.write_text(
        textwrap.dedent(f"""
        name: {json.dumps(name)}
        games: [simple_spread_v3]
        seeds: [0]
        budget: 64
        methods:
          baseline: {{levels: {{obs: [0.1]}}}}
    """)
    )
    with pytest.raises(ValueError, match="must be a plain name"):
        load_sweep(path)


def test_finding_a_noise_kind_that_does_not_exist():
    venv = sb3_robust_cl.make_vec_env("cn", 1)
    with pytest.raises(ValueError, match="unknown noise kind 'bogus'"):
        sb3_robust_cl.find_noise_wrappers(venv, "bogus")


def test_trust_pickle_says_that_it_unpickles(tmp_path, capsys, run_folder):
    run = run_folder
    capsys.readouterr()
    args = ["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]
    assert main(args) == 0
    assert "unpickling" not in capsys.readouterr().err
    assert main([*args, "--trust-pickle"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "unpickling" in line]
    assert len(notes) == 1 and "simple_spread_v3.zip" in notes[0]


def test_the_report_shows_a_rows_text_and_never_interprets_it(tmp_path):
    from sb3_robust_cl.cli import main as cli

    root = tmp_path / "sweep"
    store = ResultsStore(root)
    good = json.loads(
        open("docs/results/sweep_cn/rows/simple_spread_v3-pretrain-seed0.json").read()
    )
    good.update(run_dir="", model="", tensorboard_dir="")
    store.write_row(good)
    evil = {
        "run_id": "x<img src=y onerror=alert(1)>",
        "game": "simple_spread_v3",
        "method": "baseline",
        "status": "failed",
        "error": "boom | <script>alert(2)</script> [click](http://evil) **bold**\nnew line",
    }
    store.write_row(evil)
    assert cli(["report", str(root), "-o", str(tmp_path / "report")]) == 0
    text = (tmp_path / "report" / "report.md").read_text()
    assert "<script>" not in text and "<img" not in text and "[click](http" not in text
    assert "&lt;script&gt;" in text and "\\| &lt;script" in text
    failed = [line for line in text.splitlines() if "onerror" in line]
    assert len(failed) == 1 and failed[0].count(" | ") == 1  # one row, two cells


@pytest.mark.parametrize("flag, name", [("--gif", "x.png"), ("--mp4", "x.gif"), ("--gif", "x")])
def test_enjoy_writes_only_the_format_its_file_names(tmp_path, capsys, flag, name):
    refused(capsys, ["enjoy", "some_run", flag, str(tmp_path / name)], f"name a .{flag[2:]} file")
    assert not (tmp_path / name).exists()
