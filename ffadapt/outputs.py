"""Where commands write, checked before they write: nothing of the user's is lost.

The rules every command follows (``docs/promises.md`` lists the tests that hold them):

* an output never replaces one of the command's own inputs, whatever the flags (a replay
  written onto the run file it shows, a run directory inside the file it reads);
* an existing file is replaced only with ``--force`` (``force=True``);
* a directory a command fills is new, empty, or one the command made before (its marker
  file is there: ``summary.json`` for a run directory, ``config.toml`` for a sweep);
  anything else is refused, even with ``--force`` for a sweep, whose ``--force`` means
  "discard the old draws";
* only a regular file (or a symbolic link, replaced itself, never followed) is ever
  replaced: a device, a FIFO or a socket where an output goes is refused, ``--force`` or
  not, and checked again when the file is renamed into place (:func:`replacing`);
* a write that fails (a full disk, a file-size limit, permissions) is one line
  (:class:`~ffadapt.exceptions.OutputError`) and leaves no temporary file behind;
* the checks run before any simulation, so a refused command has written nothing.
"""

from __future__ import annotations

import contextlib
import functools
import os
import secrets
import stat
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar, cast

from .exceptions import ConfigError, OutputError

#: what :func:`file_kind` calls each kind of name, by ``stat`` test
_KINDS = (
    (stat.S_ISREG, "regular file"),
    (stat.S_ISLNK, "symbolic link"),
    (stat.S_ISDIR, "directory"),
    (stat.S_ISFIFO, "FIFO"),
    (stat.S_ISSOCK, "socket"),
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
)


def file_kind(path: str | os.PathLike[str]) -> str | None:
    """What ``path`` names, without following a symbolic link (None: nothing there).

    One of ``"regular file"``, ``"directory"``, ``"symbolic link"``, ``"FIFO"``,
    ``"socket"``, ``"character device"``, ``"block device"``; None also where the name
    cannot be looked at.
    """
    try:
        mode = os.lstat(path).st_mode
    except (OSError, ValueError):  # ValueError: a NUL byte in the name
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "special file")


def check_replaceable(path: str | os.PathLike[str], what: str = "output file") -> None:
    """Refuse a name that holds something other than a regular file or a symbolic link.

    A directory, a device, a FIFO or a socket is never replaced by a file, whatever the
    flags: replacing ``/dev/null`` or a pipe another program reads breaks the machine.

    Raises:
        OutputError: one line naming the path and what it holds.
    """
    kind = file_kind(path)
    if kind not in (None, "regular file", "symbolic link"):
        problem = f"a {kind}, not a regular file: ffadapt replaces only regular files"
        raise OutputError(path, f"{what} {path} is {problem}", problem)


def write_error(path: str | os.PathLike[str], e: OSError) -> OutputError:
    """The one-line :class:`OutputError` of a failed write or directory creation."""
    reason = e.strerror or str(e)
    return OutputError(path, f"cannot write {path}: {reason}", f"cannot write: {reason}")


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except (OSError, RuntimeError):  # RuntimeError: a loop of symbolic links
        return False


_F = TypeVar("_F", bound=Callable[..., Any])


def _path_errors(what: str) -> Callable[[_F], _F]:
    """Turn an OSError from looking at a path into a one-line :class:`OutputError`.

    A name too long, a loop of links, a folder that cannot be searched: ``Path.exists`` and
    ``Path.is_dir`` raise these (a decorator of the checks below).
    """

    def wrap(fn: _F) -> _F:
        @functools.wraps(fn)
        def checked(path: Any, *args: Any, **kwargs: Any) -> Any:
            try:
                return fn(path, *args, **kwargs)
            except OSError as e:
                name = kwargs.get("what", what)
                raise OutputError(path, f"{name} {path}: {e.strerror or e}") from e
            except RuntimeError as e:  # Path.resolve on a loop of symbolic links (3.10-3.12)
                name = kwargs.get("what", what)
                raise OutputError(path, f"{name} {path}: a loop of symbolic links") from e

        return cast(_F, checked)

    return wrap


@_path_errors("output file")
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
    check_replaceable(p, what)
    if p.exists() and not force:
        raise ConfigError(f"{what} {p} exists (use --force to replace it)")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"{what} {p}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{what} {p}: directory {parent} is not writable")
    return p


@_path_errors("output directory")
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


