"""SIGINT and SIGTERM, held back while what was simulated is being written.

A command that simulates keeps what it simulated whenever the user stops it. Inside
:func:`deferred` a SIGINT (Ctrl-C) or SIGTERM is recorded, not raised: the writes that make
the outputs (run files, summary, figures, the rename of a staged run directory) finish,
and the command then says what it kept and ends (:func:`take` tells it which signals came).
Only inside :func:`delivered` — around a simulation loop, which keeps its rows when it is
stopped — does a signal raise :class:`KeyboardInterrupt` (:class:`Terminated` for
SIGTERM) where it arrives, as Python's own Ctrl-C does.

Outside both, a signal behaves as usual. Only the main thread receives signals, so both
are no-ops elsewhere; a signal that is ignored (``SIG_IGN``) or handled by someone else's
function is left alone.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

#: the signals that stop a command (the exit code is 128 + the number: 130, 143)
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where it arrives (every KeyboardInterrupt handler keeps what it has)."""


_received: list[int] = []  # every signal since reset(): the exit code says which came
_pending: list[int] = []  # held back inside deferred(), not yet taken
_held = 0  # depth of deferred()
_delivering = 0  # depth of delivered()


def _handler(signum: int, frame: FrameType | None) -> None:
    """Record the signal; raise it unless it is held back."""
    _received.append(signum)
    if _held and not _delivering:
        _pending.append(signum)
        return
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _ours(handler: object) -> bool:
    return handler is _handler


def _replaceable(signum: int, handler: object) -> bool:
    """Whether ours may stand in for ``handler``: Python's defaults, not SIG_IGN or a user's."""
    if signum == signal.SIGINT:
        return handler is signal.default_int_handler
    return handler == signal.SIG_DFL


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """Our handler for SIGINT and SIGTERM over the block (the command line's whole command).

    Where Python's defaults stand; a signal ignored or handled by the caller keeps its
    handler. Outside :func:`deferred` the handler raises as Python's would (SIGTERM as
    :class:`Terminated`, which every ``KeyboardInterrupt`` handler treats as Ctrl-C).
    """
    if not _main_thread():
        yield
        return
    mine = {}
    for signum in SIGNALS:
        handler = signal.getsignal(signum)
        if _replaceable(signum, handler):
            mine[signum] = signal.signal(signum, _handler)
    try:
        yield
    finally:
        for signum, handler in mine.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back over the block: recorded (:func:`pending`), not raised.

    Nested blocks share one record. The caller ends its work and then :func:`take` s the
    signals (and says what it kept) or :func:`honour` s them.
    """
    global _held
    if not _main_thread():
        yield
        return
    mine = {}
    if _held == 0:
        for signum in SIGNALS:
            handler = signal.getsignal(signum)
            if not _ours(handler) and _replaceable(signum, handler):
                mine[signum] = signal.signal(signum, _handler)
    _held += 1
    try:
        yield
    finally:
        _held -= 1
        for signum, handler in mine.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def delivered() -> Iterator[None]:
    """Raise SIGINT and SIGTERM where they arrive over the block (a simulation loop).

    Inside :func:`deferred`, a signal that is already pending is raised at once: the loop
    does not start.
    """
    global _delivering
    if _held and _pending:
        raise Terminated() if signal.SIGTERM in _pending else KeyboardInterrupt()
    _delivering += 1
    try:
        yield
    finally:
        _delivering -= 1


def pending() -> list[int]:
    """The signals held back and not yet taken (a copy)."""
    return list(_pending)


def take() -> list[int]:
    """The signals held back, which the caller now answers for (the record is cleared)."""
    out = list(_pending)
    _pending.clear()
    return out


def honour() -> None:
    """Raise the held-back signals now, as they would have been raised on arrival."""
    signals = take()
    if signals:
        raise Terminated() if signal.SIGTERM in signals else KeyboardInterrupt()


def received() -> list[int]:
    """Every SIGINT and SIGTERM our handler saw since :func:`reset` (held or raised)."""
    return list(_received)


def reset() -> None:
    """Forget the signals received and held (a new command starts)."""
    _received.clear()
    _pending.clear()


def describe(signals: list[int]) -> str:
    """``"SIGTERM"`` if one of ``signals`` is SIGTERM, else ``"Ctrl-C"`` (for messages)."""
    return "SIGTERM" if signal.SIGTERM in signals else "Ctrl-C"


def call_deferred(fn: Callable[[], Any]) -> Any:
    """``fn()`` with SIGINT and SIGTERM held back, then raised if one came."""
    with deferred():
        out = fn()
    honour()
    return out
