"""The faster update computes what SB3's computes: same outputs, gradients, updates and files."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import CategoricalDistribution
from torch import nn

import sb3_robust_cl
from sb3_robust_cl.fast_update import (
    FusedSequential,
    UncheckedCategoricalDistribution,
    linear_tanh,
    speed_up,
)
from sb3_robust_cl.policies import CentralCriticPolicy, central_critic_kwargs
from sb3_robust_cl.tanh_kernels import tanh_kernels, use_compiled_kernels


def _pair(central: bool, seed: int = 0) -> tuple[PPO, PPO, object]:
    """Two identical PPO models, each on its own copy of one env; the second sped up."""
    models = []
    for _ in range(2):
        env = sb3_robust_cl.make_vec_env("cn", 4, seed=seed, agent_ids=True, central_state=central)
        kwargs: dict = {"net_arch": [32, 32]}
        policy: object = "MlpPolicy"
        if central:
            policy, kwargs = CentralCriticPolicy, central_critic_kwargs(env, **kwargs)
        models.append(
            PPO(policy, env, n_steps=16, batch_size=96, n_epochs=2, policy_kwargs=kwargs, seed=seed)
        )
    assert speed_up(models[1]) == 2  # the actor's and the critic's MLP
    return models[0], models[1], env


def test_linear_tanh_is_tanh_of_the_layer_with_its_gradients():
    torch.manual_seed(0)
    layer = nn.Linear(21, 64)
    x = torch.randn(300, 21, requires_grad=True) * 3
    grad = torch.randn(300, 64)
    plain = torch.tanh(layer(x))
    (px, pw, pb) = torch.autograd.grad(plain, (x, layer.weight, layer.bias), grad)
    fused = linear_tanh(x, layer)
    (fx, fw, fb) = torch.autograd.grad(fused, (x, layer.weight, layer.bias), grad)
    assert torch.allclose(fused, plain, atol=1e-6)
    for a, b in ((fx, px), (fw, pw), (fb, pb)):
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-5)
    assert fused.abs().max() <= 1.0  # saturates exactly like tanh, no overflow
    big = linear_tanh(torch.full((2, 21), 1e4), layer)
    assert torch.isfinite(big).all() and torch.allclose(big.abs(), torch.ones_like(big))
    # other shapes fall back to PyTorch's own ops
    assert torch.allclose(linear_tanh(x[0], layer), torch.tanh(layer(x[0])))


def test_the_compiled_tanh_is_tanh_within_float32_resolution():
    pytest.importorskip("numba")
    forward, backward = tanh_kernels()
    z = np.linspace(-12, 12, 400_001, dtype=np.float32)
    special = np.array([0.0, -0.0, 1e-30, np.inf, -np.inf, np.nan, 7.9, 8.0, -100.0], np.float32)
    out = np.concatenate([z, special])[None, :].copy()
    forward(out, np.zeros(out.shape[1], np.float32))
    exact = np.tanh(np.concatenate([z, special]).astype(np.float64))
    close = np.isfinite(exact)
    assert np.abs(out[0][close] - exact[close]).max() < 3e-7
    assert np.isnan(out[0][~close]).all()  # NaN in, NaN out: a diverged update stays visible
    assert np.nanmax(np.abs(out)) <= 1.0 and out[0, -6] > 0.9999997 and out[0, -5] < -0.9999997
    # the backward: tanh's derivative from the output, the bias gradient its column sums
    rng = np.random.default_rng(0)
    grad = rng.normal(size=(257, 33)).astype(np.float32)
    tanh = np.tanh(rng.normal(size=(257, 33))).astype(np.float32)
    grad_z, grad_bias = np.empty_like(grad), np.full(33, 99.0, np.float32)
    backward(grad, tanh, grad_z, grad_bias)
    assert np.allclose(grad_z, grad * (1 - tanh * tanh), atol=1e-6)
    assert np.allclose(grad_bias, grad_z.sum(0), atol=1e-4)


def test_the_compiled_and_the_pytorch_layers_agree():
    pytest.importorskip("numba")
    torch.manual_seed(1)
    layer = nn.Linear(66, 128)
    x = torch.randn(500, 66, requires_grad=True)
    grad = torch.randn(500, 128)
    results = []
    for compiled in (True, False):
        use_compiled_kernels(compiled)
        try:
            out = linear_tanh(x, layer)
            results.append((out, *torch.autograd.grad(out, (x, layer.weight, layer.bias), grad)))
        finally:
            use_compiled_kernels(True)
    for a, b in zip(*results, strict=True):
        assert torch.allclose(a, b, rtol=1e-4, atol=2e-5)
    assert not torch.equal(results[0][0], results[1][0])  # two computations, not one twice


def test_the_compiled_layer_falls_back_where_the_kernels_do_not_apply():
    torch.manual_seed(2)
    layer = nn.Linear(5, 4)
    x = torch.randn(3, 5, requires_grad=True)
    # a gradient of a gradient (create_graph) goes through PyTorch's differentiable ops
    grads = []
    for compute in (lambda: linear_tanh(x, layer), lambda: torch.tanh(layer(x))):
        (g,) = torch.autograd.grad(compute().pow(2).sum(), x, create_graph=True)
        grads.append(torch.autograd.grad(g.sum(), x)[0])
    assert torch.allclose(grads[0], grads[1], atol=1e-5)
    # a bias that is not one per output is PyTorch's error, never a read past its end
    layer.bias = nn.Parameter(torch.randn(3))
    with pytest.raises(RuntimeError):
        linear_tanh(x, layer)
    with pytest.raises(ValueError, match="True or False"):
        use_compiled_kernels("no")


def test_speed_up_leaves_an_adam_built_unfused_as_it_is():
    _, fast, _ = _pair(central=False)
    policy = fast.policy
    policy.optimizer = torch.optim.Adam(policy.parameters(), fused=False)
    speed_up(fast)
    assert policy.optimizer.param_groups[0]["fused"] is False


def test_speed_up_keeps_parameters_names_and_optimizer_and_is_idempotent():
    plain, fast, _ = _pair(central=True)
    assert isinstance(fast.policy.mlp_extractor.policy_net, FusedSequential)
    assert isinstance(fast.policy.action_dist, UncheckedCategoricalDistribution)
    assert list(fast.policy.state_dict()) == list(plain.policy.state_dict())
    for (name, a), b in zip(fast.policy.state_dict().items(), plain.policy.state_dict().values()):
        assert torch.equal(a, b), name  # the same draw: speeding up consumed no randomness
    optimized = {id(p) for group in fast.policy.optimizer.param_groups for p in group["params"]}
    assert optimized == {id(p) for p in fast.policy.parameters()}
    assert all(group["fused"] for group in fast.policy.optimizer.param_groups)
    assert not any(group["fused"] for group in plain.policy.optimizer.param_groups)
    assert speed_up(fast) == 0
    relu = nn.Sequential(nn.Linear(3, 4), nn.ReLU())
    holder = nn.Module()
    holder.net = relu
    assert speed_up(holder) == 0 and holder.net is relu


@pytest.mark.parametrize("central", [False, True])
def test_sped_up_model_evaluates_and_trains_like_sb3(central):
    plain, fast, env = _pair(central)
    obs = torch.as_tensor(
        np.random.default_rng(0).normal(size=(64, env.observation_space.shape[0]))
    )
    obs = obs.float()
    actions = torch.as_tensor(np.random.default_rng(1).integers(0, 5, 64))
    for model in (plain, fast):
        model.policy.set_training_mode(False)
    with torch.no_grad():
        a = plain.policy.evaluate_actions(obs, actions)
        b = fast.policy.evaluate_actions(obs, actions)
    for x, y in zip(a, b):
        assert torch.allclose(x, y, atol=1e-5)
    # the same rollouts and updates: the two differ by float rounding only, a tiny part of
    # how far training moved the parameters
    initial = {k: v.clone() for k, v in plain.policy.state_dict().items()}
    for model in (plain, fast):
        model.set_random_seed(0)
        model.learn(192)
    assert plain.num_timesteps == fast.num_timesteps == 192
    for name, x in fast.policy.state_dict().items():
        y = plain.policy.state_dict()[name]
        moved = (y - initial[name]).abs().max()
        assert moved > 1e-4, name
        assert (x - y).abs().max() < 0.01 * moved, name


def test_entropy_of_a_degenerate_categorical_is_finite_like_sb3():
    logits = torch.tensor([[0.0, -float("inf"), 1.0, 2.0, -float("inf")], [5.0, 0, 0, 0, 0]])
    plain = CategoricalDistribution(5).proba_distribution(logits)
    fast = UncheckedCategoricalDistribution(5).proba_distribution(logits)
    assert torch.allclose(fast.entropy(), plain.entropy())
    assert torch.isfinite(fast.entropy()).all()
    actions = torch.tensor([2, 0])
    assert torch.allclose(fast.log_prob(actions), plain.log_prob(actions))


def test_a_sped_up_model_saves_and_loads_into_plain_sb3(tmp_path):
    _, fast, env = _pair(central=False)
    fast.learn(192)
    fast.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    assert not isinstance(loaded.policy.mlp_extractor.policy_net, FusedSequential)
    obs = env.reset()
    fast_actions, _ = fast.predict(obs, deterministic=True)
    plain_actions, _ = loaded.predict(obs, deterministic=True)
    assert np.array_equal(fast_actions, plain_actions)


def test_speed_up_leaves_what_is_not_a_torch_policy_alone():
    class Scripted:
        def predict(self, obs, deterministic=True):
            return obs, None

    assert speed_up(Scripted()) == 0


@pytest.mark.parametrize("continuous", [False, True])
def test_a_diverged_policy_stops_as_in_plain_sb3(continuous):
    # the argument checks are skipped for speed, but not the one that stops a NaN policy
    env_id = "Pendulum-v1" if continuous else "CartPole-v1"
    for fast in (False, True):
        model = PPO("MlpPolicy", env_id, n_steps=32, batch_size=32, seed=0, device="cpu")
        if fast:
            speed_up(model)
        with torch.no_grad():
            model.policy.action_net.weight[0, 0] = float("nan")
        with pytest.raises(ValueError, match="Expected parameter"):
            model.predict(model.observation_space.sample()[None])


def test_starting_from_a_plain_sb3_zip_keeps_the_fused_adam(tmp_path):
    from sb3_robust_cl.run.training import _start_from

    plain, fast, env = _pair(central=False)
    plain.save(tmp_path / "plain.zip")  # its optimizer groups hold no `fused`
    assert fast.policy.optimizer.param_groups[0]["fused"] is True
    _start_from(fast, env, tmp_path / "plain.zip", "simple_spread_v3")
    assert fast.policy.optimizer.param_groups[0]["fused"] is True
    assert isinstance(fast.policy.mlp_extractor.policy_net, FusedSequential)