@contextlib.contextmanager
def replacing(path: str | os.PathLike[str], *, fsync: bool = False) -> Iterator[Path]:
    """A temporary file beside ``path`` to write, renamed onto ``path`` when the block ends.

    The temporary file does not exist yet: the block creates it (``open(tmp, "xb")``,
    ``np.savez``, ``pq.write_table``, ...). When the block succeeds it is renamed into place
    (after an ``fsync`` if asked); when it raises, or the rename is refused, it is removed.
    A file already at ``path`` is replaced whole, a symbolic link there is replaced itself
    (never followed), and anything else there (a directory, a device, a FIFO, a socket) is
    refused, checked again just before the rename.

    Raises:
        OutputError: the write failed (a full disk, a file-size limit, permissions) or
            ``path`` holds something that is not a regular file; nothing was replaced.
    """
    p = Path(path)
    tmp = p.parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        yield tmp
        if fsync:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        check_replaceable(p)
        os.replace(tmp, p)
    except OSError as e:
        raise write_error(p, e) from e
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def write_atomic(path: str | os.PathLike[str], data: bytes | str, *, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A file already there is replaced whole; a symbolic link there is replaced itself, never
    followed (so nothing outside the folder changes); a reader never sees half a file; a
    name holding anything but a regular file is refused (:func:`replacing`). ``fsync``:
    flush the data to disk before the rename (a restart after a crash finds it whole).

    Raises:
        OutputError: the file cannot be written (the temporary file is removed).
    """
    p = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with replacing(p, fsync=fsync) as tmp:
        with open(tmp, "xb") as f:  # "x": never someone else's file; honours the umask
            f.write(raw)
    return p


def make_dirs(path: str | os.PathLike[str], what: str = "output directory") -> Path:
    """Create the directory ``path`` and its parents (nothing if it exists).

    Raises:
        OutputError: it cannot be created (one line naming it and why).
    """
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(p, f"{what} {p} cannot be written: {e.strerror or e}") from e
    if not p.is_dir():
        raise OutputError(p, f"{what} {p} exists and is not a directory")
    return p


def check_writable(path: str | os.PathLike[str], what: str = "output directory") -> None:
    """Refuse a directory in which a file cannot be created (a probe file, removed at once).

    Raises:
        OutputError: naming the directory and the reason (read-only, permissions, ...).
    """
    p = Path(path)
    probe = p / f".write-test-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        with open(probe, "xb"):
            pass
    except OSError as e:
        raise OutputError(p, f"{what} {p} cannot be written: {e.strerror or e}") from e
    finally:
        with contextlib.suppress(OSError):
            probe.unlink(missing_ok=True)


@_path_errors("output directory")
def check_layout(folder: Path, *, files: Iterable[str] = (), dirs: Iterable[str] = ()) -> None:
    """Refuse, before anything is written, names in ``folder`` that hold the wrong kind.

    ``files`` will be written as files (refused where a directory, a device, a FIFO or a
    socket stands: only regular files are replaced), ``dirs`` filled as directories
    (refused where a file or a symbolic link stands: writing into a link would change what
    lies outside ``folder``).

    Raises:
        ConfigError: one line naming the path.
    """
    for name in files:
        p = folder / name
        if p.is_dir() and not p.is_symlink():
            raise ConfigError(f"{p} is a directory, where this command writes a file")
        kind = file_kind(p)
        if kind not in (None, "regular file", "symbolic link"):
            raise OutputError(p, f"{p} is a {kind}, where this command writes a file")
    for name in dirs:
        p = folder / name
        if p.is_symlink():
            raise ConfigError(f"{p} is a symbolic link, where this command writes a directory")
        if p.exists() and not p.is_dir():
            raise ConfigError(f"{p} is a file, where this command writes a directory")


# --------------------------------------------------------------------------- run directories

#: prefixes of the folders a :class:`StagedDirectory` keeps inside its directory while it
#: writes and swaps (left behind only by a process that was killed; the next one removes them)
STAGING_PREFIX, REPLACED_PREFIX = ".ffadapt-staging-", ".ffadapt-replaced-"


class StagedDirectory:
    """A directory whose outputs are replaced together: all from one run, or the old ones.

    :meth:`open` locks the directory (a second writer is refused) and chooses where the
    outputs go. A directory that holds none of ``ours`` is written in place (a reader sees
    the outputs appear, all of this run). One that holds earlier outputs is left as it is
    while the new ones are written into a staging folder inside it; :meth:`commit` then
    moves the old outputs out and the new ones in (a few renames, with SIGINT and SIGTERM
    held back by the caller) and removes the old ones; :meth:`discard` removes the staging
    folder instead, leaving the old outputs untouched. Names that are not ``ours`` (a
    user's notes) are left in place in both cases.

    Args:
        path: the directory (it must exist: :func:`make_dirs`).
        ours: the relative paths the command writes, this time or any earlier time (every
            figure format, every run's folder), e.g. ``"adaptive/trajectory.npz"``.

    Attributes:
        target: where to write now (``path`` or the staging folder), set by :meth:`open`.
        staged: whether the outputs are being staged (earlier outputs are there).
    """

    def __init__(self, path: str | os.PathLike[str], ours: Iterable[str]) -> None:
        """Name the directory and its outputs; nothing is touched yet."""
        self.path = Path(path)
        self.ours = tuple(dict.fromkeys(ours))
        self.target = self.path
        self.staged = False
        self._lock: int | None = None

    def open(self) -> Path:
        """Lock the directory, remove what a killed writer left, choose :attr:`target`.

        Raises:
            OutputError: another process writes the directory now, or it cannot be written.
        """
        self._lock = lock_directory(self.path)
        try:
            for stale in self.path.iterdir():
                if stale.name.startswith((STAGING_PREFIX, REPLACED_PREFIX)) and stale.is_dir():
                    _remove_tree(stale)
            self.staged = any(os.path.lexists(self.path / name) for name in self.ours)
            if self.staged:
                self.target = self.path / f"{STAGING_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
                self.target.mkdir()
        except OSError as e:
            self.close()
            raise write_error(self.path, e) from e
        except BaseException:
            self.close()
            raise
        return self.target

    def commit(self) -> None:
        """Put the staged outputs in place of the old ones (nothing to do when not staged).

        Raises:
            OutputError: a name of ``ours`` holds something other than a regular file now
                (nothing is moved), or a rename failed (what was moved is moved back).
        """
        if not self.staged:
            return
        for name in self.ours:  # only regular files (or links) go, whatever appeared since
            kind = file_kind(self.path / name)
            if kind not in (None, "regular file", "symbolic link"):
                raise OutputError(
                    self.path / name,
                    f"{self.path / name} is a {kind}, where this command writes a file",
                )
        trash = self.path / f"{REPLACED_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
        moved: list[tuple[Path, Path]] = []  # (from, to), to undo a failed commit
        new = sorted(p for p in self.target.rglob("*") if not p.is_dir() or p.is_symlink())
        try:
            trash.mkdir()
            for name in self.ours:
                old = self.path / name
                if os.path.lexists(old):
                    (trash / name).parent.mkdir(parents=True, exist_ok=True)
                    os.rename(old, trash / name)
                    moved.append((old, trash / name))
            for src in new:
                dst = self.path / src.relative_to(self.target)
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.rename(src, dst)
                moved.append((src, dst))
        except OSError as e:
            for src, dst in reversed(moved):
                with contextlib.suppress(OSError):
                    os.rename(dst, src)
            _remove_tree(trash)
            raise write_error(self.path, e) from e
        # folders of old outputs that held nothing else (a run this comparison did not make)
        for name in self.ours:
            for parent in Path(name).parents:
                if str(parent) != ".":
                    with contextlib.suppress(OSError):
                        (self.path / parent).rmdir()  # only if empty
        _remove_tree(trash)
        _remove_tree(self.target)
        self.target, self.staged = self.path, False

    def discard(self) -> None:
        """Remove the staging folder: the old outputs stay as they were."""
        if self.staged:
            _remove_tree(self.target)
            self.target, self.staged = self.path, False

    def close(self) -> None:
        """Release the lock (the process's exit releases it too)."""
        if self._lock is not None:
            with contextlib.suppress(OSError):
                os.close(self._lock)
            self._lock = None

    def __enter__(self) -> StagedDirectory:
        """:meth:`open` it."""
        self.open()
        return self

    def __exit__(self, kind: object, value: object, traceback: object) -> None:
        """Commit if the block succeeded, else discard; release the lock."""
        try:
            if kind is None:
                self.commit()
            else:
                self.discard()
        finally:
            self.close()


def lock_directory(path: str | os.PathLike[str]) -> int | None:
    """An exclusive ``flock`` on the directory itself: its file descriptor, or None.

    ``os.close`` it to release the lock (the process's exit does too); None where there is
    no ``fcntl`` (not POSIX).

    Raises:
        OutputError: another process holds it, or the directory cannot be opened.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as e:
        raise OutputError(path, f"output directory {path} cannot be written: {e.strerror}") from e
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        raise OutputError(
            path, f"output directory {path} is being written by another ffadapt process; "
            "wait for it to end or choose another directory"
        ) from e  # fmt: skip
    return fd


def _remove_tree(path: Path) -> None:
    """Remove a folder this module made (links inside are removed, never followed)."""
    import shutil

    shutil.rmtree(path, ignore_errors=True)
