"""Where commands write, checked before they write: nothing of the user's is lost.

The rules every command follows (``docs/promises.md`` lists the tests that hold them):

* an output never replaces one of the command's own inputs, whatever the flags (a replay
  written onto the run file it shows, a run directory inside the file it reads);
* an existing file is replaced only with ``--force`` (``force=True``);
* a directory a command fills is new, empty, or one the command made before (its marker
  file is there: ``summary.json`` for a run directory, ``config.toml`` for a sweep);
  anything else is refused, even with ``--force`` for a sweep, whose ``--force`` means
  "discard the old draws";
* the checks run before any simulation, so a refused command has written nothing.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterable
from pathlib import Path

from .exceptions import ConfigError


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def check_output_file(
    path: str | os.PathLike[str],
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
    force: bool = False,
    what: str = "output file",
) -> Path:
    """``path`` as a file the command may write.

    Args:
        path: the file to be written.
        inputs: files the command reads (never replaced).
        force: replace an existing file that is not an input.
        what: how messages name the file (e.g. ``"--html file"``).

    Raises:
        ConfigError: one line naming the file and why it may not be written.
    """
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise ConfigError(f"{what}: expected a file path, got {path!r}")
    p = Path(path)
    for source in inputs:
        if _same(p, Path(source)):
            raise ConfigError(f"{what} {p} is an input of this command; choose another path")
    if p.is_dir():
        raise ConfigError(f"{what} {p} is a directory")
    if p.exists() and not force:
        raise ConfigError(f"{what} {p} exists (use --force to replace it)")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"{what} {p}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{what} {p}: directory {parent} is not writable")
    return p


def check_output_dir(
    path: str | os.PathLike[str],
    *,
    marker: str,
    inputs: Iterable[str | os.PathLike[str]] = (),
    what: str = "output directory",
) -> Path:
    """``path`` as a directory the command may fill: new, empty, or holding ``marker``.

    Raises:
        ConfigError: it is a file, an input or inside one, or a non-empty directory
            without the marker (someone else's files).
    """
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise ConfigError(f"{what}: expected a directory path, got {path!r}")
    p = Path(path)
    for source in inputs:
        s = Path(source)
        if _same(p, s) or (s.is_file() and p.resolve().is_relative_to(s.resolve())):
            raise ConfigError(f"{what} {p} is an input of this command; choose another path")
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} {p} exists and is not a directory")
    if p.is_dir() and any(p.iterdir()) and not (p / marker).exists():
        raise ConfigError(
            f"{what} {p} is not empty and was not written by ffadapt (no {marker}); "
            "choose a new or empty directory"
        )
    return p


def write_atomic(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A file already there is replaced whole; a symbolic link there is replaced itself, never
    followed (so nothing outside the folder changes); a reader never sees half a file.

    Raises:
        OSError: the folder cannot be written (the temporary file is removed).
    """
    p = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    tmp = p.parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "xb") as f:  # "x": never someone else's file; honours the umask
            f.write(raw)
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def check_layout(folder: Path, *, files: Iterable[str] = (), dirs: Iterable[str] = ()) -> None:
    """Refuse, before anything is written, names in ``folder`` that hold the wrong kind.

    ``files`` will be written as files (refused where a directory stands), ``dirs`` filled
    as directories (refused where a file or a symbolic link stands: writing into a link
    would change what lies outside ``folder``).

    Raises:
        ConfigError: one line naming the path.
    """
    for name in files:
        p = folder / name
        if p.is_dir() and not p.is_symlink():
            raise ConfigError(f"{p} is a directory, where this command writes a file")
    for name in dirs:
        p = folder / name
        if p.is_symlink():
            raise ConfigError(f"{p} is a symbolic link, where this command writes a directory")
        if p.exists() and not p.is_dir():
            raise ConfigError(f"{p} is a file, where this command writes a directory")
