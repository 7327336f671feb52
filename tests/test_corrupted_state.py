"""Every saved file is read through a checked schema: a damaged or edited file is one line
naming the file, the field and the value, never a traceback, never accepted silently."""

import json
import math
import shutil

import numpy as np
import pytest
import yaml
from conftest import edit_zip_data

from sb3_cl_callbacks.persist import STATS_FORMAT
from sb3_cl_callbacks.schedule import CurriculumSchedule
from sb3_robust_cl.cli import main
from sb3_robust_cl.run.results import ResultsStore, load_results

CONF = """
simple_spread_v3:
  n_envs: 2
  n_timesteps: 400
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 25
  batch_size: 50
  n_epochs: 1
  normalize: true
  env_kwargs: {N: 1, max_cycles: 10, success_rule: any}
  curriculum:
    kinds:
      obs: {step: 0.1, limit: 0.3}
    threshold: 0.099
    eval_freq: 100
    n_eval_episodes: 10
    patience: 2
"""


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """One curriculum run with VecNormalize, copied afresh for each test."""
    root = tmp_path_factory.mktemp("pristine")
    conf = root / "cl.yml"
    conf.write_text(CONF)
    args = [
        "train",
        "--env",
        "cn",
        "-conf",
        str(conf),
        "-f",
        str(root / "logs"),
        "--curriculum",
        "obs",
        "--seed",
        "0",
        "--verbose",
        "0",
    ]
    assert main(args) == 0
    return root / "logs" / "ppo" / "simple_spread_v3_1"


@pytest.fixture
def run(pristine, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(pristine, copy)
    return copy


def one_line(capsys):
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def resume(run):
    return main(["train", "--resume", str(run), "-n", "800", "--verbose", "0"])


def edit_state(run, change):
    path = run / "curriculum" / "curriculum_state.json"
    state = json.loads(path.read_text())
    change(state)
    path.write_text(json.dumps(state))


def test_the_pristine_run_resumes(run, capsys):
    assert resume(run) == 0


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda p: p.write_text('{"version": 1, "num'), "not a readable curriculum state"),
        (lambda p: p.write_text("[1, 2]"), "is a JSON object, got list"),
    ],
)
def test_a_damaged_curriculum_state_file(run, capsys, damage, match):
    damage(run / "curriculum" / "curriculum_state.json")
    assert resume(run) == 2
    line = one_line(capsys)
    assert "curriculum_state.json" in line and match in line


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda s: s.pop("n_evaluations"), "no `n_evaluations`"),
        (lambda s: s.update(n_evaluations="many"), "`n_evaluations` 'many' has the wrong type"),
        (lambda s: s["schedule"]["state"].update(k=[10**9]), r"k\[0\].*integer in \[0, 4\]"),
        (lambda s: s["schedule"]["state"].update(raising=7), r"'raising'.*in \[0, 0\]"),
        (lambda s: s["schedule"]["state"].update(history="abc"), "history.*not a list"),
        (lambda s: s["schedule"]["state"].update(evals_at_level=-5), "evals_at_level"),
    ],
)
def test_an_edited_curriculum_state(run, capsys, change, match):
    edit_state(run, change)
    assert resume(run) == 2
    line = one_line(capsys)
    assert "curriculum_state.json" in line
    assert pytest.importorskip("re").search(match, line), line


@pytest.mark.parametrize(
    "field, value",
    [
        ("k", [math.nan]),
        ("k", [-1]),
        ("raising", "obs"),
        ("evals_at_level", -5),
        ("mastered_k", [2.5]),
        ("done", "yes"),
        ("probe_queue", [3]),
    ],
)
def test_from_dict_refuses_impossible_states(field, value):
    schedule = CurriculumSchedule({"obs": {"step": 0.1, "limit": 0.3}})
    data = schedule.to_dict()
    data["state"][field] = value
    with pytest.raises(ValueError, match=f"not a saved CurriculumSchedule.*{field}"):
        CurriculumSchedule.from_dict(data)


