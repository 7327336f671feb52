"""Per-episode success of an MPE game, measured on the world's true state.

:class:`EpisodeSuccess` wraps one PettingZoo parallel game. After every step it asks the
game's goal condition (``GameSpec.goal_met``) about the true world, and when the episode
ends it writes the verdict of each rule into every agent's ``info``:

- ``success_any``: the goal was met at some step (the paper's rule);
- ``success_held``: the goal was met for ``hold_steps`` consecutive steps;
- ``success_final``: the goal was met at the last step;
- ``is_success``: the rule chosen by ``success_rule`` (SB3's key).

Every step also carries ``true_reward``, the game's own reward before any reward noise.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper

__all__ = ["SUCCESS_RULES", "EpisodeSuccess", "check_success_rule"]

SUCCESS_RULES = ("held", "any", "final")


def check_success_rule(rule: str, hold_steps: int) -> None:
    """Raise ``ValueError`` for an unknown rule or a ``hold_steps`` below 1."""
    if rule not in SUCCESS_RULES:
        raise ValueError(f"`success_rule` must be one of {SUCCESS_RULES}, got {rule!r}")
    if isinstance(hold_steps, bool) or not isinstance(hold_steps, int) or hold_steps < 1:
        raise ValueError(f"`hold_steps` must be an integer >= 1, got {hold_steps!r}")


class EpisodeSuccess(BaseParallelWrapper):
    """Record whether the episode met the game's goal, by three rules (see module doc).

    :param env: a PettingZoo parallel MPE game.
    :param goal_met: ``goal_met(world) -> bool`` on the true world state.
    :param success_rule: which rule ``info["is_success"]`` reports: ``"held"``, ``"any"``
        or ``"final"``.
    :param hold_steps: consecutive steps the ``"held"`` rule asks for.
    """

    def __init__(
        self,
        env: Any,
        goal_met: Callable[[Any], bool],
        *,
        success_rule: str = "held",
        hold_steps: int = 10,
    ) -> None:
        check_success_rule(success_rule, hold_steps)
        super().__init__(env)
        self._goal_met = goal_met
        self.success_rule = success_rule
        self.hold_steps = hold_steps
        self._clear()

    def _clear(self) -> None:
        self._met_any = False
        self._run = 0
        self._best_run = 0

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        self._clear()
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict) -> Any:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        met = self._goal_met(self.env.unwrapped.world)
        self._met_any |= met
        self._run = self._run + 1 if met else 0
        self._best_run = max(self._best_run, self._run)
        infos = {agent: dict(infos.get(agent, {})) for agent in rewards}
        for agent, reward in rewards.items():
            infos[agent]["true_reward"] = float(reward)
        if all(terms[a] or truncs[a] for a in rewards):
            verdicts = {
                "success_any": self._met_any,
                "success_held": self._best_run >= self.hold_steps,
                "success_final": met,
            }
            verdicts["is_success"] = verdicts[f"success_{self.success_rule}"]
            for agent in infos:
                infos[agent].update(verdicts)
        return obs, rewards, terms, truncs, infos
