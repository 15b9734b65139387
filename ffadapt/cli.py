"""The ``ffadapt`` command line: ``ffadapt <subcommand> ...``.

Each subcommand lives in :mod:`ffadapt.commands` as a module with ``register(subparsers)``
(adds its parser and sets ``func``). Errors from ffadapt (bad input, a diverged run) are
printed as one line on stderr with exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from . import __version__
from .exceptions import FFAdaptError

#: subcommand modules under ffadapt.commands, in the order ``--help`` lists them
SUBCOMMANDS = ("model", "simulate", "replay", "bench", "sweep")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ffadapt",
        description="Adaptive control of a free-floating space robot (inverted chain approach).",
    )
    parser.add_argument("--version", action="version", version=f"ffadapt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as e:
            if e.name == f"{__package__}.commands.{name}":
                continue  # subcommand not available in this build
            raise
        module.register(sub)
    return parser


class _ArgumentError(Exception):
    pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 success, 2 bad input or failed run)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FFAdaptError as e:
        print(f"ffadapt {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ffadapt {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
