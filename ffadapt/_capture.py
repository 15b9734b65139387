"""Native libraries' own messages on standard error, captured instead of shown.

Pinocchio's URDF parser (urdfdom, through console_bridge) prints its complaints straight to
the process's file descriptor 2, ahead of and apart from the one-line error ffadapt gives.
:func:`native_stderr` redirects that descriptor to a temporary file around a call and hands
back what was written, for the caller to fold into its own message.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator


class Captured:
    """What a native call wrote to standard error (``text``, after the ``with`` block)."""

    text: str = ""

    def first_line(self) -> str:
        """The first non-empty line, stripped ("" if none)."""
        for line in self.text.splitlines():
            if line.strip():
                return line.strip()
        return ""


@contextlib.contextmanager
def native_stderr() -> Iterator[Captured]:
    """Redirect file descriptor 2 to a temporary file for the ``with`` block.

    Falls back to not capturing where the descriptor cannot be duplicated (e.g. no fd 2).
    """
    out = Captured()
    try:
        saved = os.dup(2)
    except OSError:
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stderr.flush()
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read().decode(errors="replace")


#: lines of a native exception's text that say where in the library's source it was raised
_WHERE = ("From file:", "in function:", "at line:", "Hint:")


def native_message(error: BaseException | str) -> str:
    """The one line of a native library's exception text that says what is wrong.

    Pinocchio and coal raise with several lines — the C++ source file and function (paths of
    the machine the wheel was built on, ``/project/src/mesh_loader/assimp.cpp``), the line,
    the message, a hint; only the message and what follows it (assimp's reason) are kept,
    joined on one line.
    """
    text = str(error)
    lines = [s.strip() for s in text.splitlines() if s.strip()]
    kept = [s for s in lines if not s.startswith(_WHERE)]
    kept = [s.removeprefix("message:").strip() for s in kept]
    if not kept:
        return type(error).__name__ if isinstance(error, BaseException) else ""
    return "; ".join(kept)
