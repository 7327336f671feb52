"""The three MPE games of the paper, stepped as NumPy arrays over B copies at once.

Each engine reproduces the installed mpe2 (1.1.x or 1.2.x) bit for bit
(``tests/test_engine_equivalence.py`` checks it against the ``pettingzoo`` backend): the same draws at reset from one generator per copy
(seeded as mpe2 seeds itself), the same continuous-action force mapping
``((a2 - a1), (a4 - a3)) * 5``, the same integration order (position moves with the old
velocity, then damping, then force), the same soft contact forces between colliding agents,
summed in mpe2's order, the same rewards and observation layout, and the same episode end
(mpe2 1.2 on: a success on the last cycle terminates; 1.1: the time limit truncates it). Nothing in
:meth:`BatchedMPE.step` loops over copies or agents; only a reset draws copy by copy,
because every copy owns a generator, as every mpe2 game does.

Each agent of each copy has a mass and a control gain (mpe2's ``initial_mass`` and its action
sensitivity ``accel``, 5 when unset) scaled by :attr:`BatchedMPE.mass_scale` and
:attr:`BatchedMPE.gain_scale`, ones unless :meth:`BatchedMPE.set_dynamics` says otherwise (the
``dynamics`` noise kind). At ones the arithmetic is mpe2's, value for value; at other values it
is mpe2's with ``agent.initial_mass`` and ``agent.accel`` set to the scaled values.

What mpe2 has and these engines do not (``make_vec_env`` refuses them with
``backend="batched"``): partial observability (``num_*_neighbors``, and 1.2's ``radius`` and
``knn_mode``), simple_spread's own
``curriculum``, ``u_noise``/``c_noise``, communication, and any other game.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from sb3_robust_cl.envs.games.mpe2_versions import success_ends_before_time_limit
from sb3_robust_cl.envs.games.state import WorldState, distances

__all__ = ["ENGINES", "BatchedAdversary", "BatchedMPE", "BatchedPush", "BatchedSpread"]

# mpe2's World and Entity constants
_DT = 0.1
_DAMPING = 0.25
_CONTACT_FORCE = 1e2
_CONTACT_MARGIN = 1e-3
_SENSITIVITY = 5.0  # agent.accel unset
_MASS = 1.0


class BatchedMPE:
    """Base of the batched games: state arrays, reset, physics, time limits.

    :param n_copies: game copies ``B``.
    :param max_cycles: steps per episode.
    """

    game_id: ClassVar[str] = ""
    #: the game kwargs each engine accepts, with mpe2's defaults
    supported_kwargs: ClassVar[dict[str, Any]] = {}
    #: the game draws a goal landmark at reset (keep-away, deception)
    has_goal: ClassVar[bool] = False
    #: pictures come from mpe2's renderer, handed this state (``games.render``)
    render_mode: ClassVar[str] = "rgb_array"

    agent_names: list[str]
    #: per agent, the own-observation columns that hold the same value in every state (the
    #: silent agents' communication slots, keep-away's landmark colours): not state, so no
    #: observation noise (which ``VecNormalize`` would blow up on a zero-variance column)
    constant_columns: list[list[int]]
    #: per agent, where its observation holds the landmarks relative to itself: the first
    #: column of the ``(x, y)`` pairs, one pair per landmark in order (``enjoy`` draws what a
    #: noisy observation makes the agent believe)
    landmark_offset: list[int]
    agent_size: np.ndarray
    landmark_size: np.ndarray
    is_adversary: np.ndarray
    own_dims: list[int]
    collide: bool

    def __init__(self, n_copies: int, max_cycles: int) -> None:
        self.n_copies = int(n_copies)
        self.max_cycles = int(max_cycles)
        #: a success on the last cycle is a termination (mpe2 >= 1.2), not a truncation
        self.success_ends_first = success_ends_before_time_limit()
        n, n_lm = len(self.agent_names), len(self.landmark_size)
        self.n_agents, self.n_landmarks = n, n_lm
        self.agent_pos = np.zeros((n_copies, n, 2))
        self.agent_vel = np.zeros((n_copies, n, 2))
        self.landmark_pos = np.zeros((n_copies, n_lm, 2))
        self.goal = np.full(n_copies, -1, dtype=np.int64)
        self.steps = np.zeros(n_copies, dtype=np.int64)
        #: per copy and agent, the factor on the agent's mass (1: mpe2's 1.0)
        self.mass_scale = np.ones((n_copies, n))
        #: per copy and agent, the factor on the agent's control gain (1: mpe2's 5.0)
        self.gain_scale = np.ones((n_copies, n))
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(n_copies)]
        self._copies = np.arange(n_copies)
        self._pair_i, self._pair_j = np.triu_indices(n, 1)  # mpe2's pair order: (0,1),(0,2),...
        self._pair_min = self.agent_size[self._pair_i] + self.agent_size[self._pair_j]
        others = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64)
        self._others = others.reshape(n, max(n - 1, 0))

    # --- state -------------------------------------------------------------------------
    def state(self) -> WorldState:
        """The true state (copies of the arrays)."""
        return WorldState(
            agent_pos=self.agent_pos.copy(),
            agent_vel=self.agent_vel.copy(),
            landmark_pos=self.landmark_pos.copy(),
            goal=self.goal.copy(),
            agent_size=self.agent_size,
            landmark_size=self.landmark_size,
            is_adversary=self.is_adversary,
        )

    # --- dynamics ----------------------------------------------------------------------
    def set_dynamics(
        self, copies: Sequence[int], mass_scale: np.ndarray, gain_scale: np.ndarray
    ) -> None:
        """Scale the mass and the control gain of every agent of ``copies`` (arrays of shape
        ``(len(copies), n_agents)``, every value > 0) from the next step on; a reset keeps
        them."""
        copies = np.asarray(copies, dtype=np.int64)
        shape = (len(copies), self.n_agents)
        for name, value in (("mass_scale", mass_scale), ("gain_scale", gain_scale)):
            array = np.asarray(value, dtype=np.float64)
            if array.shape != shape:
                raise ValueError(f"`{name}` must have shape {shape}, got {array.shape}")
            bad = array[~(np.isfinite(array) & (array > 0))]
            if len(bad):
                raise ValueError(f"`{name}` must be finite and > 0, got {float(bad[0])!r}")
            getattr(self, name)[copies] = array

    # --- reset -------------------------------------------------------------------------
    def reset_copies(
        self, copies: Sequence[int], seeds: Sequence[int | None] | None = None
    ) -> None:
        """Start a new episode in each of ``copies``; a seed reseeds that copy's generator
        (``default_rng(seed)``, as mpe2's ``reset(seed=...)``), None continues its stream."""
        for k, c in enumerate(copies):
            if seeds is not None and seeds[k] is not None:
                self.rngs[c] = np.random.default_rng(seeds[k])
            self._draw_layout(c, self.rngs[c])
        copies = np.asarray(copies, dtype=np.int64)
        self.agent_vel[copies] = 0.0
        self.steps[copies] = 0

    def _draw_layout(self, copy: int, rng: np.random.Generator) -> None:
        """Draw one copy's layout in mpe2's order: (goal), agents, then landmarks."""
        n, n_lm = self.n_agents, self.n_landmarks
        if self.has_goal:
            self.goal[copy] = int(rng.integers(n_lm))
        # one call gives the same doubles as mpe2's per-entity uniform(-1, 1, 2) calls
        xy = rng.uniform(-1, +1, 2 * (n + n_lm)).reshape(n + n_lm, 2)
        self.agent_pos[copy] = xy[:n]
        self.landmark_pos[copy] = xy[n:]

    # --- step --------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply ``(B, n_agents, 5)`` float32 actions (mpe2's continuous interface,
        unclipped) to every copy; returns rewards ``(B, n_agents)`` float64, and per copy
        ``terminated`` and ``truncated``."""
        # force = (a2 - a1, a4 - a3) in float32, then float64 times the sensitivity; the
        # products of the constants and scales are mpe2's `accel` and `mass` (exact at 1)
        diff = np.stack([actions[..., 2] - actions[..., 1], actions[..., 4] - actions[..., 3]], -1)
        sensitivity = (_SENSITIVITY * self.gain_scale)[..., None]
        force = (0.0 + diff.astype(np.float64)) * sensitivity + 0.0
        if self.collide and self.n_agents > 1:
            force = self._add_contact_forces(force)
        self.agent_pos += self.agent_vel * _DT
        self.agent_vel = self.agent_vel * (1 - _DAMPING)
        self.agent_vel += (force / (_MASS * self.mass_scale)[..., None]) * _DT
        rewards = self._rewards()
        self.steps += 1
        at_limit = self.steps >= self.max_cycles
        if self.success_ends_first:
            terminated = self._is_terminal()
            truncated = at_limit & ~terminated
        else:
            truncated = at_limit
            terminated = ~at_limit & self._is_terminal()
        return rewards, terminated, truncated

    def _add_contact_forces(self, force: np.ndarray) -> np.ndarray:
        """mpe2's soft contacts, ``force += f_ij`` for j = 0, 1, ... in that order."""
        i, j = self._pair_i, self._pair_j
        delta = self.agent_pos[:, i] - self.agent_pos[:, j]  # (B, pairs, 2)
        dist = distances(delta)
        k = _CONTACT_MARGIN
        with np.errstate(divide="ignore", invalid="ignore"):
            penetration = np.logaddexp(0, -(dist - self._pair_min) / k) * k
            pair_force = _CONTACT_FORCE * delta / dist[..., None] * penetration[..., None]
        n = self.n_agents
        terms = np.zeros((self.n_copies, n, n + 1, 2))
        terms[:, :, 0] = force
        terms[:, i, j + 1] = pair_force
        terms[:, j, i + 1] = -pair_force
        return np.add.accumulate(terms, axis=2)[:, :, -1]

    def _agent_distances(self) -> np.ndarray:
        """``(B, n, n)`` centre distances between agents (diagonal 0)."""
        delta = self.agent_pos[:, :, None, :] - self.agent_pos[:, None, :, :]
        return distances(delta)

    def _goal_distances(self) -> np.ndarray:
        """``(B, n)`` distance from each agent to its copy's goal (``agent - goal``)."""
        goal = self.landmark_pos[self._copies, self.goal]
        return distances(self.agent_pos - goal[:, None, :])

    def _rewards(self) -> np.ndarray:
        raise NotImplementedError

    def _is_terminal(self) -> np.ndarray:
        return np.zeros(self.n_copies, dtype=bool)

    # --- observations ------------------------------------------------------------------
    def _relative(self) -> tuple[np.ndarray, np.ndarray]:
        """Landmarks and other agents relative to each agent: ``(B, n, L, 2)``, ``(B, n, n-1, 2)``."""
        pos = self.agent_pos
        rel_lm = self.landmark_pos[:, None, :, :] - pos[:, :, None, :]
        rel_agents = pos[:, None, :, :] - pos[:, :, None, :]  # [b, i, j] = p_j - p_i
        rows = np.arange(self.n_agents)[:, None]
        return rel_lm, rel_agents[:, rows, self._others]

    def observe(self, out: np.ndarray) -> None:
        """Write every agent's own observation into ``out[:, :, :own_dim]`` (float32);
        columns beyond an agent's own size are left untouched (padding)."""
        raise NotImplementedError


