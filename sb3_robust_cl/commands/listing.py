"""``sb3-robust-cl list``: the games, the noise kinds and the shipped zoo entries."""

from __future__ import annotations

import argparse

from sb3_robust_cl.commands.arguments import PROG

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run"]

SUMMARY = "the games, the noise kinds and the zoo entries"
EXAMPLE = f"{PROG} list"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``list`` has no flags of its own."""


def run(args: argparse.Namespace) -> int:
    from sb3_robust_cl.config.zoo import default_config_path, read_yaml_mapping
    from sb3_robust_cl.envs.games import GAMES
    from sb3_robust_cl.noise.registry import KINDS

    print("games (id: paper name, aliases; agents):")
    for spec in GAMES.values():
        engine = spec.engine(1, 1)
        roles = ", ".join(engine.agent_names)
        print(f"  {spec.id}: {spec.paper_name}, aliases {', '.join(spec.aliases)}; {roles}")
    print("noise kinds (curriculum step; acts at evaluation):")
    for kind in KINDS.values():
        acts = "yes" if kind.acts_at_evaluation else "no (training only)"
        print(f"  {kind.name}: step {kind.step:g}; {acts}")
    folder = default_config_path("ppo").parent
    print(f"zoo entries ({folder}):")
    for path in sorted(folder.glob("*.yml")):
        entries = read_yaml_mapping(path, "config file")
        print(f"  {path.name}: {', '.join(map(str, entries))}")
    print(f"sweep files: {', '.join(p.name for p in sorted((folder / 'sweeps').glob('*.yml')))}")
    return 0
