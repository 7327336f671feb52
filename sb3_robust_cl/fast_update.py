"""A faster SB3 update computing the same functions: fused Linear+Tanh layers, action
distributions that skip argument validation, and PyTorch's fused Adam.

On one CPU thread SB3's update spends as much time outside its matrix products as in them:
PyTorch's ``tanh`` costs most of the 128x128 product it follows, autograd's layout makes the
thin first layers' weight gradients slow, ``torch.distributions`` checks its arguments (and
takes a second softmax for the entropy) on every call, and Adam runs a dozen small ops per
parameter. :func:`speed_up` swaps the policy's ``nn.Sequential`` MLPs for
:class:`FusedSequential`, which computes each Linear+Tanh pair with its own backward (the
fastest product layout for each weight gradient): after the product, bias and ``tanh`` in one
compiled pass, and backward tanh's derivative with the bias gradient in another
(:mod:`sb3_robust_cl.tanh_kernels`, numba; without numba ``tanh(x W^T + b) = 2 sigmoid(2 (x
W^T + b)) - 1`` in place on the product). Both are the same function within 3e-7 in float32.
It builds the action distribution with ``validate_args=False`` (SB3 only hands it logits and
actions it made itself; the categorical entropy reuses the normalised logits), keeping one
check, that its parameters hold no NaN, so a diverged policy stops as in plain SB3, and sets Adam's
``fused`` flag (the same update to float rounding; a saved zip's optimizer state carries the
flag, which plain SB3 on torch >= 2.4 runs as it is). Parameters, their names, the optimizer's
parameters, ``model.save``/``load`` and SB3's PPO loss are untouched: a saved model loads into
plain SB3 and acts the same; only the speed differs (``benchmarks/update_speed.py``), and
same-seed runs differ from those of the unfused layers in float rounding.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
)
from torch import nn
from torch.distributions import Categorical, Normal
from torch.torch_version import TorchVersion

from sb3_robust_cl.tanh_kernels import tanh_kernels

__all__ = [
    "FusedSequential",
    "UncheckedCategoricalDistribution",
    "UncheckedDiagGaussianDistribution",
    "linear_tanh",
    "speed_up",
]


def _weight_grad(grad_out: th.Tensor, x: th.Tensor, weight: th.Tensor) -> th.Tensor:
    """``grad_out^T @ x`` in the faster of its two layouts: for a thin first layer (21 inputs,
    128 outputs) ``(x^T @ grad_out)^T`` runs twice as fast as autograd's ``grad_out^T @ x``;
    for a square or narrowing layer the latter is as fast or faster."""
    if weight.shape[1] < weight.shape[0]:
        return (x.t() @ grad_out).t()
    return grad_out.t() @ x


class _LinearTanh(th.autograd.Function):
    """``tanh(x @ weight.T + bias)`` in place on the product, with its own backward."""

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
        kernels = _kernels_for(x, weight, bias)
        if kernels is not None:  # the product, then bias and tanh in one compiled pass
            out = th.mm(x, weight.t())
            kernels[0](out.numpy(), bias.detach().numpy())
        else:  # 2 (x W^T + b) in one product, then tanh(z) = 2 sigmoid(2z) - 1 in place
            out = th.addmm(bias, x, weight.t(), beta=2.0, alpha=2.0)
            out.sigmoid_().mul_(2.0).sub_(1.0)
        ctx.save_for_backward(x, weight, out)
        ctx.kernels = kernels
        return out

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor | None, ...]:
        x, weight, out = ctx.saved_tensors
        grad_b: th.Tensor | None
        # tanh's derivative and the bias gradient in one pass; with create_graph (a gradient
        # of this gradient) PyTorch's differentiable ops
        if ctx.kernels is not None and not th.is_grad_enabled():
            grad = grad.contiguous()
            grad_z, grad_b = th.empty_like(grad), th.empty(out.shape[1], dtype=out.dtype)
            ctx.kernels[1](grad.numpy(), out.numpy(), grad_z.numpy(), grad_b.numpy())
            if not ctx.needs_input_grad[2]:
                grad_b = None
        else:
            grad_z = th.ops.aten.tanh_backward(grad, out)
            grad_b = grad_z.sum(0) if ctx.needs_input_grad[2] else None
        grad_x = grad_z @ weight if ctx.needs_input_grad[0] else None
        grad_w = _weight_grad(grad_z, x, weight) if ctx.needs_input_grad[1] else None
        return grad_x, grad_w, grad_b


def _kernels_for(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> tuple[Any, Any] | None:
    """The compiled kernels (:func:`~sb3_robust_cl.tanh_kernels.tanh_kernels`) where they
    apply (float32 on the CPU, one bias per output), or None: PyTorch's own ops then (which
    also raise PyTorch's error for a bias of the wrong shape)."""
    if x.dtype != th.float32 or bias.dtype != th.float32 or x.device.type != "cpu":
        return None
    if bias.dim() != 1 or weight.dim() != 2 or bias.shape[0] != weight.shape[0]:
        return None
    return tanh_kernels()


