"""A CLI that explains itself: defaults and an example in every verb's help, --version, list."""

import argparse

import pytest

import sb3_robust_cl
from sb3_robust_cl.cli import build_parser, main

VERBS = ["train", "evaluate", "demo", "sweep", "report", "enjoy", "list"]


@pytest.mark.parametrize("verb", VERBS)
def test_every_verb_help_has_defaults_and_an_example(verb, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([verb, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "example:" in text and f"sb3-robust-cl {verb}" in text
    if verb != "list":  # list has no flags of its own
        assert "(default:" in text


def test_every_flag_says_what_it_does():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert sorted(sub.choices) == sorted(VERBS)
    for verb, verb_parser in sub.choices.items():
        for action in verb_parser._actions:
            assert action.help, f"{verb} {action.option_strings or action.dest} has no help"


def test_version(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"sb3-robust-cl {sb3_robust_cl.__version__}"


def test_list_shows_games_kinds_and_entries(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for game in sb3_robust_cl.GAMES:
        assert game in out
    assert "Cooperative Navigation, aliases cooperative_navigation, cn" in out
    assert "adversary_0, agent_0" in out
    assert "reward: step 1; no (training only)" in out and "obs: step 0.05; yes" in out
    assert "ppo.yml: simple_spread_v3, simple_push_v3, simple_adversary_v3" in out


@pytest.mark.parametrize("verb", ["train", "evaluate", "enjoy", "sweep", "report", "demo", "list"])
def test_help_shows_only_defaults_that_say_something(verb, capsys):
    with pytest.raises(SystemExit):
        main([verb, "--help"])
    text = capsys.readouterr().out
    assert "(default: None)" not in text and "(default: [])" not in text
    assert "(default: True)" not in text and "(default: False)" not in text


def test_top_help_names_every_verb_without_markup_and_algo_help_says_which_have_entries(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    description = text.split("positional arguments")[0]
    assert "``" not in description
    for verb in VERBS:
        assert verb in description
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "ppo and a2c entries" in text


def run_python(code):
    """Run ``code`` in a fresh interpreter (nothing imported yet); fail with its stderr."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_importing_the_package_imports_neither_torch_nor_sb3_until_a_name_is_used():
    code = (
        "import sys, sb3_robust_cl, sb3_robust_cl.envs, sb3_robust_cl.envs.games\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
        "assert 'make_vec_env' in dir(sb3_robust_cl)\n"
        "from sb3_robust_cl import make_vec_env, GAMES\n"
        "assert 'stable_baselines3' in sys.modules and len(GAMES) == 3\n"
        "try:\n"
        "    sb3_robust_cl.no_such_name\n"
        "except AttributeError as error:\n"
        "    assert 'no_such_name' in str(error)\n"
        "else:\n"
        "    raise SystemExit('no AttributeError')\n"
    )
    run_python(code)


@pytest.mark.parametrize("argv", [["--help"], *[[verb, "--help"] for verb in VERBS]])
def test_help_imports_neither_torch_nor_sb3(argv):
    code = (
        "import sys\n"
        "from sb3_robust_cl.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit as exit:\n"
        "    assert exit.code == 0, exit.code\n"
        "heavy = sorted({'torch', 'stable_baselines3', 'ray'} & set(sys.modules))\n"
        "assert not heavy, heavy\n"
    )
    run_python(code)


def test_each_command_declares_its_own_flags():
    """The parser is the list of commands: each module's ``add_arguments`` fills its own."""
    import importlib

    from sb3_robust_cl.cli import COMMANDS

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for verb, module_name in COMMANDS.items():
        module = importlib.import_module(f"sb3_robust_cl.commands.{module_name}")
        alone = argparse.ArgumentParser()
        module.add_arguments(alone)
        flags = {a.dest for a in alone._actions} - {"help"}
        assert flags == {a.dest for a in sub.choices[verb]._actions} - {"help"}
        assert sub.choices[verb].description.startswith(module.SUMMARY)
