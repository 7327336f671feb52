"""Every run records what made it; reusing a run under other versions says so in one line."""

import yaml

from sb3_robust_cl.cli import main
from sb3_robust_cl.run import versions
from sb3_robust_cl.run.versions import VERSIONS_FILE, current_versions, version_drift


def test_current_versions_name_the_stack():
    found = current_versions()
    for name in (
        "python",
        "sb3-robust-cl",
        "stable-baselines3",
        "torch",
        "numpy",
        "gymnasium",
        "pettingzoo",
        "mpe2",
        "supersuit",
    ):
        assert isinstance(found.get(name), str) and found[name], name


def test_drift_names_only_what_changed():
    now = {"mpe2": "1.2.0", "stable-baselines3": "2.9.2", "sb3-robust-cl": "0.1.0"}
    assert version_drift(dict(now), now) is None
    line = version_drift({**now, "mpe2": "1.1.1", "torch": "2.0"}, now)
    assert line == "made with other versions than installed: mpe2 1.1.1 -> 1.2.0"
    assert "\n" not in line


def test_a_run_records_its_versions_and_later_uses_say_when_they_differ(tmp_path, capsys, tiny_zoo):
    conf = tiny_zoo(steps=128)
    logs = tmp_path / "logs"
    args = ["train", "--env", "cn", "-conf", str(conf), "-f", str(logs), "--eval-freq", "0"]
    assert main(args) == 0
    run = logs / "ppo" / "simple_spread_v3_1"
    path = run / "simple_spread_v3" / VERSIONS_FILE
    recorded = yaml.safe_load(path.read_text())
    assert recorded == current_versions()
    capsys.readouterr()

    # evaluating with the same versions says nothing about versions
    assert main(["evaluate", str(run), "--n-episodes", "4", "-o", str(tmp_path / "e1")]) == 0
    assert "other versions" not in capsys.readouterr().err

    # a run made under mpe2 1.1.1 and an older SB3
    path.write_text(yaml.safe_dump({**recorded, "mpe2": "1.1.1", "stable-baselines3": "2.3.0"}))
    assert main(["evaluate", str(run), "--n-episodes", "4", "-o", str(tmp_path / "e2")]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "other versions" in line]
    assert len(notes) == 1
    assert f"mpe2 1.1.1 -> {recorded['mpe2']}" in notes[0]
    assert f"stable-baselines3 2.3.0 -> {recorded['stable-baselines3']}" in notes[0]

    assert main(["train", "--resume", str(run), "-n", "256"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "other versions" in line]
    assert len(notes) == 1 and "resumed run" in notes[0]
    assert yaml.safe_load(path.read_text())["mpe2"] == "1.1.1"  # the record is the run's own


def test_a_damaged_versions_file_is_ignored(tmp_path):
    path = tmp_path / VERSIONS_FILE
    for text in ("- a list\n", "mpe2: [1, 2]\n", ": : :\n"):
        path.write_text(text)
        assert versions.read_versions(path) is None
    assert versions.read_versions(tmp_path / "missing.yml") is None
