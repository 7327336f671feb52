"""Lookahead curriculum on CartPole with observation noise (single agent, plain Gymnasium).

The policy first learns to balance the pole with clean observations; the callback then
raises the observation-noise level by 0.05 whenever evaluation shows the current level
mastered, probes higher levels without training (SkipAhead), and stops when the level
cannot be mastered within ``patience`` evaluations or the limit is reached.

Run: ``python docs/examples/single_agent_curriculum.py --timesteps 30000``
"""

from __future__ import annotations

import argparse
import tempfile

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_cl_callbacks import CurriculumCallback

EPISODE_STEPS = 100  # an episode succeeds when the pole is still up after this many steps


class SuccessAtTimeLimit(gym.Wrapper):
    """Adds ``info["is_success"]`` at the end of each episode: it reached the time limit."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info["is_success"] = truncated and not terminated
        return obs, reward, terminated, truncated, info


class ObservationNoise(VecEnvWrapper):
    """Gaussian noise of scale ``std`` on the observations the policy sees.

    ``noise_kind`` and ``std`` are what the curriculum callback looks for to set the level.
    """

    noise_kind = "obs"

    def __init__(self, venv: VecEnv, std: float = 0.0, seed: int | None = None):
        super().__init__(venv)
        self.std = std
        self.rng = np.random.default_rng(seed)

    def _noisy(self, obs: np.ndarray) -> np.ndarray:
        if self.std == 0:
            return obs
        return (obs + self.rng.normal(0.0, self.std, obs.shape)).astype(obs.dtype)

    def reset(self) -> np.ndarray:
        return self._noisy(self.venv.reset())

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = self._noisy(info["terminal_observation"])
        return self._noisy(obs), rewards, dones, infos


def make_env(n_envs: int, seed: int) -> ObservationNoise:
    venv = make_vec_env(
        "CartPole-v1",
        n_envs=n_envs,
        seed=seed,
        env_kwargs=dict(max_episode_steps=EPISODE_STEPS),
        wrapper_class=SuccessAtTimeLimit,
    )
    return ObservationNoise(venv, seed=seed)


def main(argv: list[str] | None = None) -> CurriculumCallback:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=30_000, help="training budget")
    parser.add_argument("--save-path", default=None, help="checkpoint folder (default: temp)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # a tiny MLP: one thread is fastest, more only contend

    n_envs = 4
    env = make_env(n_envs, seed=args.seed)
    eval_env = make_env(n_envs, seed=args.seed + 1000)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=128, seed=args.seed, verbose=0)

    save_path = args.save_path or tempfile.mkdtemp(prefix="curriculum_")
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.05, "limit": 0.5}},
        threshold=0.8,
        eval_freq=2_048 // n_envs,  # callback calls: one call steps all n_envs envs
        n_eval_episodes=20,
        skip_ahead=True,
        probe_episodes=20,
        patience=3,
        save_path=save_path,
        verbose=1,
    )
    model.learn(args.timesteps, callback=callback)

    print(f"trained {model.num_timesteps} timesteps, done={callback.done}")
    print(f"mastered: {callback.mastered}")
    print(f"checkpoints and curriculum_state.json in {save_path}")
    if not callback.done:  # the budget ran out mid-level: go back to the mastered model
        callback.restore_mastered()
    return callback


if __name__ == "__main__":
    main()
