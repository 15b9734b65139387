"""The ``ffadapt`` command line: ``ffadapt <subcommand> ...``.

Each subcommand lives in :mod:`ffadapt.cli` as a module with ``register(subparsers)``
(adds its parser and sets ``func``). Errors from ffadapt (bad input, a diverged run) are
printed as one line on stderr with exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import NoReturn

from .. import interrupts
from .._version import __version__
from ..exceptions import FFAdaptError, Interrupted

#: subcommand modules under ffadapt.cli, in the order ``--help`` lists them
SUBCOMMANDS = ("model", "simulate", "replay", "bench", "sweep")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2, like every other bad input.

    The line is ``PROG: error: ...``; the usage is left to ``--help``.
    """

    def error(self, message: str) -> NoReturn:
        first = message.splitlines()[0] if message else "bad arguments"
        self.exit(2, f"{self.prog}: error: {first} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``ffadapt`` parser with one subparser per module of :data:`SUBCOMMANDS`.

    A subcommand module missing from this build is left out; any other import error is raised.
    """
    parser = _Parser(
        prog="ffadapt",
        description="Adaptive control of a free-floating space robot (inverted chain approach).",
    )
    parser.add_argument("--version", action="version", version=f"ffadapt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f".{name}", __package__)
        except ModuleNotFoundError as e:
            if e.name == f"{__package__}.{name}":
                continue  # subcommand not available in this build
            raise
        module.register(sub)
    return parser


#: SIGTERM as raised where it arrives (:mod:`ffadapt.interrupts`); every
#: ``KeyboardInterrupt`` handler (the simulator's, the sweep's) keeps what was finished for
#: it as for Ctrl-C
Terminated = interrupts.Terminated


#: exit codes of an interrupted command (the shell's 128 + signal number)
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


#: modules loaded before the command with SIGINT held back: trimesh (through yourdfpy)
#: catches BaseException around its optional imports, so a Ctrl-C then was lost, and an
#: extension module interrupted while it initialises fails with another error
STARTUP_IMPORTS = ("yourdfpy", "pinocchio")


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold SIGINT back over the block, then raise the KeyboardInterrupt it meant.

    Left alone off the main thread and where SIGINT is ignored or handled by the caller.
    """
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    arrived: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: arrived.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if arrived:
        raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI on ``argv`` (default: ``sys.argv[1:]``).

    Returns:
        The exit code: 0 success, 2 bad input or failed run, 130/143 interrupted by
        SIGINT/SIGTERM after keeping what was finished.
    """
    try:
        os.getcwd()
    except OSError:  # deleted under the shell: relative paths would fail deep inside
        print("ffadapt: error: the current directory no longer exists", file=sys.stderr)
        return 2
    try:
        with _sigint_held():  # the modules the command needs, and the parser
            for name in STARTUP_IMPORTS:
                importlib.import_module(name)
            parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:  # Ctrl-C while the modules load: nothing was done yet
        print("ffadapt: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    if not getattr(args, "func", None):
        parser.print_help()
        print("ffadapt: error: no command given (see ffadapt --help)", file=sys.stderr)
        return 2
    interrupts.reset()
    try:
        with interrupts.installed():  # SIGINT and SIGTERM: held back while outputs are written
            return int(args.func(args) or 0)
    except Interrupted as e:  # the command kept what it had finished and says where
        print(f"ffadapt {args.command}: {e}", file=sys.stderr)
        return _exit_code()
    except FFAdaptError as e:
        print(f"ffadapt {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a path the system refuses (too long, a loop of links, no access)
        where = f"{e.filename}: " if e.filename else ""
        print(f"ffadapt {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ffadapt {args.command}: interrupted", file=sys.stderr)
        return _exit_code()
    except Exception:
        if not interrupts.received():
            raise
        # a library caught the interrupt inside its import and raised another error
        print(f"ffadapt {args.command}: interrupted", file=sys.stderr)
        return _exit_code()


def _exit_code() -> int:
    """130 for Ctrl-C, 143 when a SIGTERM came."""
    return EXIT_SIGTERM if signal.SIGTERM in interrupts.received() else EXIT_SIGINT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
