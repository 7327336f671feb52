"""What the three noise wrappers share: a level ``std`` that can change while training runs,
a truncation bound, the sub-envs (agents) they perturb, and a seeded generator."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_robust_cl.noise import check_std, check_truncate, truncated_normal

__all__ = ["NOISE_KINDS", "VecNoiseWrapper", "find_noise_wrappers"]

NOISE_KINDS = ("obs", "action", "reward")


class VecNoiseWrapper(VecEnvWrapper):
    """Base of the truncated-normal noise wrappers.

    :param venv: the vectorised env to perturb.
    :param std: noise level (sigma, absolute units); read and set it while training runs.
    :param truncate: samples beyond ``truncate * std`` are redrawn.
    :param mask: which sub-envs are perturbed: None (all), a sequence of agent names (needs a
        venv with ``agent_names``, as built by ``make_vec_env``), or a bool array of shape
        ``(num_envs,)``.
    :param seed: seed of this wrapper's ``numpy.random.Generator``.
    """

    noise_kind: ClassVar[str] = ""
    _seed_offset: ClassVar[int] = 0

    def __init__(
        self,
        venv: VecEnv,
        std: float = 0.0,
        *,
        truncate: float = 2.0,
        mask: Sequence[str] | np.ndarray | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__(venv)
        self.std = std
        self.truncate = check_truncate(truncate)
        self.agent_mask = self._resolve_mask(mask)
        self._rows = np.flatnonzero(self.agent_mask)
        self.rng = self._make_rng(seed)

    @property
    def std(self) -> float:
        """The current noise level (sigma); 0 is an exact pass-through."""
        return self._std

    @std.setter
    def std(self, value: float) -> None:
        self._std = check_std(value)

    def _make_rng(self, seed: int | None) -> np.random.Generator:
        if seed is None:
            return np.random.default_rng()
        return np.random.default_rng([int(seed), self._seed_offset])

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Reseed this wrapper's noise (a stream of its own, derived from ``seed``) and the venv."""
        self.rng = self._make_rng(seed)
        return self.venv.seed(seed)

    def _resolve_mask(self, mask: Sequence[str] | np.ndarray | None) -> np.ndarray:
        n = self.num_envs
        if mask is None:
            return np.ones(n, dtype=bool)
        if isinstance(mask, str):
            mask = [mask]
        array = np.asarray(mask)
        if array.dtype == bool:
            if array.shape != (n,):
                raise ValueError(
                    f"`mask` as a bool array must have shape ({n},), one entry per sub-env, "
                    f"got shape {array.shape}"
                )
            return array.copy()
        if array.dtype.kind not in "US":
            raise ValueError(f"`mask` must be None, agent names or a bool array, got {mask!r}")
        names = getattr(self.venv, "agent_names", None)
        if names is None:
            raise ValueError(
                f"`mask` names agents {list(mask)!r}, but this venv has no `agent_names`; "
                "pass a bool array of shape (num_envs,) instead"
            )
        unknown = sorted(set(array.tolist()) - set(names))
        if unknown:
            raise ValueError(
                f"unknown agent name(s) {unknown} in `mask`; agents are {sorted(set(names))}"
            )
        return np.isin(np.asarray(names), array)

    def sample(self, shape: tuple[int, ...]) -> np.ndarray:
        """Noise of ``shape`` at the current level."""
        return truncated_normal(self.rng, shape, self._std, self.truncate)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        return self.venv.step_wait()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(std={self._std}, truncate={self.truncate}, "
            f"agents={int(self.agent_mask.sum())}/{self.num_envs})"
        )


def find_noise_wrappers(venv: VecEnv, kind: str | None = None) -> list[VecNoiseWrapper]:
    """Every noise wrapper in ``venv``'s wrapper chain (of ``kind``, if given), outermost first."""
    found = []
    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecNoiseWrapper) and (kind is None or venv.noise_kind == kind):
            found.append(venv)
        venv = venv.venv
    return found
