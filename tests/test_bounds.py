"""What a file or an argument can make the program allocate is bounded: refused in one line
before anything large is built."""

import json
import textwrap

import pytest
from conftest import edit_zip_data

import sb3_robust_cl
from sb3_robust_cl.cli import main
from sb3_robust_cl.config.sweep_file import load_sweep
from sb3_robust_cl.config.yaml_files import MAX_NODES, load_yaml_text
from sb3_robust_cl.config.zoo import read_yaml


def test_a_yaml_alias_bomb_is_refused_before_it_expands(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]")
    path = tmp_path / "bomb.yml"
    path.write_text("\n".join(lines) + "\n")  # 10**10 values once expanded
    with pytest.raises(ValueError, match=f"expands to more than {MAX_NODES} values"):
        read_yaml(path)
    code = main(["train", "--env", "cn", "-conf", str(path), "-f", str(tmp_path / "logs")])
    assert code == 2 and not (tmp_path / "logs").exists()


@pytest.mark.parametrize(
    "text, match",
    [
        ("a: 1\nb: 2\na: 3\n", r"key 'a' is written twice \(lines 1 and 3\)"),
        ("cn:\n  n_steps: 64\n  n_steps: 32\n", "key 'n_steps' is written twice"),
        ("x: " + "[" * 200 + "]" * 200 + "\n", "nests"),
    ],
)
def test_duplicate_keys_and_deep_nesting_are_refused(text, match):
    with pytest.raises(ValueError, match=match):
        load_yaml_text(text, "file 'f.yml'")


def test_a_key_or_a_game_written_twice_in_a_zoo_file_is_refused(tmp_path, capsys):
    path = tmp_path / "zoo.yml"
    path.write_text("simple_spread_v3:\n  n_envs: 2\nsimple_spread_v3:\n  n_envs: 4\n")
    assert main(["train", "--env", "cn", "-conf", str(path), "-f", str(tmp_path / "l")]) == 2
    assert "'simple_spread_v3' is written twice" in capsys.readouterr().err


def sweep_text(seeds):
    return textwrap.dedent(f"""
        games: [simple_spread_v3]
        seeds: {seeds}
        budget: 64
        methods:
          baseline: {{levels: {{obs: [0.1]}}}}
    """)


@pytest.mark.parametrize(
    "seeds, match",
    [
        (list(range(200_000)), "more than 200000 values"),  # the file bound comes first
        (list(range(101)), "lists 101 seeds, more than 100"),
        ([-1], r"in \[0, 2\*\*31\)"),
        ([2**40], r"in \[0, 2\*\*31\)"),
        ([0, 1, 0], r"lists \[0\] more than once"),
    ],
)
def test_sweep_seeds_are_bounded_and_unique(tmp_path, seeds, match):
    path = tmp_path / "sweep.yml"
    path.write_text(sweep_text(json.dumps(seeds)))
    with pytest.raises(ValueError, match=match):
        load_sweep(path)


@pytest.mark.parametrize(
    "n_envs, kwargs, match",
    [
        (10**9, {}, r"`n_envs` must be an integer in \[1, 10000\]"),
        (1, {"N": 10**6}, "`N` must be at most 8"),
        (1, {"N": 2.5}, "`N` must be an integer"),
        (1, {"seed": -1}, "`seed` must be None or an integer >= 0"),
        (2.5, {}, "`n_envs` must be an integer"),
        (1, {"max_cycles": 10**9}, "`max_cycles` must be an integer in"),
    ],
)
def test_make_vec_env_refuses_what_it_cannot_hold(n_envs, kwargs, match):
    with pytest.raises(ValueError, match=match):
        sb3_robust_cl.make_vec_env("cn", n_envs, **kwargs)


def test_a_model_zip_that_asks_for_a_huge_buffer_is_refused(tmp_path, capsys, run_folder):
    run = run_folder
    model = run / "simple_spread_v3.zip"
    for key, value, match in (
        ("n_steps", 10**11, "n_steps 100000000000 differs from the run's config"),
        ("n_envs", 10**9, "more than 10000000 samples"),
    ):
        original = edit_zip_data(model, **{key: value})
        capsys.readouterr()
        assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
        assert match in capsys.readouterr().err
        edit_zip_data(model, **original)
    assert main(["evaluate", str(run), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 0
