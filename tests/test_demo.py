"""The README's main command (`sb3-robust-cl demo`), on a tiny budget."""

from sb3_robust_cl.cli import main


def test_demo_prints_levels_and_where_things_are(tmp_path, capsys):
    assert main(["demo", "-f", str(tmp_path), "-n", "1200"]) == 0
    out = capsys.readouterr().out
    assert "levels mastered: obs" in out
    assert "model:" in out and "TensorBoard: tensorboard --logdir" in out
    run = tmp_path / "ppo" / "simple_spread_v3_1"
    assert (run / "simple_spread_v3.zip").is_file()
    assert (run / "curriculum" / "curriculum_state.json").is_file()
    assert (run / "evaluation.csv").is_file()
    assert any((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
