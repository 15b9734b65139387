"""Checks and conversions shared where data enters or leaves the package.

* :func:`check_vector`: a state, reference or parameter vector as a float array of the
  expected size with finite entries, else :class:`~ffadapt.exceptions.StateError` naming it.
* :func:`finite_or_null`: figures made ready for strict JSON (NaN and ±inf as ``null``).
* :func:`check_type`, :func:`real`, :func:`finite_real`, :func:`whole`, :func:`check_flag`
  and :func:`check_path`: arguments of public functions, refused with a
  :class:`~ffadapt.exceptions.ConfigError` naming them instead of failing deeper inside
  (numpy scalars are numbers and bools; integers beyond the floats are refused).
* :func:`real_array`: what a user's code returns (a controller's torque) as a new float
  array, or None where it is not real numbers.
* :func:`input_problem`, :func:`read_regular_file`, :func:`load_json`: inputs read without
  ever opening a FIFO or a device, and JSON nested too deep refused as a ValueError.
"""

from __future__ import annotations

import json
import math
import os
import stat
from typing import Any, TypeVar

import numpy as np

from .exceptions import ConfigError, StateError

_T = TypeVar("_T")


#: magnitudes beyond any space robot (a space station is ~4e5 kg, ~1e8 kg m^2, ~100 m), for
#: URDFs and sweep ranges: larger numbers are typing errors, and the dynamics lose all
#: precision with them
MAX_LENGTH = 1e4  # [m] joint origins and centres of mass from their frames
MAX_MASS = 1e9  # [kg] one link
MAX_INERTIA = 1e12  # [kg m^2] one entry of a link's rotational inertia


def check_vector(x: object, size: int, name: str) -> np.ndarray:
    """``x`` as a float array of shape ``(size,)`` with finite entries.

    Args:
        x: array-like of ``size`` numbers.
        size: the expected length.
        name: the argument's name, for the error.

    Raises:
        StateError: ``x`` has another shape, or a NaN or infinite entry.
    """
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError) as e:  # OverflowError: 10**400
        raise StateError(name, f"not a vector of numbers ({type(x).__name__})") from e
    if a.shape != (size,):
        raise StateError(name, f"shape {a.shape} but expected ({size},)")
    if not np.all(np.isfinite(a)):
        raise StateError(name, "non-finite entry")
    return a


def input_problem(path: str | os.PathLike[str], directory: bool = False) -> str | None:
    """Why ``path`` cannot be read as an input file (a directory too if ``directory``).

    None when it is a regular file (through symbolic links), or a directory where allowed;
    else ``"no such file"``, ``"not a regular file (a FIFO)"``, or ``"cannot be read: ..."``
    for what the system refuses to look at (a name too long, a loop of links). A FIFO or a
    device is never opened: reading one blocks or never ends.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "no such file" + (" or directory" if directory else "")
    except (OSError, ValueError) as e:  # ValueError: a NUL byte in the name
        return f"cannot be read: {getattr(e, 'strerror', None) or e}"
    if stat.S_ISREG(mode) or (directory and stat.S_ISDIR(mode)):
        return None
    kind = "a directory" if stat.S_ISDIR(mode) else (
        "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"
    )  # fmt: skip
    return f"not a regular file ({kind})"


def read_regular_file(path: str | os.PathLike[str], max_bytes: int) -> bytes | None:
    """The bytes of the regular file ``path``, or None.

    None: missing, not a regular file, larger than ``max_bytes``, or unreadable.

    Opened without blocking and checked on the open file: a FIFO put where a file was
    expected (a sweep's part) is never waited on, whenever it appeared.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except (OSError, ValueError):
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > max_bytes:
            return None
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)
        return data if len(data) <= max_bytes else None
    except OSError:
        return None
    finally:
        os.close(fd)


def load_json(text: str | bytes) -> Any:
    """``json.loads(text)``; :class:`ValueError` also for input nested too deep to parse.

    A document nested 100 000 levels deep made the parser raise RecursionError.
    """
    try:
        return json.loads(text)
    except RecursionError as e:
        raise ValueError("JSON nested too deeply") from e


def check_unit_quaternion(x: np.ndarray, name: str, tol: float = 1e-6) -> None:
    """Refuse a quaternion whose norm is not 1 within ``tol``.

    Raises:
        StateError: ``| |x| - 1 | > tol``.
    """
    nq = float(np.sqrt(x @ x))
    if abs(nq - 1.0) > tol:
        raise StateError(name, f"quaternion has norm {nq:.8g}, expected 1 (tolerance {tol})")