def test_damaged_statistics(run, capsys, tmp_path):
    stats = run / "simple_spread_v3" / "vecnormalize.npz"
    stats.write_bytes(b"")
    assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "cannot read VecNormalize statistics" in one_line(capsys)
    # negative variances: refused, not a numpy RuntimeWarning and NaN observations
    arrays = {
        "format": np.array(STATS_FORMAT),
        "num_timesteps": np.array(400),
        "obs_rms_mean": np.zeros(9),
        "obs_rms_var": -np.ones(9),
        "obs_rms_count": np.array(10.0),
        "ret_rms_mean": np.zeros(()),
        "ret_rms_var": np.ones(()),
        "ret_rms_count": np.array(10.0),
    }
    with stats.open("wb") as handle:
        np.savez(handle, **arrays)
    with _no_runtime_warning():
        assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "variances >= 0" in one_line(capsys)


class _no_runtime_warning:
    def __enter__(self):
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("error", RuntimeWarning)

    def __exit__(self, *exc):
        self._catch.__exit__(*exc)


def test_a_config_that_is_a_folder_or_edited_to_another_network(run, capsys, tmp_path):
    config = run / "simple_spread_v3" / "config.yml"
    text = config.read_text()
    config.unlink()
    config.mkdir()
    assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "is not a file" in one_line(capsys)
    config.rmdir()
    edited = yaml.safe_load(text)
    edited["policy_kwargs"] = "dict(net_arch=[8], activation_fn=nn.ReLU)"
    config.write_text(yaml.safe_dump(edited))
    assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "trained with policy_kwargs {'net_arch': [8]}" in one_line(capsys)


def test_a_damaged_evaluation_history_at_resume(run, capsys):
    (run / "evaluations.npz").write_bytes(b"PK\x03\x04 not a zip")
    assert resume(run) == 2
    assert "evaluations.npz" in one_line(capsys)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"success_mean": "abc"}, "`success_mean` 'abc' must be"),
        ({"success_mean": 1.5}, r"`success_mean` 1.5 must be in \[0, 1\]"),
        ({"game": None}, "no `game`"),
        ({"threshold": None}, "no `threshold`"),
        ({"evaluations": "a string"}, "`evaluations` 'a string' must be list"),
        ({"evaluations": [{"success_mean": "x"}]}, r"`evaluations\[0\]`"),
        ({"status": "weird"}, "`status` 'weird' must be one of ok, failed, skipped"),
        ({"seed": True}, "`seed` True must be int"),
    ],
)
def test_rows_are_read_through_a_schema(tmp_path, change, match):
    row = json.loads(open("docs/results/sweep_cn/rows/simple_spread_v3-pretrain-seed0.json").read())
    for key, value in change.items():
        if value is None:
            row.pop(key)
        else:
            row[key] = value
    store = ResultsStore(tmp_path)
    store.write_row(row)
    with pytest.raises(ValueError, match=match):
        load_results(tmp_path)


def test_a_garbage_results_csv(tmp_path, capsys):
    (tmp_path / "results.csv").write_text('run_id,status\n"a,b\nc,"d,e,f,g\n\x00\x01')
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "is not a results table" in one_line(capsys)
    (tmp_path / "results.csv").write_text("run_id,status\na,ok\n")  # parses, but no `game`
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "no column 'game'" in one_line(capsys)


@pytest.mark.parametrize("newest", ["final", "latest"])
def test_resume_starts_from_the_newest_save(run, newest, tmp_path):
    from sb3_robust_cl.config.zoo import load_config
    from sb3_robust_cl.run.envs import build_env
    from sb3_robust_cl.run.training import _load_for_resume

    final, latest = run / "simple_spread_v3.zip", run / "curriculum" / "latest_model.zip"
    edit_zip_data(final, num_timesteps=300 if newest == "final" else 100)
    edit_zip_data(latest, num_timesteps=100 if newest == "final" else 300)
    conf = tmp_path / "cl.yml"
    conf.write_text(CONF)
    config = load_config("ppo", "cn", conf)
    model = _load_for_resume(run, config, build_env(config, seed=0))
    assert model.num_timesteps == 300
