"""Curriculum settings declared once (sb3_cl_callbacks.settings): the callback's signature, the
zoo block, sweep files and the docs table read the same defaults and bounds; one threshold
rule everywhere."""

import inspect
from pathlib import Path

import pytest

from sb3_cl_callbacks import CurriculumCallback, CurriculumSchedule, LinearRampSchedule
from sb3_cl_callbacks.settings import SETTINGS, settings_table
from sb3_robust_cl.config.curriculum import CURRICULUM_KEYS, curriculum_settings
from sb3_robust_cl.config.sweep_file import parse_sweep
from sb3_robust_cl.config.zoo import load_config

DOCS = Path(__file__).resolve().parent.parent / "docs" / "callbacks.md"


def test_the_callbacks_signature_takes_every_default_from_the_table():
    parameters = inspect.signature(CurriculumCallback).parameters
    for name, setting in SETTINGS.items():
        assert parameters[name].default == setting.default, name
    assert set(SETTINGS) <= set(CURRICULUM_KEYS)  # every setting is a key of the zoo block


def test_the_docs_table_is_the_table():
    text = DOCS.read_text()
    start = text.index("<!-- settings table: sb3_cl_callbacks.settings.settings_table() -->\n")
    end = text.index("<!-- end of settings table -->")
    assert text[start:end].split("\n", 1)[1].strip() == settings_table()


def zoo_block(tmp_path, **settings):
    from conftest import write_tiny_zoo

    lines = "".join(f"\n  {k}: {v}" for k, v in settings.items())
    conf = write_tiny_zoo(tmp_path / "conf.yml", extra="curriculum:" + lines)
    return curriculum_settings(load_config("ppo", "cn", conf), ["obs"], None)


@pytest.mark.parametrize("threshold", [1.0, 0.0, 1.5])
def test_one_threshold_rule_in_the_zoo_block_a_sweep_file_and_the_schedules(tmp_path, threshold):
    message = r"`[a-z.]*threshold` must be a number in \(0, 1\)"
    with pytest.raises(ValueError, match=message):
        zoo_block(tmp_path, threshold=threshold)
    sweep = {"games": ["cn"], "seeds": [0], "budget": 10, "threshold": threshold}
    with pytest.raises(ValueError, match=message):
        parse_sweep({**sweep, "methods": {"baseline": {"levels": {"obs": [0.1]}}}})
    with pytest.raises(ValueError, match=r"threshold.*\(0, 1\)"):
        CurriculumSchedule({"obs": {"step": 0.1}}, threshold=threshold)
    with pytest.raises(ValueError, match=r"threshold.*\(0, 1\)"):
        LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=10, threshold=threshold)
    assert zoo_block(tmp_path, threshold=0.95)["threshold"] == 0.95


def test_bounds_come_from_the_table_in_the_zoo_block(tmp_path):
    with pytest.raises(
        ValueError, match=r"`curriculum.video_steps` must be an integer in \[0, 100,000\]"
    ):
        zoo_block(tmp_path, video_steps=200000)
    with pytest.raises(ValueError, match="`curriculum.train_on` must be true or false"):
        zoo_block(tmp_path, train_on=3)
    with pytest.raises(ValueError, match=r"`curriculum.confirm_z` must be a number in \(0, 10\]"):
        zoo_block(tmp_path, confirm_z=0, confirm_episodes=10)
    block = zoo_block(tmp_path, patience=3, stage0_patience="null")
    assert block["patience"] == 3 and block["stage0_patience"] is None


def test_every_schedule_of_the_registry_has_a_block_reader_in_config_and_sweep_files():
    """Adding an algorithm is a row in SCHEDULES and one in each reader table: a missing row
    is caught here, not by a KeyError when a user names the algorithm."""
    from sb3_cl_callbacks.registry import SCHEDULES
    from sb3_robust_cl.config.curriculum import _ALGORITHM_BLOCKS
    from sb3_robust_cl.config.sweep_file import _SWEEP_ALGORITHM_BLOCKS

    assert set(_ALGORITHM_BLOCKS) == set(SCHEDULES) == set(_SWEEP_ALGORITHM_BLOCKS)