def finite_or_null(x: Any) -> Any:
    """``x`` ready for ``json.dumps(..., allow_nan=False)``, non-finite floats as ``None``.

    NaN and ±inf (undefined figures, e.g. an error over an empty final second) become
    ``None`` (JSON ``null``), so that any JSON reader takes the file.

    Recurses into dicts, lists and tuples (a tuple becomes a list); numpy scalars become
    the Python numbers they hold. Anything else is returned as it is.
    """
    if isinstance(x, dict):
        return {k: finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_null(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def brief(x: object, width: int = 60) -> str:
    """A one-line ``repr`` of ``x`` of at most ``width`` characters, for messages."""
    text = " ".join(repr(x).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def check_type(x: _T, types: type | tuple[type, ...], name: str) -> _T:
    """``x`` if it is an instance of ``types``, else :class:`ConfigError` naming ``name``."""
    if not isinstance(x, types):
        expected = (
            " or ".join(t.__name__ for t in types) if isinstance(types, tuple) else types.__name__
        )
        raise ConfigError(f"{name}: expected {expected}, got {type(x).__name__} {brief(x)}")
    return x


def real(x: object, name: str) -> float:
    """``x`` as a float (a real number, not a bool or a string), else :class:`ConfigError`.

    Python and numpy numbers are taken (``np.float32``, ``np.int64``); an integer beyond
    the floats (``10**400``) is refused, naming ``name``. NaN and infinities pass (callers
    check ranges).
    """
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name}: expected a number, got {type(x).__name__} {brief(x)}")
    try:
        return float(x)
    except OverflowError as e:
        raise ConfigError(f"{name}: {brief(x, 30)} is beyond any floating-point number") from e


def finite_real(x: object, name: str, *, positive: bool = False, low: float | None = None) -> float:
    """``x`` as a finite float (:func:`real`), ``> 0`` if ``positive``, ``>= low`` if given.

    Raises:
        ConfigError: naming ``name``, the value and what was expected.
    """
    value = real(x, name)
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value!r}: expected a finite number")
    if positive and not value > 0:
        raise ConfigError(f"{name} = {value!r}: expected a positive number")
    if low is not None and not value >= low:
        raise ConfigError(f"{name} = {value!r}: expected a number >= {low:g}")
    return value


def whole(
    x: object, name: str, *, low: int | None = None, high: int | None = None, floats: bool = False
) -> int:
    """``x`` as an int in ``[low, high]``, else :class:`ConfigError` naming ``name``.

    Python and numpy integers are taken, never a bool; a float only with ``floats`` and only
    if it is whole (``2.0``, not ``2.5``).
    """
    if isinstance(x, (bool, np.bool_)):
        raise ConfigError(f"{name}: expected a whole number, got {type(x).__name__} {brief(x)}")
    if isinstance(x, (float, np.floating)) and floats:
        if not (math.isfinite(x) and float(x).is_integer()):
            raise ConfigError(f"{name} = {brief(x)}: expected a whole number")
        x = int(x)
    if not isinstance(x, (int, np.integer)):
        raise ConfigError(f"{name}: expected a whole number, got {type(x).__name__} {brief(x)}")
    value = int(x)
    if low is not None and value < low:
        raise ConfigError(f"{name} = {value}: expected a whole number >= {low}")
    if high is not None and value > high:
        raise ConfigError(f"{name} = {brief(value, 30)}: at most {high:.3g}")
    return value


def real_array(x: object) -> np.ndarray | None:
    """A new float64 array of ``x`` if it holds real numbers, else None.

    Real numbers are integers and floats; bools, complex numbers, strings, Python objects and
    ragged sequences give None (the caller names what is wrong). The copy is the caller's:
    whoever gave ``x`` cannot change it afterwards.
    """
    if isinstance(x, np.ndarray):  # the hot path: a controller's torque
        return x.astype(np.float64) if x.dtype.kind in "iuf" else None
    try:
        a = np.asarray(x)
    except Exception:  # ragged lists, objects that refuse conversion
        return None
    if a.dtype.kind not in "iuf":
        return None
    return np.array(a, dtype=float)


def check_path(x: object, name: str) -> str | os.PathLike[str]:
    """``x`` if it is a path (a non-empty ``str`` or an ``os.PathLike``), else ConfigError."""
    if not isinstance(x, (str, os.PathLike)) or str(x) == "":
        raise ConfigError(f"{name}: expected a path, got {type(x).__name__} {brief(x)}")
    return x


def check_flag(x: object, name: str) -> bool:
    """``x`` as a bool (True, False or a numpy bool), else :class:`ConfigError` naming ``name``.

    ``"yes"``, 1 or None are refused: a flag given another value is a mistake, not a wish.
    """
    if not isinstance(x, (bool, np.bool_)):
        raise ConfigError(f"{name}: expected True or False, got {type(x).__name__} {brief(x)}")
    return bool(x)


def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the float array ``x`` is finite (the simulators' hot path).

    The dot product is the fast test (NaN and inf propagate); it overflows only for entries
    beyond ~1e154, which the exact test then clears.
    """
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())
