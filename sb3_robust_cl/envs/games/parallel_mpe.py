"""An mpe2 game as a PettingZoo ``ParallelEnv`` that runs one world step per step.

PettingZoo's ``aec_to_parallel`` steps the AEC game agent by agent (order checks, ``last()``,
reward clearing and accumulation per agent) and then removes the agents one ``step(None)`` at
a time at the end of an episode; on these small games that bookkeeping costs as much as the
physics. :class:`DirectParallelMPE` sets every agent's action and calls the game's own world
step once, and returns exactly what ``aec_to_parallel(OrderEnforcingWrapper(raw))`` returns
(``tests/test_parallel_mpe.py`` checks it step by step on every game).
"""

from __future__ import annotations

from typing import Any

from pettingzoo import ParallelEnv

from sb3_robust_cl.envs.games.mpe2_versions import success_ends_before_time_limit

__all__ = ["DirectParallelMPE"]


class DirectParallelMPE(ParallelEnv):
    """Parallel interface to an mpe2 ``SimpleEnv`` (``raw_env``) without the AEC cycle.

    :param raw: the unwrapped mpe2 game, e.g. ``simple_spread_v4.raw_env(...)``.
    """

    def __init__(self, raw: Any) -> None:
        for name in ("_execute_world_step", "current_actions", "_index_map", "scenario"):
            if not hasattr(raw, name):
                raise ValueError(
                    f"{type(raw).__name__} is not an mpe2 SimpleEnv (no {name!r}); "
                    "pass the game's raw_env(), not a wrapped env"
                )
        self.raw = raw
        #: a success on the last cycle is a termination (mpe2 >= 1.2), not a truncation
        self.success_ends_first = success_ends_before_time_limit()
        self.possible_agents = list(raw.possible_agents)
        self.agents: list[str] = []
        self.metadata = getattr(raw, "metadata", {})
        self.render_mode = getattr(raw, "render_mode", None)

    @property
    def unwrapped(self) -> Any:
        return self.raw

    def observation_space(self, agent: str) -> Any:
        return self.raw.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        return self.raw.action_space(agent)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        raw = self.raw
        raw.reset(seed=seed, options=options)
        self.agents = raw.agents[:]
        return {agent: raw.observe(agent) for agent in self.agents}, dict(**raw.infos)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        raw = self.raw
        agents = self.agents
        missing = [agent for agent in agents if agent not in actions]
        if missing:
            raise ValueError(f"no action for agent(s) {missing}: give one for every live agent")
        for agent in agents:
            raw.current_actions[raw._index_map[agent]] = actions[agent]
        raw._execute_world_step()
        raw.steps += 1
        at_limit = raw.steps >= raw.max_cycles
        if self.success_ends_first:
            terminated = bool(raw.scenario.is_terminal(raw.world))
            truncated = at_limit and not terminated
        else:
            truncated = at_limit
            terminated = not at_limit and bool(raw.scenario.is_terminal(raw.world))
        observations = {agent: raw.observe(agent) for agent in agents}
        rewards = {agent: raw.rewards[agent] for agent in agents}
        terminations = {agent: terminated for agent in agents}
        truncations = {agent: truncated for agent in agents}
        infos = dict(**raw.infos)
        if truncated or terminated:
            self.agents = []  # as aec_to_parallel after removing every finished agent
        return observations, rewards, terminations, truncations, infos

    def render(self) -> Any:
        return self.raw.render()

    def state(self) -> Any:
        return self.raw.state()

    def close(self) -> None:
        self.raw.close()