def _flat(x: np.ndarray) -> np.ndarray:
    """``(B, n, k, 2)`` -> ``(B, n, 2k)``."""
    return x.reshape(x.shape[0], x.shape[1], -1)


class BatchedSpread(BatchedMPE):
    """Cooperative navigation (``simple_spread_v3``): N agents, N landmarks."""

    game_id = "simple_spread_v3"
    supported_kwargs: ClassVar[dict[str, Any]] = {
        "N": 3,
        "local_ratio": 0.5,
        "terminate_on_success": False,
    }
    collide = True
    capture_radius = 0.1  # mpe2's CAPTURE_RADIUS, for terminate_on_success

    def __init__(
        self,
        n_copies: int,
        max_cycles: int,
        N: int = 3,
        local_ratio: float = 0.5,
        terminate_on_success: bool = False,
    ) -> None:
        if not 0.0 <= local_ratio <= 1.0:
            raise ValueError(f"`local_ratio` must be in [0, 1], got {local_ratio!r}")
        self.agent_names = [f"agent_{i}" for i in range(N)]
        self.agent_size = np.full(N, 0.15)
        self.landmark_size = np.full(N, 0.05)
        self.is_adversary = np.zeros(N, dtype=bool)
        self.local_ratio = local_ratio
        self.terminate_on_success = terminate_on_success
        self.own_dims = [4 + 2 * N + 4 * (N - 1)] * N
        comm = list(range(4 + 2 * N + 2 * (N - 1), self.own_dims[0]))
        self.constant_columns = [comm for _ in range(N)]
        self.landmark_offset = [4] * N
        super().__init__(n_copies, max_cycles)

    def _rewards(self) -> np.ndarray:
        d_lm = distances(self.agent_pos[:, :, None, :] - self.landmark_pos[:, None, :, :])
        nearest = d_lm.min(axis=1)  # (B, L)
        global_reward = np.add.accumulate(-nearest, axis=1)[:, -1]  # ((0 - m0) - m1) - ...
        dist = self._agent_distances()
        touching = dist < (self.agent_size[:, None] + self.agent_size[None, :])
        touching[:, np.arange(self.n_agents), np.arange(self.n_agents)] = False
        local = -touching.sum(axis=2).astype(np.float64)
        lr = self.local_ratio
        return global_reward[:, None] * (1 - lr) + local * lr

    def _is_terminal(self) -> np.ndarray:
        if not self.terminate_on_success:
            return np.zeros(self.n_copies, dtype=bool)
        d_lm = distances(self.agent_pos[:, :, None, :] - self.landmark_pos[:, None, :, :])
        return (d_lm.min(axis=1) < self.capture_radius).all(axis=1)

    def observe(self, out: np.ndarray) -> None:
        n = self.n_agents
        rel_lm, rel_other = self._relative()
        out[:, :, 0:2] = self.agent_vel
        out[:, :, 2:4] = self.agent_pos
        out[:, :, 4 : 4 + 2 * n] = _flat(rel_lm)
        start = 4 + 2 * n
        out[:, :, start : start + 2 * (n - 1)] = _flat(rel_other)
        out[:, :, start + 2 * (n - 1) : self.own_dims[0]] = 0.0  # silent agents' comm slots


