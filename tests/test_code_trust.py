"""A dotted name in a file never runs code it may not: rl-zoo's `vec_env_wrapper` and
`callback` resolve only classes of the safe packages (or of packages the user trusts on the
command line), and only of the key's kind. Each probe would create a marker file if it ran."""

import sys
import textwrap

import pytest
import yaml
from conftest import write_tiny_zoo

from sb3_robust_cl.cli import main
from sb3_robust_cl.config.code import resolve_class, trusted_code
from sb3_robust_cl.config.zoo import load_config


def conf(tmp_path, extra=""):
    return write_tiny_zoo(tmp_path / "conf.yml", extra)


def probes(marker):
    return {
        "callback os.system": f"callback:\n  - os.system: {{command: 'touch {marker}'}}",
        "wrapper pydoc.pipepager": f"vec_env_wrapper: {{pydoc.pipepager: {{cmd: 'touch {marker}'}}}}",
        "callback subprocess": f"callback: {{subprocess.run: {{args: ['touch', '{marker}']}}}}",
    }


def one_error_line(capsys):
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(
    "probe", ["callback os.system", "wrapper pydoc.pipepager", "callback subprocess"]
)
def test_a_zoo_entry_cannot_run_a_command(tmp_path, capsys, probe):
    marker = tmp_path / "RAN"
    path = conf(tmp_path, probes(marker)[probe])
    code = main(["train", "--env", "cn", "-conf", str(path), "-f", str(tmp_path / "logs")])
    assert code == 2 and not marker.exists()
    line = one_error_line(capsys)
    assert "--trust-code" in line and "could run any code" in line
    assert not (tmp_path / "logs").exists()


def test_trusting_a_package_still_resolves_only_classes_of_the_keys_kind(tmp_path, capsys):
    marker = tmp_path / "RAN"
    path = conf(tmp_path, probes(marker)["callback os.system"])
    args = ["train", "--env", "cn", "-conf", str(path), "-f", str(tmp_path / "logs")]
    assert main([*args, "--trust-code", "all"]) == 2 and not marker.exists()
    assert "must name a BaseCallback subclass" in capsys.readouterr().err
    with pytest.raises(ValueError, match="VecEnvWrapper subclass.*the class CheckpointCallback"):
        resolve_class(
            "stable_baselines3.common.callbacks.CheckpointCallback",
            "vec_env_wrapper",
            __import__("stable_baselines3").common.vec_env.VecEnvWrapper,
        )


