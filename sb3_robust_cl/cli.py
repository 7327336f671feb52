"""sb3-robust-cl: shared-policy SB3 training on multi-agent games that stays robust to noisy
rewards, observations and actions (train, evaluate, enjoy, demo, sweep, report, list).

Bad input is one line on stderr and exit code 2, checked before anything is built or written;
another failure is one line and exit code 1 (--verbose 2 adds the traceback); Ctrl-C or
SIGTERM saves what there is and exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import traceback
from collections.abc import Sequence
from types import ModuleType

from sb3_robust_cl.commands.arguments import PROG, CliError, CommandParser, HelpFormatter
from sb3_robust_cl.config.code import trusted_code
from sb3_robust_cl.envs.games.mpe2_versions import UnsupportedMPE2Error
from sb3_robust_cl.run.interrupts import interrupt_on_sigterm

__all__ = ["COMMANDS", "build_parser", "main"]

#: The commands, in ``--help``'s order, and the module of each (in ``sb3_robust_cl.commands``):
#: each declares ``SUMMARY``, ``EXAMPLE``, ``add_arguments(parser)`` and ``run(args)``.
COMMANDS = {
    "train": "train",
    "evaluate": "evaluate",
    "demo": "demo",
    "sweep": "sweep",
    "report": "report",
    "enjoy": "enjoy",
    "list": "listing",
}


def _command(name: str) -> ModuleType:
    """The module of command ``name`` (imported on first use)."""
    return importlib.import_module(f"sb3_robust_cl.commands.{COMMANDS[name]}")


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-robust-cl`` parser: one sub-parser per command, each filled by the command's
    own ``add_arguments`` (importing a command imports no torch)."""
    from sb3_robust_cl import __version__

    parser = CommandParser(prog=PROG, description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=CommandParser)
    for name in COMMANDS:
        module = _command(name)
        command = sub.add_parser(
            name,
            help=module.SUMMARY,
            description=f"{module.SUMMARY}.\n\nexample:\n  {module.EXAMPLE}",
            formatter_class=HelpFormatter,
        )
        module.add_arguments(command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    verbose = 1
    previous = None
    try:
        args = parser.parse_args(argv)
        verbose = getattr(args, "verbose", 1)
        previous = interrupt_on_sigterm()  # SIGTERM is Ctrl-C: runs save, sweeps stop Ray
        with trusted_code(getattr(args, "trust_code", None) or []):
            return _command(args.command).run(args)
    except CliError as error:
        print(str(error), file=sys.stderr)
        return 2
    except UnsupportedMPE2Error as error:  # an install to fix, not a bug: one line, exit 2
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    except ValueError as error:
        if verbose >= 2:
            traceback.print_exc()
        print(f"{PROG}: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug or the machine (disk full, ...): one line, exit 1
        if verbose >= 2:
            traceback.print_exc()
        text = " ".join(str(error).split())[:300]
        hint = "" if verbose >= 2 else " (--verbose 2 prints the traceback)"
        print(f"{PROG}: {type(error).__name__}: {text}{hint}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
