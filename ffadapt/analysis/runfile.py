"""The run file ``trajectory.npz``: one simulated run, one row per sample.

A run file is written by :func:`numpy.savez` and readable with
``np.load(path, allow_pickle=False)``: plain float and unicode arrays only, time on axis 0.
Its keys — shapes, units, meaning — are defined once, in :mod:`ffadapt.sim.schema`
(``docs/runfiles.md`` shows them as a table); this module reads, validates and writes files
of that schema.

Every array except those the schema marks as possibly NaN (``lyapunov``, ``lyapunov_paper``,
``clearance``, ``excitation``, ``a_hat``: NaN where not defined, never ±inf) must be finite,
and the quaternions of the poses must have unit norm within :data:`QUAT_TOL`. The key list
is exact: a missing or an unknown key is an error (extensions go into ``metadata``), and the
keys of an optional group (runs with a sensor or an actuator model) come together.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import OutputError, RunFileError
from ..outputs import replacing
from ..sim.schema import BY_NAME, GROUPS, NUM_PARAMS, SCHEMA
from ..validation import input_problem, load_json


def resolve_params(shape: tuple[int | str, ...]) -> tuple[int | str, ...]:
    """A schema shape with ``"p"`` resolved; ``"n"`` stays (each file's joint names give it)."""
    return tuple(NUM_PARAMS if d == "p" else d for d in shape)


#: keys that may hold NaN ("not defined"): the Lyapunov functions and the estimates of a
#: controller that has none, the clearance of a robot without collision shapes
_MAY_BE_NAN = tuple(k.name for k in SCHEMA if k.may_be_nan)
#: tolerance on the norm of a stored unit quaternion
QUAT_TOL = 1e-6
#: the most array data a run file may declare [bytes] (checked before anything is read)
MAX_RUN_BYTES = 4 * 2**30
#: file name of a run inside its directory
RUN_FILE_NAME = "trajectory.npz"

#: why a run stopped early (metadata ``stop_reason``, "" when complete): a joint beyond its
#: position limits; the damped least-squares inverse or the controller's rank check failed;
#: a non-finite state, torque or numerical failure; the controller raised or returned
#: outputs of the wrong size; the run was interrupted (Ctrl-C, SIGTERM)
STOP_REASONS = ("joint_limit", "singularity", "non_finite", "controller_error", "interrupted")

#: required metadata fields and the JSON types they may have
METADATA_FIELDS: dict[str, tuple[type, ...]] = {
    "ee_link": (str,),
    "joint_names": (list,),
    "dt": (int, float),  # integrator step [s]
    "mode": (str,),  # how the controller was run, e.g. "continuous" or "sampled"
    "control_rate": (int, float, type(None)),  # [Hz]; null when the controller is continuous
    "gains": (dict,),
    "versions": (dict,),
    "complete": (bool,),  # False when the run stopped early (diverged, interrupted)
    "message": (str,),  # why it stopped early ("" when complete)
    "stop_reason": (str,),  # the category of "message": one of STOP_REASONS, "" when complete
}

# key -> trailing shape ("n": joints); every key but the per-run constants has N rows in
# front (all from the schema, ffadapt.sim.schema)
_SAMPLED: dict[str, tuple[int | str, ...]] = {
    k.name: resolve_params(k.shape) for k in SCHEMA if k.per_row and k.group is None
}
_CONSTANT: dict[str, tuple[int, ...]] = {
    k.name: tuple(int(d) for d in resolve_params(k.shape))
    for k in SCHEMA
    if not k.per_row and k.name != "metadata"
}
#: optional sampled keys, by group: a group's keys are all present or all absent
OPTIONAL_GROUPS: dict[str, dict[str, tuple[int | str, ...]]] = {
    group: {name: resolve_params(BY_NAME[name].shape) for name in names}
    for group, names in GROUPS.items()
}
_OPTIONAL = {k: v for group in OPTIONAL_GROUPS.values() for k, v in group.items()}
_POSES = ("base_pose", "ee_pose", "ee_pose_des", "ee_pose_measured")
_JOINT_KEYS = ("phi", "dphi", "tau")
#: every key of a run file, in the order of :class:`Run`'s attributes
KEYS: tuple[str, ...] = (*_SAMPLED, *_CONSTANT, "metadata")
#: the optional keys (:data:`OPTIONAL_GROUPS`)
OPTIONAL_KEYS: tuple[str, ...] = tuple(_OPTIONAL)


@dataclass
class Run:
    """One run, as stored in ``trajectory.npz`` (see the module docstring for the keys).

    Build with :func:`load_run` or :meth:`from_mapping` (both validate); write with
    :func:`save_run`. ``metadata`` is the parsed JSON object.
    """

    t: np.ndarray
    base_pose: np.ndarray
    base_twist: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    tau: np.ndarray
    ee_pose: np.ndarray
    ee_twist: np.ndarray
    ee_pose_des: np.ndarray
    ee_twist_des: np.ndarray
    a_hat: np.ndarray
    lyapunov: np.ndarray
    lyapunov_paper: np.ndarray
    clearance: np.ndarray
    excitation: np.ndarray
    momentum: np.ndarray
    a_true: np.ndarray
    param_names: np.ndarray
    metadata: dict[str, Any]
    ee_pose_measured: np.ndarray | None = None
    ee_twist_measured: np.ndarray | None = None
    phi_measured: np.ndarray | None = None
    dphi_measured: np.ndarray | None = None
    tau_commanded: np.ndarray | None = None
    a_identified: np.ndarray | None = None
    momentum_estimate: np.ndarray | None = None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: object = "<run>") -> Run:
        """Validate ``data`` (arrays by key; ``metadata`` a dict or a JSON string) into a Run.

        Raises:
            RunFileError: naming ``source`` and the key that is wrong.
        """
        if not isinstance(data, Mapping):
            raise RunFileError(source, f"expected a mapping of arrays, got {type(data).__name__}")
        return cls(**_validate(data, str(source)))

    # ------------------------------------------------------------------ conveniences
    @property
    def num_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def n(self) -> int:
        """Number of arm joints."""
        return int(self.phi.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def complete(self) -> bool:
        """False when the run stopped early (see :attr:`message`)."""
        return bool(self.metadata["complete"])

    @property
    def message(self) -> str:
        """Why the run stopped early (empty when complete)."""
        return str(self.metadata["message"])

    @property
    def stop_reason(self) -> str:
        """The category of :attr:`message` (:data:`STOP_REASONS`; empty when complete)."""
        return str(self.metadata["stop_reason"])

    @property
    def joint_names(self) -> list[str]:
        """Arm joints in URDF order (the columns of ``phi``, ``dphi``, ``tau``)."""
        return list(self.metadata["joint_names"])

    @property
    def ee_link(self) -> str:
        """The end-effector link of ``ee_pose``."""
        return str(self.metadata["ee_link"])

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The run as the arrays stored in the file (``metadata`` as a 0-d JSON string)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out = {k: v for k, v in out.items() if v is not None}  # absent optional keys
        out["metadata"] = np.array(_dump_json(self.metadata, _raiser("<run>")))
        return out


# ---------------------------------------------------------------------- file access
def save_run(path: str | os.PathLike[str], run: Run | Mapping[str, Any]) -> Path:
    """Validate and write a run file atomically (temporary file in the same folder, then rename).

    Args:
        path: destination, conventionally ``.../trajectory.npz``.
        run: a :class:`Run`, or a mapping with every key of :data:`KEYS` (``metadata`` as
            a dict or a JSON string) and any groups of :data:`OPTIONAL_KEYS`.

    Returns:
        The path written.

    Raises:
        RunFileError: the data does not validate (nothing is written), the write failed
            (nothing is replaced), or ``path`` holds something other than a regular file
            (a device, a FIFO: only regular files are replaced).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise RunFileError("<run>", f"expected a path, got {type(path).__name__}")
    path = Path(path)
    if not isinstance(run, (Run, Mapping)):
        raise RunFileError(path, f"expected a Run or a mapping of arrays, got {type(run).__name__}")
    data = run.to_arrays() if isinstance(run, Run) else dict(run)
    valid = _validate(data, str(path))
    arrays = {key: valid[key] for key in (*KEYS, *OPTIONAL_KEYS) if key in valid}
    del arrays["metadata"]
    arrays["metadata"] = np.array(json.dumps(valid["metadata"]))
    try:
        with replacing(path) as tmp, open(tmp, "xb") as f:  # "xb": new, honours the umask
            np.savez(f, **arrays)  # a file object: savez does not append ".npz"
    except OutputError as e:  # a full disk, a file-size limit, a FIFO where the file goes
        raise RunFileError(path, e.problem) from e
    return path


def load_run(path: str | os.PathLike[str]) -> Run:
    """Read and validate a run file (with ``allow_pickle=False``).

    Raises:
        RunFileError: the file is missing or unreadable, or a key is missing, unknown, or has
            a wrong dtype, shape or value; the message names the key.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise RunFileError("<run>", f"expected a path, got {type(path).__name__}")
    path = Path(path)
    problem = input_problem(path)
    if problem is not None:  # missing, a directory, a FIFO or device (never opened)
        raise RunFileError(path, problem.replace("not a regular file", "not a file"))
    _check_headers(path)
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise RunFileError(path, f"not a readable .npz file: {e}") from e
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise RunFileError(path, "a single .npy array, not an .npz archive of named arrays")
    data: dict[str, Any] = {}
    with npz:
        for key in npz.files:
            try:
                data[key] = npz[key]
            except ValueError as e:  # object arrays refuse to load without pickle
                raise RunFileError(path, f"key {key!r} cannot be read without pickle: {e}") from e
            except Exception as e:  # zip/format errors inside the archive
                raise RunFileError(path, f"key {key!r} is unreadable: {e}") from e
    return Run(**_validate(data, str(path)))


def _check_headers(path: Path) -> None:
    """Refuse a file whose archive or ``.npy`` headers are unfit, before any array is read.

    Refused: a file that is not a zip archive, or whose members' ``.npy`` headers declare
    Python objects, more data than the member holds, or more than :data:`MAX_RUN_BYTES` in
    all once read (numbers counted as the float64 they become: a compressed member of a
    small file may hold gigabytes of float16).
    """
    if not zipfile.is_zipfile(path):
        with open(path, "rb") as f:
            npy = f.read(6) == b"\x93NUMPY"
        raise RunFileError(
            path,
            "a single .npy array, not an .npz archive of named arrays"
            if npy
            else "not a readable .npz file: no zip archive",
        )
    total = 0
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                key = info.filename.removesuffix(".npy")
                with zf.open(info) as f:
                    try:
                        version = np.lib.format.read_magic(f)
                        if version == (1, 0):
                            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
                        else:
                            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
                    except (ValueError, EOFError, OSError) as e:
                        raise RunFileError(
                            path, f"key {key!r} has no valid .npy header: {e}"
                        ) from e
                    header = f.tell()
                if dtype.hasobject:
                    raise RunFileError(
                        path, f"key {key!r} cannot be read without pickle: it holds Python objects"
                    )
                nbytes = math.prod(shape) * dtype.itemsize
                # what it becomes once read: every number key is converted to float64 (a
                # 3.9 MB archive of a compressed 4 GB float16 array asked for 15 GiB)
                loaded = math.prod(shape) * (
                    max(dtype.itemsize, 8) if dtype.kind in "biufc" else dtype.itemsize
                )
                if nbytes > info.file_size - header:
                    raise RunFileError(
                        path,
                        f"key {key!r} declares shape {shape} of {dtype} ({nbytes} bytes) but "
                        f"holds {info.file_size - header} bytes",
                    )
                total += loaded
                if total > MAX_RUN_BYTES:
                    raise RunFileError(
                        path, f"declares more than {MAX_RUN_BYTES} bytes of arrays; refused"
                    )
    except (zipfile.BadZipFile, OSError) as e:
        raise RunFileError(path, f"not a readable .npz file: {e}") from e


# ---------------------------------------------------------------------- validation
def _validate(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Check every key; return float64 arrays, a unicode ``param_names`` and a metadata dict."""
    fail = _raiser(source)
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise fail(f"missing key(s) {', '.join(map(repr, missing))}")
    unknown = sorted(set(data) - set(KEYS) - set(OPTIONAL_KEYS))
    if unknown:
        raise fail(f"unknown key(s) {', '.join(map(repr, unknown))}")
    present = [k for k in OPTIONAL_KEYS if k in data]
    for group, keys in OPTIONAL_GROUPS.items():
        have = [k for k in keys if k in data]
        if have and len(have) != len(keys):
            lacking = [k for k in keys if k not in data]
            raise fail(f"optional key(s) {', '.join(map(repr, lacking))} missing ({group} group)")

    metadata = _check_metadata(data["metadata"], fail)
    out: dict[str, Any] = {"metadata": metadata}
    arrays = {}
    for key in (*_SAMPLED, *present, "a_true"):
        a = np.asarray(data[key])
        if a.dtype.kind != "f":
            raise fail(f"key {key!r} has dtype {a.dtype}, expected float")
        arrays[key] = a.astype(np.float64, copy=False)
    names = np.asarray(data["param_names"])
    if names.dtype.kind != "U":
        raise fail(f"key 'param_names' has dtype {names.dtype}, expected unicode str")

    t = arrays["t"]
    if t.ndim != 1 or t.shape[0] == 0:
        raise fail(f"key 't' has shape {t.shape}, expected (N,) with N >= 1")
    N = t.shape[0]
    n = len(metadata["joint_names"])
    # when the three joint arrays agree among themselves, the names are what is wrong
    widths = {arrays[k].shape[1] if arrays[k].ndim == 2 else None for k in _JOINT_KEYS}
    if len(widths) == 1 and None not in widths and n not in widths:
        raise fail(
            f"metadata 'joint_names' has {n} names but 'phi', 'dphi', 'tau' have "
            f"{widths.pop()} columns"
        )
    for key, tail in (*_SAMPLED.items(), *((k, _OPTIONAL[k]) for k in present)):
        expected = (N, *(n if d == "n" else d for d in tail))
        if arrays[key].shape != expected:
            raise fail(f"key {key!r} has shape {arrays[key].shape}, expected {expected}")
    for key, shape in _CONSTANT.items():
        a = arrays[key] if key in arrays else names
        if a.shape != shape:
            raise fail(f"key {key!r} has shape {a.shape}, expected {shape}")

    for key, a in arrays.items():
        bad = ~np.isfinite(a)
        if key in _MAY_BE_NAN:
            bad &= ~np.isnan(a)  # NaN marks "not defined"; ±inf is still an error
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise fail(f"key {key!r} has a non-finite entry {a[idx]} at index {idx}")
    if N > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise fail(f"key 't' is not strictly increasing (t[{k}] = {t[k]}, t[{k + 1}] = {t[k + 1]})")
    for key in (k for k in _POSES if k in arrays):
        norm = np.linalg.norm(arrays[key][:, 3:], axis=1)
        err = np.abs(norm - 1.0)
        if err.max() > QUAT_TOL:
            k = int(np.argmax(err))
            raise fail(
                f"key {key!r} row {k} has quaternion norm {norm[k]:.9g}, expected 1 "
                f"(tolerance {QUAT_TOL:g})"
            )
    out.update(arrays)
    out["param_names"] = names
    return out


def _raiser(source: str) -> Callable[[str], RunFileError]:
    def fail(problem: str) -> RunFileError:
        return RunFileError(source, problem)

    return fail


def _check_metadata(raw: Any, fail: Callable[[str], RunFileError]) -> dict[str, Any]:
    if isinstance(raw, Mapping):
        try:
            meta = load_json(_dump_json(dict(raw), fail))  # what the file will hold
        except ValueError as e:
            raise fail(f"metadata cannot be written as JSON: {e}") from e
    else:
        a = np.asarray(raw)
        if a.shape != () or a.dtype.kind != "U":
            raise fail(
                f"key 'metadata' has dtype {a.dtype} and shape {a.shape}, "
                "expected a 0-d unicode str array holding JSON"
            )
        try:
            meta = load_json(str(a))
        except ValueError as e:  # not JSON, or nested too deep (it raised RecursionError)
            raise fail(f"key 'metadata' is not valid JSON: {e}") from e
    if not isinstance(meta, dict):
        raise fail(f"key 'metadata' holds a JSON {type(meta).__name__}, expected an object")
    missing = [k for k in METADATA_FIELDS if k not in meta]
    if missing:
        raise fail(f"metadata is missing field(s) {', '.join(map(repr, missing))}")
    for key, types in METADATA_FIELDS.items():
        value = meta[key]
        # bool is an int in Python: only "complete" may be one
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            expected = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise fail(f"metadata field {key!r} is {value!r}, expected {expected}")
    names = meta["joint_names"]
    if not names or not all(isinstance(s, str) for s in names):
        raise fail(f"metadata field 'joint_names' is {names!r}, expected a list of str")
    if len(set(names)) != len(names):
        raise fail(f"metadata field 'joint_names' has duplicates: {names!r}")
    if not (math.isfinite(meta["dt"]) and meta["dt"] > 0):
        raise fail(f"metadata field 'dt' is {meta['dt']!r}, expected a positive number")
    reason = meta["stop_reason"]
    if reason not in ("", *STOP_REASONS) or (reason == "") != meta["complete"]:
        raise fail(
            f"metadata field 'stop_reason' is {reason!r} with complete = {meta['complete']}, "
            f"expected one of {STOP_REASONS} for an incomplete run and '' for a complete one"
        )
    rate = meta["control_rate"]
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise fail(f"metadata field 'control_rate' is {rate!r}, expected a positive number")
    return meta


def json_default(x: Any) -> Any:
    """``json.dumps`` default for numpy arrays and scalars and paths."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def _dump_json(meta: dict[str, Any], fail: Callable[[str], RunFileError]) -> str:
    try:
        return json.dumps(meta, default=json_default, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise fail(f"metadata cannot be written as JSON: {e}") from e
    except RecursionError as e:  # nested too deep (or a dict that holds itself)
        raise fail("metadata cannot be written as JSON: nested too deeply") from e
