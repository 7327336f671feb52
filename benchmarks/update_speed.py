"""PPO's update against the machine's matmul rate, in one run (one torch thread).

    python benchmarks/update_speed.py                       # the shipped navigation entry
    python benchmarks/update_speed.py --hyperparams critic:local
    python benchmarks/update_speed.py --env simple_push_v3 --rounds 5

Builds the shipped ``ppo.yml`` entry's model (the centralized critic's extra inputs included),
fills its rollout buffer with one real rollout, and measures on the same minibatches:

- **the matmul rate**: (a) the machine's single-thread rate at the update's main shape (the
  minibatch times a hidden layer, e.g. 6144x128 @ 128x128, forward layout), and (b) every
  matrix product the update really does, recorded from one minibatch's forward and backward
  and replayed alone with the same shapes and layouts: the time the update would take if it
  did nothing but its matmuls;
- **a bare PyTorch loop of the same loss** (the policy's layers, PPO's clipped loss, value
  loss, entropy, Adam, gradient clipping, 10 epochs of shuffled minibatches; ``--compile``
  also times it under ``torch.compile``);
- with ``--by-product``, each product shape's mean inside one update (``torch.profiler``)
  against the same product replayed alone: which products lose the rate;
- **SB3's update** (``model.train()``) as the project builds the model, and, with
  ``--compare``, the same model without :func:`sb3_robust_cl.fast_update.speed_up`, and with
  ``--no-kernels``, sped up but without the compiled kernels of
  :mod:`sb3_robust_cl.tanh_kernels`.

Prints agent-steps/s and GFLOP/s of each and the update's fraction of (a) and of (b)
(target: SB3's update at >= 60% of (a)). Medians of ``--rounds`` alternated measurements, in
CPU seconds of this process (``time.process_time``: one torch thread, so other work on the
machine shifts them little; an idle machine gives the same numbers in wall seconds).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch.utils._python_dispatch import TorchDispatchMode

from sb3_robust_cl.commands.arguments import key_values
from sb3_robust_cl.config.zoo import load_config
from sb3_robust_cl.run.envs import build_env
from sb3_robust_cl.run.models import build_model
from sb3_robust_cl.tanh_kernels import use_compiled_kernels

MATMULS = {torch.ops.aten.mm.default, torch.ops.aten.addmm.default}


class _RecordMatmuls(TorchDispatchMode):
    """Records every matrix product (its operands' shapes and strides) dispatched inside."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple[Any, list[tuple[tuple[int, ...], tuple[int, ...]]]]] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # noqa: ANN001
        if func in MATMULS:
            tensors = [a for a in args if isinstance(a, torch.Tensor)]
            self.calls.append((func, [(tuple(t.shape), tuple(t.stride())) for t in tensors]))
        return func(*args, **(kwargs or {}))


def _flops(func: Any, operands: list[tuple[tuple[int, ...], tuple[int, ...]]]) -> int:
    left, right = operands[-2][0], operands[-1][0]
    return 2 * left[0] * left[1] * right[1]


def _seconds(fn: Callable[[], Any], repeats: int) -> float:
    fn()
    start = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - start) / repeats


def _replay(calls: list, repeats: int) -> float:
    """Seconds of all recorded matmuls, each alone with its shapes and layouts."""
    total = 0.0
    for func, operands in calls:
        tensors = [
            torch.randn(
                1 + sum((n - 1) * s for n, s in zip(shape, stride, strict=True))
            ).as_strided(shape, stride)
            for shape, stride in operands
        ]
        total += _seconds(lambda func=func, tensors=tensors: func(*tensors), repeats)
    return total


def _model(args: argparse.Namespace, fast: bool = True) -> Any:
    config = load_config("ppo", args.env, hyperparams=key_values(args.hyperparams, "--hyperparams"))
    env = build_env(config, seed=0)
    model = build_model(config, env, seed=0, fast_update=fast)
    model._setup_learn(10**9, callback=None)
    model.collect_rollouts(
        model.env, model._init_callback(None), model.rollout_buffer, model.n_steps
    )
    model.train()  # the first update's one-off costs (allocator, lazy init) stay out
    return model


