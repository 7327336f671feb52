"""Policies of the plugin: SB3's actor-critic with a centralized critic (MAPPO-style).

:class:`CentralCriticPolicy` is SB3's ``ActorCriticPolicy`` whose actor reads the first
``actor_dim`` observation columns (the agent's own, possibly noisy, observation) and whose
critic reads the rest (the global state :class:`~sb3_robust_cl.envs.central_state.VecCentralState`
appends). Acting (``predict``, evaluation, ``enjoy``) goes through the actor alone; the
critic only shapes training. It is still SB3's PPO: the loss, the rollout buffer and
``model.save``/``load`` are SB3's; the project loads its weights without unpickling
(``run.models.load_model`` rebuilds the policy from the run's config).
"""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from torch import nn

__all__ = ["CentralCriticPolicy", "SplitMlpExtractor", "central_critic_kwargs"]


class SplitMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` with the actor on the first ``actor_dim`` feature columns and the
    critic on the others (same ``net_arch`` vocabulary: a list, or ``dict(pi=..., vf=...)``)."""

    def __init__(
        self,
        feature_dim: int,
        actor_dim: int,
        net_arch: list[int] | dict[str, list[int]],
        activation_fn: type[nn.Module],
        device: th.device | str = "auto",
    ) -> None:
        super().__init__()
        if not 0 < actor_dim < feature_dim:
            raise ValueError(
                f"`actor_dim` must be in (0, {feature_dim}) for {feature_dim} observation "
                f"columns, got {actor_dim!r}: build the env with central_state=True"
            )
        self.actor_dim = int(actor_dim)
        actor = MlpExtractor(self.actor_dim, net_arch, activation_fn, device)
        critic = MlpExtractor(feature_dim - self.actor_dim, net_arch, activation_fn, device)
        self.policy_net, self.latent_dim_pi = actor.policy_net, actor.latent_dim_pi
        self.value_net, self.latent_dim_vf = critic.value_net, critic.latent_dim_vf

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., : self.actor_dim])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features[..., self.actor_dim :])


class CentralCriticPolicy(ActorCriticPolicy):
    """An actor on the agent's own observation, a critic on the global state.

    :param actor_dim: how many leading observation columns are the agent's own (the env's
        ``actor_dim``; :func:`central_critic_kwargs` reads it).

    The other parameters are ``ActorCriticPolicy``'s; the features extractor must keep the
    columns in place (the default ``FlattenExtractor`` on a flat ``Box``).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any,
        *args: Any,
        actor_dim: int,
        **kwargs: Any,
    ) -> None:
        if isinstance(actor_dim, bool) or not isinstance(actor_dim, int):
            raise ValueError(f"`actor_dim` must be an integer, got {actor_dim!r}")
        if kwargs.get("share_features_extractor") is False:
            raise ValueError(
                "CentralCriticPolicy splits one flat observation itself: leave "
                "share_features_extractor at True"
            )
        self.actor_dim = actor_dim
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = SplitMlpExtractor(
            self.features_dim, self.actor_dim, self.net_arch, self.activation_fn, self.device
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "actor_dim": self.actor_dim}


def central_critic_kwargs(env: Any, **policy_kwargs: Any) -> dict[str, Any]:
    """``policy_kwargs`` for :class:`CentralCriticPolicy` on ``env`` (built with
    ``central_state=True``, possibly wrapped, e.g. in ``VecNormalize``)."""
    actor_dim = getattr(env, "actor_dim", None)
    if actor_dim is None:
        raise ValueError("the env has no central state: build it with central_state=True")
    width = actor_dim + getattr(env, "state_dim", 0)
    shape = getattr(env.observation_space, "shape", None)
    if shape != (width,):
        # a wrapper above the state changed the rows (e.g. VecFrameStack): the actor's first
        # columns would no longer be the agent's own current observation
        raise ValueError(
            f"the central state's rows are {width} wide ({actor_dim} the actor's, the rest the "
            f"critic's), but the env's observations have shape {shape}: a wrapper above it "
            "changed them (e.g. a frame stack); leave it out, or use critic: local"
        )
    return {**policy_kwargs, "actor_dim": int(actor_dim)}
