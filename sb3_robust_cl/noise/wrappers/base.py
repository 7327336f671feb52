"""What the noise wrappers share: a level ``std`` that can change while training runs,
a truncation bound, the sub-envs (agents) they perturb, and a seeded generator.

A level is a number, or a range ``(low, high)`` for domain randomisation: then each game copy
draws its own level uniformly from the range at every episode start (the agents of a copy
share it), from a generator of its own, so the noise streams stay those of the seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_cl_callbacks.vec_chain import nearest_attr, walk_vec_env
from sb3_robust_cl.noise.levels import check_level
from sb3_robust_cl.noise.sampling import TruncatedNormalStream, check_std, check_truncate

__all__ = ["VecNoiseWrapper", "find_noise_wrappers"]


class VecNoiseWrapper(VecEnvWrapper):
    """Base of the truncated-normal noise wrappers.

    :param venv: the vectorised env to perturb.
    :param std: noise level (sigma, absolute units), or a range ``(low, high)`` from which each
        game copy draws its level at every episode start; read and set it while training runs.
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
        self.copy_index = np.asarray(nearest_attr(venv, "copy_index", np.arange(self.num_envs)))
        self.n_copies = int(self.copy_index.max()) + 1
        self.truncate = check_truncate(truncate)
        self.rng = self._make_rng(seed)
        self.level_rng = self._make_rng(seed, 1)
        self.std = std
        self.agent_mask = self._resolve_mask(mask)
        self._rows = np.flatnonzero(self.agent_mask)
        # every sub-env perturbed (the common case): whole-array adds, no fancy indexing
        self._all_rows: np.ndarray | slice = (
            slice(None) if len(self._rows) == self.num_envs else self._rows
        )

    @property
    def std(self) -> float | tuple[float, float]:
        """The current noise level (sigma), or the ``(low, high)`` range copies draw from; 0
        is an exact pass-through."""
        return self._std if self._range is None else self._range

    @std.setter
    def std(self, value: float | Sequence[float]) -> None:
        if isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) > 0:
            if len(value) != 2:
                raise ValueError(
                    f"a level range must be (low, high), got {value!r}; or give one number"
                )
            low, high = self._checked(value[0], "low"), self._checked(value[1], "high")
            if low > high:
                raise ValueError(f"a level range needs low <= high, got ({low:g}, {high:g})")
            self._range: tuple[float, float] | None = (low, high)
            self._std = high
            self.copy_levels = np.zeros(self.n_copies)
            self.redraw_levels(np.arange(self.n_copies))
        else:
            self._range = None
            self._std = self._checked(value, "std")

    def _checked(self, value: Any, name: str) -> float:
        """A level of this wrapper's kind: a finite number >= 0, at most the kind's highest."""
        if not self.noise_kind:
            return check_std(value, name)
        number = check_std(value, name)  # numpy's 0-d arrays and scalars too
        return check_level(self.noise_kind, number, f"{self.noise_kind} {name}")

    @property
    def active(self) -> bool:
        """Whether this wrapper changes anything (a level above 0, or a range)."""
        return self._range is not None or self._std != 0

    def redraw_levels(self, copies: np.ndarray) -> None:
        """With a range: draw a fresh level for each of ``copies`` (an episode starts there)."""
        if self._range is not None and len(copies):
            self.copy_levels[copies] = self.level_rng.uniform(*self._range, len(copies))

    def ended_copies(self, dones: np.ndarray) -> np.ndarray:
        """The game copies of which some sub-env's episode just ended (sorted, each once)."""
        return np.unique(self.copy_index[np.asarray(dones, dtype=bool)])

    def _redraw_ended(self, dones: np.ndarray) -> None:
        """Redraw the level of every copy whose episode just ended."""
        if self._range is not None and np.any(dones):
            self.redraw_levels(self.ended_copies(dones))

    @property
    def rng(self) -> np.random.Generator:
        """The seeded generator of this wrapper's noise."""
        return self._stream.rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._stream = TruncatedNormalStream(rng, self.truncate)

    def _make_rng(self, seed: int | None, stream: int = 0) -> np.random.Generator:
        if seed is None:
            return np.random.default_rng()
        key = [int(seed), self._seed_offset] + ([stream] if stream else [])
        return np.random.default_rng(key)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Reseed this wrapper's noise (a stream of its own, derived from ``seed``) and the venv."""
        self.rng = self._make_rng(seed)
        self.level_rng = self._make_rng(seed, 1)
        if self._range is not None:
            self.redraw_levels(np.arange(self.n_copies))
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
        names = nearest_attr(self.venv, "agent_names")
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

    def sample(
        self,
        shape: tuple[int, ...],
        rows: np.ndarray | None = None,
        dtype: type[np.floating] = np.float32,
    ) -> np.ndarray:
        """Noise of ``shape`` at the current level, of ``dtype`` (float32 by default: what the
        games' observations, actions and rewards are); with a range, ``rows[i]`` (the sub-env
        of the sample's first index ``i``) sets each sample's level. At one level in float32
        it is a view into the stream's scaled block (use it before the next draw), else a new
        array."""
        n = math.prod(shape)
        if self._range is None and dtype is np.float32:
            return self._stream.take_scaled(n, np.float32(self._std)).reshape(shape)
        z = self._stream.take(n).reshape(shape).astype(dtype, copy=False)
        if self._range is None:
            return z * dtype(self._std)
        if rows is None:
            raise ValueError("sampling under a level range needs the sub-env of each sample")
        scale = self.copy_levels[self.copy_index[rows]].astype(dtype, copy=False)
        return z * scale.reshape(scale.shape + (1,) * (z.ndim - 1))

    def reset(self) -> Any:
        self.redraw_levels(np.arange(self.n_copies))
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._redraw_ended(dones)
        return obs, rewards, dones, infos

    def __repr__(self) -> str:
        level = self._std if self._range is None else self._range
        return (
            f"{type(self).__name__}(std={level}, truncate={self.truncate}, "
            f"agents={int(self.agent_mask.sum())}/{self.num_envs})"
        )


def find_noise_wrappers(venv: VecEnv, kind: str | None = None) -> list[VecNoiseWrapper]:
    """Every noise wrapper in ``venv``'s wrapper chain (of ``kind``, if given), outermost first
    (the chain walked by ``sb3_cl_callbacks.walk_vec_env``, the project's one walker).

    :raises ValueError: for a ``kind`` that is not a noise kind (a typo would find nothing).
    """
    if kind is not None:
        from sb3_robust_cl.noise.registry import get_kind

        get_kind(kind, "`kind`")
    return [
        layer
        for layer in walk_vec_env(venv)
        if isinstance(layer, VecNoiseWrapper) and (kind is None or layer.noise_kind == kind)
    ]
