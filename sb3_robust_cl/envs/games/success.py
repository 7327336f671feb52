"""Per-episode success of an MPE game, measured on the world's true state.

A game's goal condition (``GameSpec.goal_met``) is a function of a
:class:`~sb3_robust_cl.envs.games.state.WorldState` that answers, per copy, whether the goal is
met right now. :class:`SuccessTracker` follows it over an episode and gives the verdict of
each rule when the episode ends:

- ``success_any``: the goal was met at some step (the paper's rule);
- ``success_held``: the goal was met for ``hold_steps`` consecutive steps;
- ``success_final``: the goal was met at the last step;
- ``is_success``: the rule chosen by ``success_rule`` (SB3's key).

Both backends use the same functions, so they agree on every verdict.
:class:`EpisodeSuccess` is the PettingZoo-side wrapper, which also puts ``true_reward``
(the game's own reward, before any reward noise) in every agent's ``info``.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import permutations
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from sb3_robust_cl.envs.games.state import WorldState, distances, world_state_of

__all__ = [
    "SUCCESS_RULES",
    "EpisodeSuccess",
    "SuccessTracker",
    "TrueReward",
    "check_success_rule",
    "good_agent_at_goal",
    "spread_covered",
    "spread_occupied",
]

SUCCESS_RULES = ("held", "any", "final")

GoalFn = Callable[[WorldState], np.ndarray]


def check_success_rule(rule: str, hold_steps: int) -> None:
    """Raise ``ValueError`` for an unknown rule or a ``hold_steps`` below 1."""
    if rule not in SUCCESS_RULES:
        raise ValueError(f"`success_rule` must be one of {SUCCESS_RULES}, got {rule!r}")
    if isinstance(hold_steps, bool) or not isinstance(hold_steps, int) or hold_steps < 1:
        raise ValueError(f"`hold_steps` must be an integer >= 1, got {hold_steps!r}")


def _within_reach(state: WorldState) -> np.ndarray:
    """``(B, agents, landmarks)``: the agent's disc overlaps the landmark's."""
    reach = state.agent_size[:, None] + state.landmark_size[None, :]
    return state.agent_landmark_distances() < reach


def spread_covered(state: WorldState) -> np.ndarray:
    """Cooperative navigation, the earlier rule: every landmark has some agent within
    0.15 + 0.05 = 0.2 (one agent may cover two landmarks)."""
    return _within_reach(state).any(axis=1).all(axis=1)


_PERMUTATIONS: dict[tuple[int, int], np.ndarray] = {}


def spread_occupied(state: WorldState) -> np.ndarray:
    """Cooperative navigation: the landmarks are occupied by distinct agents, i.e. some
    one-to-one assignment of agents to landmarks puts each landmark within 0.2 of its own
    agent (``docs/success.md``)."""
    reach = _within_reach(state)  # (B, n, L)
    n, n_lm = reach.shape[1], reach.shape[2]
    if n < n_lm:
        return np.zeros(state.n_copies, dtype=bool)
    key = (n, n_lm)
    if key not in _PERMUTATIONS:
        _PERMUTATIONS[key] = np.array(list(permutations(range(n), n_lm)), dtype=np.int64)
    assignments = _PERMUTATIONS[key]  # (P, L): agent of each landmark
    covered = reach[:, assignments, np.arange(n_lm)]  # (B, P, L)
    return covered.all(axis=2).any(axis=1)


def good_agent_at_goal(state: WorldState) -> np.ndarray:
    """Keep-away and physical deception: some good agent overlaps the goal landmark:
    0.05 + 0.05 = 0.1 in keep-away, 0.15 + 0.08 = 0.23 in deception."""
    goal = state.goal_pos
    dist = distances(state.agent_pos - goal[:, None, :])
    reach = state.agent_size + state.landmark_size[state.goal][:, None]
    return ((dist < reach) & ~state.is_adversary).any(axis=1)


class SuccessTracker:
    """The three rules over the episodes of ``n_copies`` copies, as arrays.

    :param n_copies: game copies followed.
    :param success_rule: which rule ``is_success`` reports.
    :param hold_steps: consecutive steps the ``"held"`` rule asks for.
    """

    def __init__(self, n_copies: int, success_rule: str = "held", hold_steps: int = 10) -> None:
        check_success_rule(success_rule, hold_steps)
        self.success_rule = success_rule
        self.hold_steps = hold_steps
        self.met_any = np.zeros(n_copies, dtype=bool)
        self.run = np.zeros(n_copies, dtype=np.int64)
        self.best_run = np.zeros(n_copies, dtype=np.int64)
        self.met = np.zeros(n_copies, dtype=bool)

    def reset(self, copies: Any = slice(None)) -> None:
        """Forget the episode of ``copies`` (all by default)."""
        self.met_any[copies] = False
        self.run[copies] = 0
        self.best_run[copies] = 0
        self.met[copies] = False

    def update(self, met: np.ndarray) -> None:
        """Record one step: ``met[c]`` is whether copy ``c``'s goal is met now."""
        self.met = np.asarray(met, dtype=bool)
        self.met_any |= self.met
        self.run = np.where(self.met, self.run + 1, 0)
        np.maximum(self.best_run, self.run, out=self.best_run)

    def verdicts(self, copy: int) -> dict[str, bool]:
        """The verdict of every rule for the episode copy ``copy`` just ended."""
        verdicts = {
            "success_any": bool(self.met_any[copy]),
            "success_held": bool(self.best_run[copy] >= self.hold_steps),
            "success_final": bool(self.met[copy]),
        }
        verdicts["is_success"] = verdicts[f"success_{self.success_rule}"]
        return verdicts


class TrueReward(BaseParallelWrapper):
    """Put ``true_reward`` (the game's own reward, before any reward noise) in every agent's
    ``info``; the game's own infos pass through. Wraps any PettingZoo parallel game."""

    def step(self, actions: dict) -> Any:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        infos = {agent: dict(infos.get(agent, {})) for agent in rewards}
        for agent, reward in rewards.items():
            infos[agent]["true_reward"] = float(reward)
        return obs, rewards, terms, truncs, infos


class EpisodeSuccess(TrueReward):
    """Record whether the episode met the game's goal, by three rules (see module doc).

    :param env: a PettingZoo parallel MPE game.
    :param goal_met: ``goal_met(state) -> (1,) bool`` on the true :class:`WorldState`.
    :param success_rule: which rule ``info["is_success"]`` reports: ``"held"``, ``"any"``
        or ``"final"``.
    :param hold_steps: consecutive steps the ``"held"`` rule asks for.
    """

    def __init__(
        self,
        env: Any,
        goal_met: GoalFn,
        *,
        success_rule: str = "held",
        hold_steps: int = 10,
    ) -> None:
        super().__init__(env)
        self._goal_met = goal_met
        self._tracker = SuccessTracker(1, success_rule, hold_steps)
        self.success_rule = success_rule
        self.hold_steps = hold_steps

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        self._tracker.reset()
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict) -> Any:
        obs, rewards, terms, truncs, infos = super().step(actions)
        self._tracker.update(self._goal_met(world_state_of([self.env.unwrapped.world])))
        if all(terms[a] or truncs[a] for a in rewards):
            verdicts = self._tracker.verdicts(0)
            for agent in infos:
                infos[agent].update(verdicts)
        return obs, rewards, terms, truncs, infos