class BatchedPush(BatchedMPE):
    """Keep-away (``simple_push_v3``): one adversary, one good agent, two landmarks."""

    game_id = "simple_push_v3"
    supported_kwargs: ClassVar[dict[str, Any]] = {}
    collide = True
    has_goal = True

    def __init__(self, n_copies: int, max_cycles: int) -> None:
        self.agent_names = ["adversary_0", "agent_0"]
        self.agent_size = np.full(2, 0.05)
        self.landmark_size = np.full(2, 0.05)
        self.is_adversary = np.array([True, False])
        self.own_dims = [8, 19]
        self.constant_columns = [[], list(range(11, 17))]  # the good agent sees landmark colours
        self.landmark_offset = [2, 7]
        # mpe2's colours, computed the way reset_world computes them
        colors = []
        for i in range(2):
            color = np.array([0.1, 0.1, 0.1])
            color[i + 1] += 0.8
            colors.append(color)
        self._landmark_colors = np.concatenate(colors)
        agent_colors = []
        for j in range(2):
            color = np.array([0.25, 0.25, 0.25])
            color[j + 1] += 0.5
            agent_colors.append(color)
        self._good_colors = np.array(agent_colors)  # by goal index
        super().__init__(n_copies, max_cycles)

    def _rewards(self) -> np.ndarray:
        to_goal = self._goal_distances()  # (B, 2): agent - goal
        rewards = np.empty((self.n_copies, 2))
        rewards[:, 1] = -to_goal[:, 1]
        rewards[:, 0] = to_goal[:, 1] - to_goal[:, 0]  # min over the one good agent
        return rewards

    def observe(self, out: np.ndarray) -> None:
        rel_lm, rel_other = self._relative()
        goal = self.landmark_pos[self._copies, self.goal]
        adversary, good = out[:, 0], out[:, 1]
        adversary[:, 0:2] = self.agent_vel[:, 0]
        adversary[:, 2:6] = rel_lm[:, 0].reshape(-1, 4)
        adversary[:, 6:8] = rel_other[:, 0, 0]
        good[:, 0:2] = self.agent_vel[:, 1]
        good[:, 2:4] = goal - self.agent_pos[:, 1]
        good[:, 4:7] = self._good_colors[self.goal]
        good[:, 7:11] = rel_lm[:, 1].reshape(-1, 4)
        good[:, 11:17] = self._landmark_colors
        good[:, 17:19] = rel_other[:, 1, 0]