def linear_tanh(x: th.Tensor, layer: nn.Linear) -> th.Tensor:
    """``tanh(layer(x))``, fused for a 2-D ``x`` (other shapes go through PyTorch's own ops)."""
    if x.dim() != 2 or layer.bias is None:
        return th.tanh(layer(x))
    return _LinearTanh.apply(x, layer.weight, layer.bias)


class FusedSequential(nn.Sequential):
    """``nn.Sequential`` holding the same modules, running each ``Linear`` + ``Tanh`` pair as
    one fused step (:func:`linear_tanh`); other modules run as they are."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        modules = list(self)
        i = 0
        while i < len(modules):
            module = modules[i]
            if (
                type(module) is nn.Linear
                and i + 1 < len(modules)
                and type(modules[i + 1]) is nn.Tanh
            ):
                x = linear_tanh(x, module)
                i += 2
            else:
                x = module(x)
                i += 1
        return x


def _check_not_nan(values: th.Tensor, name: str, distribution: str) -> None:
    """The one argument check kept: a policy whose weights diverged to NaN stops here, as
    ``torch.distributions``' check (its ``real`` constraint: no NaN; -inf logits are
    allowed) stops it in plain SB3, instead of acting on NaN."""
    if bool(th.isnan(values).any()):
        raise ValueError(
            f"Expected parameter {name} of distribution {distribution} to hold no NaN: the "
            "policy's weights have diverged (try a lower learning rate)"
        )


class UncheckedCategoricalDistribution(CategoricalDistribution):
    """SB3's categorical distribution without ``torch.distributions``' argument checks (but
    the check that its logits hold no NaN)."""

    def proba_distribution(self, action_logits: th.Tensor) -> UncheckedCategoricalDistribution:
        _check_not_nan(action_logits, "logits", "Categorical")
        self.distribution = Categorical(logits=action_logits, validate_args=False)
        return self

    def entropy(self) -> th.Tensor:
        # the distribution's logits are already normalised: exp() is its softmax, cheaper
        log_p = self.distribution.logits.clamp(min=th.finfo(self.distribution.logits.dtype).min)
        return -(log_p.exp() * log_p).sum(-1)


class UncheckedDiagGaussianDistribution(DiagGaussianDistribution):
    """SB3's diagonal Gaussian without ``torch.distributions``' argument checks (but the check
    that its mean and scale hold no NaN)."""

    def proba_distribution(
        self, mean_actions: th.Tensor, log_std: th.Tensor
    ) -> UncheckedDiagGaussianDistribution:
        _check_not_nan(mean_actions, "loc", "Normal")
        _check_not_nan(log_std, "log_std", "Normal")
        action_std = th.ones_like(mean_actions) * log_std.exp()
        self.distribution = Normal(mean_actions, action_std, validate_args=False)
        return self


_UNCHECKED = {
    CategoricalDistribution: UncheckedCategoricalDistribution,
    DiagGaussianDistribution: UncheckedDiagGaussianDistribution,
}


def speed_up(policy: nn.Module) -> int:
    """Speed up the update of ``policy`` (an SB3 policy, or a model: its ``policy``) in place:
    every ``nn.Sequential`` holding a Linear+Tanh pair becomes a :class:`FusedSequential` of
    the same modules, a categorical or diagonal-Gaussian action distribution the unchecked
    one, and an Adam optimizer over float32 CPU parameters PyTorch's fused Adam (the same
    update in one kernel per parameter). Returns how many MLPs were swapped. The state dict's
    keys and the optimizer's parameters stay the same; calling it again changes nothing.
    """
    policy = getattr(policy, "policy", policy)
    if not isinstance(policy, nn.Module):  # not a torch policy (e.g. a scripted one): as it is
        return 0
    action_dist = getattr(policy, "action_dist", None)
    unchecked = _UNCHECKED.get(type(action_dist))
    if unchecked is not None:
        policy.action_dist = unchecked(action_dist.action_dim)
    swapped = 0
    for parent in list(policy.modules()):
        for name, child in list(parent.named_children()):
            kinds = [type(m) for m in child] if type(child) is nn.Sequential else []
            if any(a is nn.Linear and b is nn.Tanh for a, b in zip(kinds, kinds[1:], strict=False)):
                setattr(parent, name, FusedSequential(*child))
                swapped += 1
    _fuse_adam(getattr(policy, "optimizer", None))
    return swapped


def _fuse_adam(optimizer: object) -> None:
    """Switch a plain Adam over float32 CPU parameters to PyTorch's fused Adam (its CPU kernel
    is in torch >= 2.4), as ``Adam(..., fused=True)`` would have built it for these groups; its
    state carries over as it is. An Adam built with ``fused=False``, ``foreach`` or
    ``differentiable`` stays as it is. Only ``param_groups`` change: a group added later
    (``add_param_group``) takes the optimizer's defaults, and ``GradScaler``'s fused path
    (``_step_supports_amp_scaling``, which SB3 never uses) stays off."""
    if type(optimizer) is not th.optim.Adam or TorchVersion(th.__version__) < "2.4":
        return
    groups = optimizer.param_groups
    if any(g.get("fused") is False or g.get("foreach") or g.get("differentiable") for g in groups):
        return
    params = [p for g in groups for p in g["params"]]
    if all(p.device.type == "cpu" and p.dtype == th.float32 for p in params):
        for group in groups:
            group["fused"] = True
