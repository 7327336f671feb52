"""mpe2 1.1 and 1.2 both work: games under either release's name, one line for the rest."""

import importlib.metadata

import pytest

import sb3_robust_cl
from sb3_robust_cl.envs.games import get_game, mpe2_versions, resolve_game
from sb3_robust_cl.envs.games.mpe2_versions import (
    UnsupportedMPE2Error,
    check_mpe2,
    import_game,
    module_name,
)


@pytest.fixture
def fake_mpe2(monkeypatch):
    """Pretend another mpe2 release is installed (the cached check is cleared around it)."""

    def install(version):
        monkeypatch.setattr(mpe2_versions, "installed_mpe2", lambda: version)
        check_mpe2.cache_clear()

    yield install
    check_mpe2.cache_clear()


@pytest.mark.parametrize("name", ["simple_spread_v3", "simple_spread_v4", "cn", "Simple-Spread"])
def test_either_releases_spread_name_is_the_same_game(name):
    assert resolve_game(name) == "simple_spread_v3"


def test_games_import_under_either_releases_name():
    installed = check_mpe2()
    spread = "simple_spread_v4" if installed >= (1, 2) else "simple_spread_v3"
    tag = "simple_tag_v4" if installed >= (1, 2) else "simple_tag_v3"
    for name in ("simple_spread_v3", "simple_spread_v4"):
        assert import_game(name).__name__ == f"mpe2.{spread}"
    for name in ("simple_tag_v3", "simple_tag_v4"):
        assert import_game(name).__name__ == f"mpe2.{tag}"
    assert import_game("simple_push_v3").__name__ == "mpe2.simple_push_v3"
    for game in ("cn", "ka", "pd"):
        env = get_game(game).raw_env_fn()(max_cycles=3)
        env.reset(seed=0)


@pytest.mark.parametrize(
    "version, spread",
    [("1.1.1", "simple_spread_v3"), ("1.2.0", "simple_spread_v4"), ("1.2.7", "simple_spread_v4")],
)
def test_module_names_follow_the_release(fake_mpe2, version, spread):
    fake_mpe2(version)
    assert module_name("simple_spread_v3") == module_name("simple_spread_v4") == spread
    assert module_name("simple_adversary_v3") == "simple_adversary_v3"
    assert mpe2_versions.success_ends_before_time_limit() == (version >= "1.2")


@pytest.mark.parametrize("version", ["1.0.0", "1.3.0", "2.0.1", None])
def test_an_unsupported_mpe2_is_one_line_with_the_fix(fake_mpe2, version):
    fake_mpe2(version)
    with pytest.raises(UnsupportedMPE2Error) as error:
        sb3_robust_cl.make_vec_env("cn", 1)
    message = str(error.value)
    assert "\n" not in message
    assert "mpe2>=1.1,<1.3" in message and "pip install 'mpe2==" in message
    if version is not None:
        assert f"mpe2 {version} is installed" in message


def test_an_unsupported_mpe2_is_exit_code_2_on_the_cli(fake_mpe2, capsys, tmp_path):
    from sb3_robust_cl.cli import main

    fake_mpe2("1.3.0")
    code = main(["train", "--env", "cn", "-n", "64", "-f", str(tmp_path / "logs")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "mpe2 1.3.0 is installed" in err[0], err
    assert not (tmp_path / "logs").exists()  # refused before the run folder is written


def test_the_lock_pins_a_supported_release():
    assert importlib.metadata.version("mpe2") == mpe2_versions.LOCKED or pytest.skip(
        "not the locked mpe2 (a test-latest or hand-pinned run)"
    )
    check_mpe2()