class BatchedAdversary(BatchedMPE):
    """Physical deception (``simple_adversary_v3``): one adversary, N good agents,
    N landmarks, no collisions."""

    game_id = "simple_adversary_v3"
    supported_kwargs: ClassVar[dict[str, Any]] = {"N": 2}
    collide = False
    has_goal = True

    def __init__(self, n_copies: int, max_cycles: int, N: int = 2) -> None:
        self.agent_names = ["adversary_0"] + [f"agent_{i}" for i in range(N)]
        self.agent_size = np.full(N + 1, 0.15)
        self.landmark_size = np.full(N, 0.08)
        self.is_adversary = np.array([True] + [False] * N)
        self.own_dims = [4 * N] + [2 + 4 * N] * N
        self.constant_columns = [[] for _ in range(N + 1)]
        self.landmark_offset = [0] + [2] * N
        super().__init__(n_copies, max_cycles)

    def _rewards(self) -> np.ndarray:
        to_goal = self._goal_distances()  # (B, N + 1)
        adversary = to_goal[:, 0]
        good = -to_goal[:, 1:].min(axis=1) + adversary
        rewards = np.empty_like(to_goal)
        rewards[:, 0] = -adversary
        rewards[:, 1:] = good[:, None]
        return rewards

    def observe(self, out: np.ndarray) -> None:
        n_good = self.n_agents - 1
        rel_lm, rel_other = self._relative()
        goal = self.landmark_pos[self._copies, self.goal]
        width = 2 * n_good
        out[:, 0, 0:width] = rel_lm[:, 0].reshape(-1, width)
        out[:, 0, width : 2 * width] = rel_other[:, 0].reshape(-1, width)
        good = out[:, 1:]
        good[:, :, 0:2] = goal[:, None, :] - self.agent_pos[:, 1:]
        good[:, :, 2 : 2 + width] = _flat(rel_lm[:, 1:])
        good[:, :, 2 + width : 2 + 2 * width] = _flat(rel_other[:, 1:])


ENGINES: dict[str, type[BatchedMPE]] = {
    cls.game_id: cls for cls in (BatchedSpread, BatchedPush, BatchedAdversary)
}