def test_safe_packages_resolve_and_a_users_own_package_with_trust_code(
    tmp_path, capsys, monkeypatch
):
    # SB3's own callback from a zoo file needs no trust
    path = conf(
        tmp_path,
        "callback:\n  - stable_baselines3.common.callbacks.CheckpointCallback:\n"
        f"      {{save_freq: 8, save_path: '{tmp_path / 'ckpt'}'}}",
    )
    assert (
        main(
            [
                "train",
                "--env",
                "cn",
                "-conf",
                str(path),
                "-f",
                str(tmp_path / "a"),
                "--eval-freq",
                "0",
            ]
        )
        == 0
    )
    assert list((tmp_path / "ckpt").glob("*.zip"))
    # a user's own wrapper: refused without trust, built with --trust-code and said so
    (tmp_path / "mywrappers.py").write_text(
        textwrap.dedent("""
        from stable_baselines3.common.vec_env import VecEnvWrapper
        class Same(VecEnvWrapper):
            def reset(self):
                return self.venv.reset()
            def step_wait(self):
                return self.venv.step_wait()
    """)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    path = conf(tmp_path, "vec_env_wrapper: mywrappers.Same")
    args = [
        "train",
        "--env",
        "cn",
        "-conf",
        str(path),
        "-f",
        str(tmp_path / "b"),
        "--eval-freq",
        "0",
    ]
    capsys.readouterr()
    assert main(args) == 2
    assert "pass --trust-code mywrappers" in capsys.readouterr().err
    assert "mywrappers" not in sys.modules  # refused before the import: the module never ran
    assert main([*args, "--trust-code", "mywrappers"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "trusting code" in line]
    assert notes and "mywrappers.Same" in notes[0]
    with trusted_code("mywrappers"):  # the same from Python
        config = load_config("ppo", "cn", path)
    assert config.vec_env_wrappers[0][0].__name__ == "Same"
    with pytest.raises(ValueError, match="--trust-code mywrappers"):
        load_config("ppo", "cn", path)
    with pytest.raises(ValueError, match="package name"):
        with trusted_code("os; rm"):
            pass


def test_a_run_folders_config_cannot_run_a_command_on_evaluate_or_enjoy(
    run_folder, tmp_path, capsys
):
    marker = tmp_path / "RAN"
    config_path = run_folder / "simple_spread_v3" / "config.yml"
    config = yaml.safe_load(config_path.read_text())
    config["vec_env_wrapper"] = {"pydoc.pipepager": {"cmd": f"touch {marker}"}}
    config_path.write_text(yaml.safe_dump(config))
    capsys.readouterr()
    assert main(["evaluate", str(run_folder), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "--trust-code pydoc" in one_error_line(capsys)
    assert main(["enjoy", str(run_folder), "--n-episodes", "1"]) == 2
    assert "--trust-code pydoc" in one_error_line(capsys)
    assert not marker.exists()


@pytest.mark.parametrize(
    "name",
    [
        "th.utils.collect_env.subprocess.Popen",
        "th.serialization.pickle.Unpickler",
        "th.builtins.type",
        "th.ctypes.CDLL",
        "th.Tensor",
    ],
)
def test_policy_kwargs_text_reaches_only_torchs_module_and_optimizer_classes(name):
    from sb3_robust_cl.config.literal import literal

    with pytest.raises(ValueError, match="leaves torch|not a torch module or optimizer class"):
        literal(f"dict(features_extractor_class={name})")
    parsed = literal("dict(activation_fn=nn.ReLU, optimizer_class=th.optim.SGD)")
    assert parsed["activation_fn"].__name__ == "ReLU"
    assert parsed["optimizer_class"].__name__ == "SGD"


def test_a_run_folders_policy_kwargs_cannot_reach_popen(run_folder, tmp_path, capsys, monkeypatch):
    import subprocess

    calls = []
    monkeypatch.setattr(subprocess.Popen, "__init__", lambda self, *a, **k: calls.append(a))
    config_path = run_folder / "simple_spread_v3" / "config.yml"
    config = yaml.safe_load(config_path.read_text())
    config["policy_kwargs"] = (
        "dict(net_arch=[8], features_extractor_class=th.utils.collect_env.subprocess.Popen, "
        "features_extractor_kwargs=dict(shell=True))"
    )
    config_path.write_text(yaml.safe_dump(config))
    capsys.readouterr()
    assert main(["evaluate", str(run_folder), "--n-episodes", "2", "-o", str(tmp_path / "e")]) == 2
    assert "leaves torch" in one_error_line(capsys)
    assert calls == []


def test_a_run_folders_args_cannot_run_a_command_on_resume(run_folder, tmp_path, capsys):
    marker = tmp_path / "RAN"
    args_path = run_folder / "simple_spread_v3" / "args.yml"
    saved = yaml.safe_load(args_path.read_text())
    # args.yml's hyperparams, and a conf_file the args point at
    saved["hyperparams"] = [f"callback:{{'os.system': {{'command': 'touch {marker}'}}}}"]
    args_path.write_text(yaml.safe_dump(saved))
    capsys.readouterr()
    assert main(["train", "--resume", str(run_folder), "-n", "128"]) == 2
    assert not marker.exists()
    evil = tmp_path / "evil.yml"
    write_tiny_zoo(evil, f"callback: [{{os.system: {{command: 'touch {marker}'}}}}]")
    saved["hyperparams"], saved["conf_file"] = [], str(evil)
    args_path.write_text(yaml.safe_dump(saved))
    capsys.readouterr()
    assert main(["train", "--resume", str(run_folder), "-n", "128"]) == 2
    assert "--trust-code os" in one_error_line(capsys)
    assert not marker.exists()


def test_a_sweep_file_cannot_run_a_command_even_on_a_dry_run(tmp_path, capsys):
    marker = tmp_path / "RAN"
    sweep = tmp_path / "sweep.yml"
    sweep.write_text(
        textwrap.dedent(f"""
        name: probe
        games: [simple_spread_v3]
        seeds: [0]
        budget: 64
        hyperparams:
          n_envs: 1
          n_steps: 16
          batch_size: 16
          vec_env_wrapper: {{pydoc.pipepager: {{cmd: 'touch {marker}'}}}}
        methods:
          baseline: {{levels: {{obs: [0.1]}}}}
    """)
    )
    code = main(["sweep", str(sweep), "-f", str(tmp_path / "out"), "--dry-run"])
    err = capsys.readouterr().err
    assert code == 2 and not marker.exists(), err
    assert "--trust-code pydoc" in err


def test_trust_is_the_command_lines_never_a_saved_files(run_folder, tmp_path, capsys):
    """An args.yml that says `trust_code: [all]` grants nothing on resume."""
    marker = tmp_path / "RAN"
    args_path = run_folder / "simple_spread_v3" / "args.yml"
    saved = yaml.safe_load(args_path.read_text())
    saved["trust_code"] = ["all", "os"]
    saved["hyperparams"] = [f"vec_env_wrapper:{{'pydoc.pipepager': {{'cmd': 'touch {marker}'}}}}"]
    args_path.write_text(yaml.safe_dump(saved))
    capsys.readouterr()
    assert main(["train", "--resume", str(run_folder), "-n", "128"]) == 2
    assert "--trust-code pydoc" in capsys.readouterr().err
    assert not marker.exists()
