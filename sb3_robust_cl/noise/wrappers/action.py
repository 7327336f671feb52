"""Action uncertainty: ``a' = TN(a, nu)``; the game executes ``a'``."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from sb3_robust_cl.noise.wrappers.base import VecNoiseWrapper

__all__ = ["VecActionNoise"]


class VecActionNoise(VecNoiseWrapper):
    """Perturb the actions of the masked agents before the game executes them.

    The perturbed quantity is mpe2's continuous 5-vector ``[noop, -x, +x, -y, +y]``, executed
    unclipped as the paper's MPE did, so the force follows the noise even when a component
    leaves ``[0, 1]`` (and mpe2 prints no clipping warning: the plugin's games run without
    mpe2's clipping wrapper). A discrete policy's action ``k`` is the one-hot ``e_k`` plus
    noise; a continuous policy's action (already clipped to ``[0, 1]`` by SB3) plus noise.
    The reward is the game's, computed on the true state after ``a'``.

    :param venv: a venv with ``Box`` actions, or with ``Discrete`` actions that also accepts
        float one-hot rows (``accepts_one_hot_actions``, as ``make_vec_env`` builds).
    :param std: sigma ``nu``, in action units. Other parameters as in
        :class:`~sb3_robust_cl.noise.wrappers.base.VecNoiseWrapper`.
    """

    noise_kind: ClassVar[str] = "action"
    _seed_offset: ClassVar[int] = 2

    def __init__(self, venv: Any, std: float = 0.0, **kwargs: Any) -> None:
        super().__init__(venv, std, **kwargs)
        space = venv.action_space
        if isinstance(space, spaces.Discrete):
            if not getattr(venv, "accepts_one_hot_actions", False):
                raise ValueError(
                    "action noise on Discrete actions needs a venv that executes one-hot float "
                    f"rows (accepts_one_hot_actions=True); {type(venv).__name__} does not"
                )
            self._one_hot = np.eye(int(space.n), dtype=np.float32)
        elif isinstance(space, spaces.Box) and len(space.shape) == 1:
            self._one_hot = None
        else:
            raise ValueError(f"action noise needs Discrete or flat Box actions, got {space}")

    def step_async(self, actions: np.ndarray) -> None:
        if not self.active:
            self.venv.step_async(actions)
            return
        rows = self._rows
        if self._one_hot is not None:  # the executed one-hot, then the noise added to it
            vectors = self._one_hot.take(np.asarray(actions).reshape(self.num_envs), axis=0)
        else:
            vectors = np.array(actions, dtype=np.float32).reshape(self.num_envs, -1)
        vectors[self._all_rows] += self.sample((len(rows), vectors.shape[1]), rows)
        self.venv.step_async(vectors)
