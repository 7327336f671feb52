"""The centralized critic: the critic reads every agent's true observation, the actor its own
(possibly noisy) one; saved and loaded without unpickling; acting uses the actor alone."""

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import sb3_robust_cl
from sb3_robust_cl.envs.central_state import VecCentralState
from sb3_robust_cl.policies import CentralCriticPolicy, central_critic_kwargs

GAMES = [("simple_spread_v3", 3), ("simple_push_v3", 2), ("simple_adversary_v3", 3)]


def make(game, noise=None, **kwargs):
    kwargs = {"seed": 4, "max_cycles": 6, "noise": noise or {}, **kwargs}
    return sb3_robust_cl.make_vec_env(game, 2, **kwargs)


@pytest.mark.parametrize("game, n_agents", GAMES)
@pytest.mark.parametrize("backend", ["batched", "pettingzoo"])
def test_the_state_is_every_agents_true_view_and_noise_stays_out(game, n_agents, backend):
    noisy = make(game, {"obs": 0.5}, central_state=True, backend=backend)
    plain = make(game, backend=backend)  # same seed, no noise, no state
    d = plain.observation_space.shape[0]
    assert noisy.actor_dim == d and noisy.observation_space.shape == (d + n_agents * d + n_agents,)
    obs, true = noisy.reset(), plain.reset()
    rng = np.random.default_rng(0)
    for step in range(8):  # through one episode end (max_cycles 6)
        own, state, ids = obs[:, :d], obs[:, d : d + n_agents * d], obs[:, d + n_agents * d :]
        joint = true.reshape(2, n_agents * d)
        assert np.array_equal(state, np.repeat(joint, n_agents, axis=0)), step
        assert np.array_equal(ids, np.tile(np.eye(n_agents), (2, 1)))
        assert not np.array_equal(own, true)  # the actor's columns are noisy ...
        assert np.abs(own - true).max() < 2 * 0.5 + 1e-5  # ... truncated-normal at 0.5
        actions = rng.integers(0, 5, noisy.num_envs)
        obs, _, dones, infos = noisy.step(actions)
        true, _, _, true_infos = plain.step(actions)
        for i in np.flatnonzero(dones):
            terminal = infos[i]["terminal_observation"]
            joint_end = np.stack([true_infos[j]["terminal_observation"] for j in range(len(dones))])
            copy = i // n_agents
            expected = joint_end[copy * n_agents : (copy + 1) * n_agents].reshape(-1)
            assert np.array_equal(terminal[d : d + n_agents * d], expected)


def test_a_users_pettingzoo_game_gets_a_state_too():
    from sb3_robust_cl.envs.games.mpe2_versions import import_game

    tag = import_game("simple_tag_v4")
    venv = sb3_robust_cl.make_vec_env(
        lambda: tag.parallel_env(max_cycles=5), 2, seed=1, central_state=True
    )
    d, n = venv.actor_dim, venv.n_agents
    obs = venv.reset()
    assert obs.shape == (2 * n, d + n * d + n)
    assert np.array_equal(obs[:n, d : d + n * d], np.tile(obs[:n, :d].reshape(1, -1), (n, 1)))
    model = PPO(
        CentralCriticPolicy,
        venv,
        n_steps=8,
        batch_size=32,
        n_epochs=1,
        policy_kwargs=central_critic_kwargs(venv, net_arch=[8]),
        seed=0,
        device="cpu",
    )
    model.learn(64)


def test_the_actor_reads_its_own_columns_only_the_critic_the_state():
    venv = make("cn", central_state=True)
    model = PPO(
        CentralCriticPolicy,
        venv,
        n_steps=8,
        policy_kwargs=central_critic_kwargs(venv, net_arch=[16]),
        seed=0,
        device="cpu",
    )
    obs = torch.as_tensor(venv.reset())
    d = venv.actor_dim
    changed_state, changed_own = obs.clone(), obs.clone()
    changed_state[:, d:] += 3.0
    changed_own[:, :d] += 3.0
    policy = model.policy
    with torch.no_grad():
        logits = policy.get_distribution(obs).distribution.logits
        values = policy.predict_values(obs)
        assert torch.equal(logits, policy.get_distribution(changed_state).distribution.logits)
        assert not torch.allclose(logits, policy.get_distribution(changed_own).distribution.logits)
        assert torch.equal(values, policy.predict_values(changed_own))
        assert not torch.allclose(values, policy.predict_values(changed_state))
    first = policy.mlp_extractor.policy_net[0]
    assert first.in_features == d  # the actor's weights: own observation only
    assert policy.mlp_extractor.value_net[0].in_features == venv.state_dim


def test_bad_central_settings_are_refused():
    venv = make("cn")
    with pytest.raises(ValueError, match="central_state=True"):
        central_critic_kwargs(venv)
    with pytest.raises(ValueError, match="actor_dim"):
        PPO(CentralCriticPolicy, venv, policy_kwargs={"actor_dim": 10_000}, device="cpu")
    with pytest.raises(ValueError, match="central_state"):
        sb3_robust_cl.make_vec_env("cn", 1, central_state="yes")
    with pytest.raises(ValueError, match="n_agents"):
        VecCentralState(type("Fake", (), {"num_envs": 3, "observation_space": None})())


def test_zoo_entry_critic_central_trains_saves_and_loads_without_unpickling(tmp_path):
    from sb3_robust_cl.config.zoo import load_config
    from sb3_robust_cl.run.envs import build_env
    from sb3_robust_cl.run.models import load_model
    from sb3_robust_cl.run.training import train

    overrides = {
        "critic": "central",
        "n_envs": 2,
        "n_timesteps": 256,
        "n_steps": 16,
        "batch_size": 48,
        "n_epochs": 1,
        "policy_kwargs": "dict(net_arch=[8])",
    }
    config = load_config("ppo", "cn", hyperparams=overrides, env_kwargs={"max_cycles": 10})
    assert config.critic == "central"
    result = train(config, log_folder=tmp_path, seed=0, eval_freq=0, final_eval_episodes=0)
    assert isinstance(result.model.policy, CentralCriticPolicy)
    env = build_env(config, seed=0, evaluation=True, n_envs=1)
    loaded = load_model(config, result.model_path, env=env)  # no unpickling
    assert isinstance(loaded.policy, CentralCriticPolicy)
    obs = env.reset()
    assert np.array_equal(
        loaded.predict(obs, deterministic=True)[0], result.model.predict(obs, deterministic=True)[0]
    )
    for bad, match in (({"critic": "global"}, "`critic` must be one of local, central"),):
        with pytest.raises(ValueError, match=match):
            load_config("ppo", "cn", hyperparams=bad)
    with pytest.raises(ValueError, match="central_state"):
        load_config("ppo", "cn", env_kwargs={"central_state": True})


def test_the_state_refuses_noise_below_it_and_the_policy_a_reshaped_row():
    """Built by hand over a noisy env, the critic's state would carry the noise; a frame stack
    above it would hand the actor an older frame's columns: both are refused, by name."""
    from stable_baselines3.common.vec_env import VecFrameStack

    with pytest.raises(ValueError, match=r"VecObservationNoise.*central_state=True"):
        VecCentralState(make("simple_spread_v3", {"obs": 0.5}))
    stacked = VecFrameStack(make("simple_spread_v3", central_state=True), 2)
    with pytest.raises(ValueError, match=r"shape \(150,\).*frame stack"):
        central_critic_kwargs(stacked)
    assert central_critic_kwargs(make("simple_spread_v3", central_state=True))["actor_dim"] == 18
