"""Transition-dynamics uncertainty: each episode, every perturbed agent's mass and control
gain are ``(1 + x) * p`` with ``x = TN(0, delta)``; the game moves by the changed physics."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = ["VecDynamicsNoise"]


class VecDynamicsNoise(VecNoiseWrapper):
    """Draw new physical parameters for the masked agents at every episode start.

    The two parameters are the ones mpe2 gives an agent that change how its action becomes
    motion: its **mass** (``agent.initial_mass``, 1; the velocity changes by
    ``force / mass * dt``, so mass also changes how far contacts push the agent) and its
    **control gain** (``agent.accel``, mpe2's action sensitivity, 5 when unset; the action
    force is ``gain * (a2 - a1, a4 - a3)``). Each is multiplied by its own ``1 + x``, ``x``
    drawn from the truncated normal at the copy's level, per game copy and per agent, and held
    for the whole episode. A multiplier never goes below ``floor`` (``1 + x`` is clipped
    there), so mass and gain stay positive; at truncate 2 the floor is reached only from
    level ``(1 - floor) / 2 = 0.45`` on.

    The multipliers live in the batched engine's ``mass_scale`` and ``gain_scale`` arrays
    (shape ``(n_copies, n_agents)``); :attr:`multipliers` reads them. At level 0 they are
    exactly 1 and the game is mpe2's, value for value. Observations, rewards and actions pass
    through unchanged: only the world's motion differs.

    Example::

        venv = make_vec_env("simple_spread_v3", 4, noise={"dynamics": 0.2}, seed=0)
        (dynamics,) = find_noise_wrappers(venv, "dynamics")
        venv.reset()
        dynamics.multipliers[0]  # (3 agents, 2): mass and gain factors of copy 0
        dynamics.std = 0.3  # the episodes that start from now on draw at 0.3

    :param venv: a venv whose ``unwrapped`` is the batched backend's env (it has ``engine``).
    :param std: sigma ``delta`` of ``x`` (a fraction: 0.2 is about 20 % per parameter).
    :param floor: the lowest multiplier, in ``(0, 1]``.
        Other parameters as in :class:`~sb3_robust_cl.noise.wrappers.base.VecNoiseWrapper`.
    """

    noise_kind: ClassVar[str] = "dynamics"
    _seed_offset: ClassVar[int] = 4
    #: the physical parameters, in the order of :attr:`multipliers`' last axis
    parameters: ClassVar[tuple[str, ...]] = ("mass", "gain")

    def __init__(self, venv: Any, std: float = 0.0, *, floor: float = 0.1, **kwargs: Any) -> None:
        super().__init__(venv, std, **kwargs)
        engine = getattr(venv.unwrapped, "engine", None)
        if engine is None or not hasattr(engine, "set_dynamics"):
            raise ValueError(
                "dynamics noise needs the batched engine (backend='batched'), got "
                f"{type(venv.unwrapped).__name__}"
            )
        if self.num_envs != engine.n_copies * engine.n_agents:
            raise ValueError(
                f"dynamics noise needs one sub-env per agent of each copy: {self.num_envs} "
                f"sub-envs, {engine.n_copies} copies of {engine.n_agents} agents"
            )
        try:
            value = float(floor)
        except (TypeError, ValueError):
            value = math.nan
        if not 0 < value <= 1:
            raise ValueError(f"`floor` must be a number in (0, 1], got {floor!r}")
        self.floor = value
        self._engine = engine
        # sub-env i is agent i % n_agents of copy i // n_agents
        self._copy_mask = self.agent_mask.reshape(engine.n_copies, engine.n_agents)

    @property
    def multipliers(self) -> np.ndarray:
        """The factors of the current episodes, ``(n_copies, n_agents, 2)``: mass, gain."""
        return np.stack([self._engine.mass_scale, self._engine.gain_scale], axis=-1)

    def redraw_dynamics(self, copies: np.ndarray) -> None:
        """New mass and gain factors for the masked agents of ``copies`` (episodes start
        there), at each copy's level; ones at level 0 (and for unmasked agents)."""
        copies = np.asarray(copies, dtype=np.int64)
        if not len(copies):
            return
        scale = np.ones((len(copies), self._engine.n_agents, 2))
        if self.active:
            where = self._copy_mask[copies]
            rows = (copies[:, None] * self._engine.n_agents + np.arange(self._engine.n_agents))[
                where
            ]
            x = self.sample((len(rows), 2), rows, dtype=np.float64)
            scale[where] = np.maximum(1.0 + x, self.floor)
        self._engine.set_dynamics(copies, scale[..., 0], scale[..., 1])

    def reset(self) -> np.ndarray:
        obs = super().reset()  # fresh levels for every copy under a range
        self.redraw_dynamics(np.arange(self.n_copies))
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        # the venv has reset the copies that ended: their next step is the new episode's first
        obs, rewards, dones, infos = self.venv.step_wait()
        if np.count_nonzero(dones):  # (np.any costs ten times as much on 192 flags)
            self._redraw_ended(dones)
            self.redraw_dynamics(self.ended_copies(dones))
        return obs, rewards, dones, infos
