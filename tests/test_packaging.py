"""The built wheel carries what a non-editable install needs: the zoo and sweep files."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_ships_zoo_configs_and_a_plain_install_finds_them(tmp_path):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs the git checkout to know the tracked files")
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.split()
    src = tmp_path / "src"
    for name in files:
        if name.startswith("docs/results/") or not (ROOT / name).is_file():
            continue
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    pip = [sys.executable, "-m", "pip", "-q", "--disable-pip-version-check"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", ".", "-w", str(tmp_path / "dist")],
        cwd=src,
        check=True,
    )
    (wheel,) = (tmp_path / "dist").glob("*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for shipped in ("ppo.yml", "a2c.yml", "sweeps/smoke.yml", "sweeps/paper_cn.yml"):
        assert f"sb3_robust_cl/zoo_configs/{shipped}" in names, shipped
    assert "sb3_cl_callbacks/curriculum.py" in names
    modules = [str(p.relative_to(ROOT)) for p in (ROOT / "sb3_robust_cl").rglob("*.py")]
    assert len(modules) > 40
    missing = sorted(m for m in modules if m not in names)
    assert not missing, missing  # every module of every sub-package ships

    target = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True)
    probe = (
        "import sb3_robust_cl.config.zoo as c; p = c.default_config_path('ppo'); "
        "print(c.__file__); print(p); "
        "print(c.load_config('ppo', 'simple_spread_v3').n_timesteps); "
        "import sb3_robust_cl.envs.games.engine as e; print(e.__file__)"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path,
        env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
        check=True,
        capture_output=True,
        text=True,
    ).stdout.splitlines()
    assert out[0].startswith(str(target)), out  # the installed copy, not the checkout
    assert out[1] == str(target / "sb3_robust_cl" / "zoo_configs" / "ppo.yml")
    assert int(float(out[2])) > 0
    assert out[3].startswith(str(target)), out