def _minibatch_matmuls(model: Any) -> list:
    """The matmuls of one minibatch's forward and backward, as SB3's update runs them."""
    data = next(model.rollout_buffer.get(model.batch_size))
    recorder = _RecordMatmuls()
    with recorder:
        values, log_prob, entropy = model.policy.evaluate_actions(
            data.observations, data.actions.long().flatten()
        )
        (values.sum() + log_prob.sum() + entropy.sum()).backward()
    model.policy.optimizer.zero_grad()
    return recorder.calls


def _bare_loop(model: Any, compiled: bool) -> Callable[[], None]:
    """A plain PyTorch PPO update on the same layers and rollout (no SB3 in the loop)."""
    policy = model.policy
    buffer = model.rollout_buffer
    n = buffer.buffer_size * buffer.n_envs

    def flat(array: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(array.swapaxes(0, 1).reshape(n, -1).copy()).float()

    obs, actions = flat(buffer.observations), flat(buffer.actions).long().flatten()
    old_log_prob, advantages = flat(buffer.log_probs).flatten(), flat(buffer.advantages).flatten()
    returns = flat(buffer.returns).flatten()
    actor = policy.mlp_extractor.forward_actor
    critic = policy.mlp_extractor.forward_critic
    params = list(policy.parameters())
    optimizer = torch.optim.Adam(params, lr=3e-4, eps=1e-5)
    clip, ent_coef, vf_coef = 0.2, float(model.ent_coef), float(model.vf_coef)

    def loss_fn(o, a, old, adv, ret):  # noqa: ANN001, ANN202
        logits = policy.action_net(actor(o))
        value = policy.value_net(critic(o)).flatten()
        log_probs = F.log_softmax(logits, dim=-1)
        log_prob = log_probs.gather(1, a[:, None]).flatten()
        entropy = -(log_probs.exp() * log_probs).sum(-1)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        ratio = torch.exp(log_prob - old)
        policy_loss = -torch.min(adv * ratio, adv * ratio.clamp(1 - clip, 1 + clip)).mean()
        return policy_loss - ent_coef * entropy.mean() + vf_coef * F.mse_loss(ret, value)

    step = torch.compile(loss_fn) if compiled else loss_fn
    generator = torch.Generator().manual_seed(0)

    def update() -> None:
        for _ in range(model.n_epochs):
            order = torch.randperm(n, generator=generator)
            for start in range(0, n, model.batch_size):
                idx = order[start : start + model.batch_size]
                loss = step(
                    obs[idx], actions[idx], old_log_prob[idx], advantages[idx], returns[idx]
                )
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(params, 0.5)
                optimizer.step()

    return update


def _without_kernels(update: Callable[[], None]) -> Callable[[], None]:
    """``update`` with the fused layers on PyTorch's ops instead of the compiled kernels."""

    def run() -> None:
        use_compiled_kernels(False)
        try:
            update()
        finally:
            use_compiled_kernels(True)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="simple_spread_v3")
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY:VALUE")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--compile", action="store_true", help="also time the loop compiled")
    parser.add_argument("--compare", action="store_true", help="also SB3's update unaccelerated")
    parser.add_argument(
        "--no-kernels", action="store_true", help="also the sped-up update without numba's kernels"
    )
    parser.add_argument(
        "--by-product",
        action="store_true",
        help="also each product's mean inside one update (torch.profiler) against it alone",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)

    model = _model(args)
    buffer = model.rollout_buffer
    samples = buffer.buffer_size * buffer.n_envs
    minibatches = model.n_epochs * -(-samples // model.batch_size)
    calls = _minibatch_matmuls(model)
    flops = sum(_flops(*c) for c in calls) * minibatches
    hidden = max(m.out_features for m in model.policy.modules() if isinstance(m, torch.nn.Linear))
    x, w = torch.randn(model.batch_size, hidden), torch.randn(hidden, hidden)

    timings: dict[str, Callable[[], None]] = {
        "SB3 update": model.train,
        "bare loop": _bare_loop(_model(args, fast=False), compiled=False),
    }
    if args.compile:
        timings["bare loop, compiled"] = _bare_loop(_model(args, fast=False), compiled=True)
    if args.compare:
        timings["SB3 update, not sped up"] = _model(args, fast=False).train
    if args.no_kernels:
        timings["SB3 update, no kernels"] = _without_kernels(_model(args).train)
    for fn in timings.values():
        fn()  # warm-up (compilation included)
    times: dict[str, list[float]] = {name: [] for name in timings}
    peak, replay = [], []
    for r in range(args.rounds):
        peak.append(2 * x.shape[0] * hidden * hidden / _seconds(lambda: x @ w, 100))
        replay.append(_replay(calls, 10) * minibatches)
        for name in list(timings)[:: 1 if r % 2 == 0 else -1]:
            times[name].append(_seconds(timings[name], 1))
    peak_rate, replay_s = float(np.max(peak)), float(np.median(replay))  # (a): the best round
    print(
        f"{args.env} {' '.join(args.hyperparams)}: {samples:,} agent-steps per update, "
        f"{minibatches} minibatches of {model.batch_size}, {len(calls)} matmuls each, "
        f"{flops / samples / 1e6:.2f} MFLOP per agent-step (medians of {args.rounds})"
    )
    print(f"(a) matmul {x.shape[0]}x{hidden} @ {hidden}x{hidden}: {peak_rate / 1e9:6.1f} GFLOP/s")
    print(
        f"(b) the update's own matmuls, alone: {replay_s:6.3f} s  "
        f"{flops / replay_s / 1e9:6.1f} GFLOP/s  {flops / replay_s / peak_rate:6.1%} of (a)"
    )
    for name, values in times.items():
        seconds = float(np.median(values))
        rate = flops / seconds
        print(
            f"    {name:24s} {seconds:6.3f} s  {samples / seconds:>8,.0f} agent-steps/s  "
            f"{rate / 1e9:5.1f} GFLOP/s  {rate / peak_rate:6.1%} of (a)  "
            f"{replay_s / seconds:6.1%} of (b)"
        )

    if args.by_product:
        _print_by_product(model, calls)


def _print_by_product(model: Any, calls: list) -> None:
    """Each product shape's mean time inside one update (``torch.profiler``) and replayed alone
    (warm operands): where the update loses the multiplier's rate."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        model.train()
    inside: dict[tuple, tuple[int, float]] = {}
    for event in prof.key_averages(group_by_input_shape=True):
        if event.key in ("aten::mm", "aten::addmm"):
            shapes = tuple(tuple(s) for s in event.input_shapes if len(s) == 2)
            inside[shapes] = (event.count, event.self_cpu_time_total / event.count)
    alone: dict[tuple, list[float]] = {}
    for func, operands in calls:
        shapes = tuple(shape for shape, _ in operands if len(shape) == 2)
        alone.setdefault(shapes, []).append(_replay([(func, operands)], 20) * 1e6)
    print("product                          calls   inside the update   alone")
    for shapes, (count, mean_us) in sorted(inside.items(), key=lambda kv: -kv[1][0] * kv[1][1]):
        name = " @ ".join("x".join(map(str, shape)) for shape in shapes)
        replayed = alone.get(shapes, [])
        spread = f"{min(replayed) / 1000:.2f}-{max(replayed) / 1000:.2f} ms" if replayed else "-"
        print(f"{name:32s} {count:5d}   {mean_us / 1000:8.2f} ms         {spread}")


if __name__ == "__main__":
    main()
