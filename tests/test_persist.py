"""sb3_cl_callbacks.persist and PeriodicCheckpointCallback: atomic files, statistics without
pickle, weights without code, saves by agent-steps and by wall time."""

import io
import os
import pickle
import zipfile

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_cl_callbacks import PeriodicCheckpointCallback
from sb3_cl_callbacks.persist import (
    atomic_write_bytes,
    load_vecnormalize,
    load_weights,
    read_vecnormalize,
    read_zip_data,
    remove_stale_temp_files,
    save_model,
    save_vecnormalize,
)


class Touch:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def tiny_model(env=None):
    env = env or make_vec_env("CartPole-v1", n_envs=2, seed=0)
    return PPO(
        "MlpPolicy",
        env,
        n_steps=16,
        batch_size=32,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [8]},
    )


def test_atomic_write_replaces_whole_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "sub" / "file.bin"
    atomic_write_bytes(path, b"old")
    inode = path.stat().st_ino
    with open(path, "rb") as reader:  # a reader that opened the old file ...
        atomic_write_bytes(path, b"new")
        assert reader.read() == b"old"  # ... still sees the old file whole (not rewritten in place)
    assert path.read_bytes() == b"new"
    assert path.stat().st_ino != inode  # a new file renamed over the old one
    assert sorted(p.name for p in path.parent.iterdir()) == ["file.bin"]


def test_a_link_planted_at_the_temporary_name_is_not_written_through(tmp_path):
    # the temporary name is predictable (.<name>.<pid>.tmp): a link there must not send the
    # write to its target outside the folder
    folder, victim = tmp_path / "run", tmp_path / "VICTIM.txt"
    folder.mkdir()
    victim.write_text("keep me")
    (folder / f".evaluation.csv.{os.getpid()}.tmp").symlink_to(victim)
    atomic_write_bytes(folder / "evaluation.csv", b"rows")
    assert victim.read_text() == "keep me"
    assert not (folder / "evaluation.csv").is_symlink()
    assert (folder / "evaluation.csv").read_bytes() == b"rows"
    assert sorted(p.name for p in folder.iterdir()) == ["evaluation.csv"]


def test_stale_temporary_files_of_dead_writers_are_removed_not_live_ones(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    (tmp_path / f".a.zip.{dead}.tmp").write_bytes(b"half")
    live = tmp_path / f".b.zip.{os.getppid()}.tmp"  # our parent is alive
    live.write_bytes(b"being written")
    (tmp_path / "keep.tmp").write_bytes(b"not ours")
    assert remove_stale_temp_files(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [live.name, "keep.tmp"]


def test_model_zip_is_written_atomically_and_read_without_unpickling(tmp_path):
    model = tiny_model()
    path = save_model(model, tmp_path / "m.zip")
    assert read_zip_data(path)["num_timesteps"] == 0
    weights = load_weights(path)
    assert set(weights) == {"policy", "policy.optimizer"}
    model.set_parameters(weights, exact_match=True)


def test_weights_with_a_pickled_object_are_refused_without_running_it(tmp_path):
    marker = tmp_path / "marker"
    path = save_model(tiny_model(), tmp_path / "m.zip")
    buffer = io.BytesIO()
    torch.save({"x": Touch(marker)}, buffer)
    with zipfile.ZipFile(path) as archive:
        members = {n: archive.read(n) for n in archive.namelist()}
    members["policy.pth"] = buffer.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(ValueError, match="more than weights"):
        load_weights(path)
    assert not marker.exists()


def test_vecnormalize_statistics_round_trip_as_plain_arrays(tmp_path):
    env = VecNormalize(make_vec_env("CartPole-v1", n_envs=2, seed=0))
    env.reset()
    for _ in range(20):
        env.step(np.array([env.action_space.sample() for _ in range(2)]))
    path = save_vecnormalize(env, tmp_path / "s_vecnormalize.npz", num_timesteps=40)
    obs_rms, ret_rms, steps = read_vecnormalize(path)
    assert steps == 40
    np.testing.assert_array_equal(obs_rms.mean, env.obs_rms.mean)
    np.testing.assert_array_equal(ret_rms.var, env.ret_rms.var)
    fresh = VecNormalize(make_vec_env("CartPole-v1", n_envs=2, seed=1))
    load_vecnormalize(path, fresh)
    assert fresh.obs_rms.count == env.obs_rms.count
    with np.load(path, allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


def test_statistics_holding_an_object_array_are_refused(tmp_path):
    marker = tmp_path / "marker"
    path = tmp_path / "s.npz"
    np.savez(
        path,
        format=np.array("sb3-vecnormalize-stats-1"),
        obs_rms_mean=np.array([Touch(marker)], dtype=object),
    )
    with pytest.raises(ValueError, match="plain arrays only"):
        read_vecnormalize(path)
    assert not marker.exists()
    (tmp_path / "p.npz").write_bytes(pickle.dumps(Touch(marker)))
    with pytest.raises(ValueError, match="cannot read"):
        read_vecnormalize(tmp_path / "p.npz")
    assert not marker.exists()


def test_periodic_checkpoints_by_agent_steps_and_by_wall_time(tmp_path):
    model = tiny_model()  # 2 envs x 16 steps: 32 agent-steps a rollout
    saver = PeriodicCheckpointCallback(tmp_path / "m.zip", save_freq=64, save_seconds=0)
    model.learn(320, callback=saver)
    assert saver.n_saves == 1 + 320 // 64 - 1  # at start, then every 64 (not after the last update)
    assert read_zip_data(tmp_path / "m.zip")["num_timesteps"] == saver.last_saved_timesteps
    by_time = PeriodicCheckpointCallback(tmp_path / "t.zip", save_freq=-1, save_seconds=1e-9)
    tiny_model().learn(96, callback=by_time)
    assert by_time.n_saves == 1 + 3  # at start, and at each of the 3 rollout starts
    with pytest.raises(ValueError, match="save_freq"):
        PeriodicCheckpointCallback(tmp_path / "x.zip", save_freq=1.5)
