"""The ``vlmexplore`` command line. Each sub-command lives in its own module with ``register()``."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from vlmexplore import __version__
from vlmexplore.core.errors import UserError
from vlmexplore.util import signals
from vlmexplore.util.atomic import storage_failure
from vlmexplore.util.cli import CliParser

# Modules that add sub-commands: each defines register(subparsers) and sets ``func`` on its parser.
COMMAND_MODULES = (
    "vlmexplore.commands.worlds",  # worlds list / show
    "vlmexplore.commands.explore",  # explore
    "vlmexplore.commands.oracle",  # oracle
    "vlmexplore.commands.evaluate",  # bench, report
    "vlmexplore.commands.decisions",  # decisions make / score
    "vlmexplore.commands.vlm",  # vlm check
    "vlmexplore.commands.ros",  # ros, ros-sim
    "vlmexplore.commands.ros2",  # ros2, ros2-sim, ros2-interfaces
)


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(  # one-line usage errors, near-match suggestions, defaults in --help
        prog="vlmexplore",
        description="Autonomous exploration of unknown buildings with a VLM picking the next frontier.",
    )
    parser.add_argument("--version", action="version", version=f"vlmexplore {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(int(args.verbose), 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with signals.stop_signals():  # SIGTERM and SIGHUP end a command as Ctrl-C does
            return int(args.func(args) or 0)
    except UserError as exc:
        print(f"vlmexplore: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        name = signals.received_name()
        print(f"vlmexplore: interrupted{f' ({name})' if name else ''}", file=sys.stderr)
        return signals.exit_status()
    except OSError as exc:
        line = storage_failure(exc)  # a full or read-only disk: one line naming the file
        if line is None:
            raise
        print(f"vlmexplore: error: {line}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into `head` and the like
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        except OSError:
            pass
        return 0


if __name__ == "__main__":
    sys.exit(main())
