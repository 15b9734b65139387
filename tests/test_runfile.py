"""The run file ``trajectory.npz``: round trip, plain-numpy readability, every validation."""

from __future__ import annotations

import io
import json
import os
import stat
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ffadapt.analysis import Run, load_run, save_run
from ffadapt.analysis.runfile import KEYS, METADATA_FIELDS, NUM_PARAMS
from ffadapt.exceptions import RunFileError

N, n = 10, 7


def _unit_quats(rng: np.random.Generator, rows: int) -> np.ndarray:
    q = rng.normal(size=(rows, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _pose(rng: np.random.Generator) -> np.ndarray:
    return np.hstack([rng.normal(size=(N, 3)), _unit_quats(rng, N)])


def make_arrays(seed: int = 0) -> dict[str, Any]:
    """A valid run as a mapping of arrays (random values, correct shapes)."""
    rng = np.random.default_rng(seed)
    lyap = rng.uniform(0, 1, N)
    lyap[:2] = np.nan  # not defined at the start (e.g. non-adaptive run)
    return {
        "t": np.arange(N) * 0.01,
        "base_pose": _pose(rng),
        "base_twist": rng.normal(size=(N, 6)),
        "phi": rng.normal(size=(N, n)),
        "dphi": rng.normal(size=(N, n)),
        "tau": rng.normal(size=(N, n)),
        "ee_pose": _pose(rng),
        "ee_twist": rng.normal(size=(N, 6)),
        "ee_pose_des": _pose(rng),
        "ee_twist_des": rng.normal(size=(N, 6)),
        "a_hat": rng.normal(size=(N, NUM_PARAMS)),
        "a_true": rng.normal(size=NUM_PARAMS),
        "param_names": np.array([f"p{i}" for i in range(NUM_PARAMS)]),
        "lyapunov": lyap,
        "lyapunov_paper": lyap.copy(),
        "clearance": rng.uniform(-0.1, 1.0, N),
        "excitation": np.r_[np.full(3, np.nan), rng.uniform(0, 1, N - 3)],
        "momentum": rng.normal(size=(N, 6)),
        "metadata": {
            "ee_link": "ee",
            "joint_names": [f"joint{i + 1}" for i in range(n)],
            "dt": 5e-4,
            "mode": "continuous",
            "control_rate": None,
            "gains": {"Lambda": [0.3] * 6, "K_o": np.float64(20.0)},  # numpy scalars are fine
            "versions": {"ffadapt": "0.1.0"},
            "complete": True,
            "message": "",
            "stop_reason": "",
        },
    }


def _raw_write(path: Path, arrays: dict[str, Any]) -> None:
    """Write with plain numpy, bypassing save_run's validation (metadata dict -> JSON)."""
    arrays = dict(arrays)
    if isinstance(arrays.get("metadata"), dict):
        arrays["metadata"] = np.array(json.dumps(arrays["metadata"], default=lambda x: x.item()))
    np.savez(path, **arrays)


def _problem(tmp_path: Path, arrays: dict[str, Any]) -> str:
    """The problem load_run reports for ``arrays`` written as is (and save_run agrees)."""
    path = tmp_path / "trajectory.npz"
    _raw_write(path, arrays)
    with pytest.raises(RunFileError) as e_load:
        load_run(path)
    assert e_load.value.path == str(path)
    out = tmp_path / "out.npz"
    with pytest.raises(RunFileError) as e_save:
        save_run(out, arrays)
    assert not out.exists()  # nothing written on invalid input
    assert e_save.value.problem == e_load.value.problem
    return e_load.value.problem


# ---------------------------------------------------------------------- round trip
def test_round_trip(tmp_path: Path) -> None:
    arrays = make_arrays()
    path = save_run(tmp_path / "trajectory.npz", arrays)
    run = load_run(path)
    for key in KEYS:
        if key == "metadata":
            continue
        np.testing.assert_array_equal(getattr(run, key), arrays[key])  # bit-exact: no arithmetic
    assert run.metadata["gains"] == {"Lambda": [0.3] * 6, "K_o": 20.0}
    assert run.n == n and run.num_samples == N
    assert run.duration == pytest.approx(0.09)
    assert run.complete and run.message == ""
    assert run.joint_names == [f"joint{i + 1}" for i in range(n)]
    assert run.ee_link == "ee"
    # a Run saves as well as a mapping, and round-trips again
    save_run(tmp_path / "again.npz", run)
    again = load_run(tmp_path / "again.npz")
    np.testing.assert_array_equal(again.phi, run.phi)
    assert again.metadata == run.metadata
    assert Run.from_mapping(run.to_arrays()).metadata == run.metadata


def test_readable_with_plain_numpy(tmp_path: Path) -> None:
    path = save_run(tmp_path / "trajectory.npz", make_arrays())
    with np.load(path, allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(KEYS)
        assert npz["phi"].shape == (N, n) and npz["phi"].dtype == np.float64
        assert npz["param_names"].dtype.kind == "U"
        meta = json.loads(str(npz["metadata"]))
        assert npz["metadata"].shape == ()
    assert set(METADATA_FIELDS) <= set(meta)


def test_incomplete_run_and_message(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["metadata"] = {
        **arrays["metadata"],
        "complete": False,
        "message": "diverged at 3.6 s",
        "stop_reason": "non_finite",
    }
    run = load_run(save_run(tmp_path / "trajectory.npz", arrays))
    assert not run.complete and run.message == "diverged at 3.6 s"
    assert run.stop_reason == "non_finite"


@pytest.mark.parametrize(
    ("complete", "reason"), [(False, ""), (True, "joint_limit"), (False, "exploded")]
)
def test_stop_reason_must_match_completeness(tmp_path: Path, complete: bool, reason: str) -> None:
    """An incomplete run names one of the categories; a complete one names none."""
    arrays = make_arrays()
    arrays["metadata"] = {**arrays["metadata"], "complete": complete, "stop_reason": reason}
    assert "metadata field 'stop_reason'" in _problem(tmp_path, arrays)


def test_atomic_write_leaves_no_temporary_and_honours_umask(tmp_path: Path) -> None:
    path = tmp_path / "trajectory.npz"
    save_run(path, make_arrays(0))
    save_run(path, make_arrays(1))  # overwrite in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.npz"]
    np.testing.assert_array_equal(load_run(path).phi, make_arrays(1)["phi"])
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_failed_validation_keeps_the_old_file(tmp_path: Path) -> None:
    path = save_run(tmp_path / "trajectory.npz", make_arrays(0))
    bad = make_arrays(1)
    bad["phi"] = bad["phi"][:, :6]
    with pytest.raises(RunFileError):
        save_run(path, bad)
    np.testing.assert_array_equal(load_run(path).phi, make_arrays(0)["phi"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.npz"]


def test_unwritable_folder(tmp_path: Path) -> None:
    with pytest.raises(RunFileError, match="cannot write"):
        save_run(tmp_path / "no_such_dir" / "trajectory.npz", make_arrays())


# ---------------------------------------------------------------------- file problems
def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RunFileError, match="no such file"):
        load_run(tmp_path / "nope.npz")
    with pytest.raises(RunFileError, match="not a file"):
        load_run(tmp_path)


def test_not_an_npz(tmp_path: Path) -> None:
    p = tmp_path / "trajectory.npz"
    p.write_text("hello")
    with pytest.raises(RunFileError, match=r"not a readable \.npz"):
        load_run(p)
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(RunFileError, match=r"single \.npy"):
        load_run(tmp_path / "a.npy")


def test_pickled_object_array_is_refused(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["param_names"] = np.array([f"p{i}" for i in range(NUM_PARAMS)], dtype=object)
    path = tmp_path / "trajectory.npz"
    np.savez(path, **{**arrays, "metadata": np.array(json.dumps({}))})
    with pytest.raises(RunFileError, match="key 'param_names' cannot be read without pickle"):
        load_run(path)


def test_corrupt_member(tmp_path: Path) -> None:
    good = save_run(tmp_path / "good.npz", make_arrays())
    path = tmp_path / "trajectory.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w") as dst:
        for name in src.namelist():
            data = b"not an npy header" if name == "phi.npy" else src.read(name)
            dst.writestr(name, data)
    with pytest.raises(RunFileError, match=r"key 'phi' has no valid \.npy header"):
        load_run(path)
    path.write_bytes(good.read_bytes()[:-100])  # truncated: the zip directory is gone
    with pytest.raises(RunFileError, match=r"not a readable \.npz"):
        load_run(path)


def test_a_lying_header_is_refused_before_loading(tmp_path: Path) -> None:
    """A member whose .npy header declares far more data than it holds (here 10^12 rows)
    is refused from the header alone, before numpy allocates it."""
    import tracemalloc

    good = save_run(tmp_path / "good.npz", make_arrays())
    path = tmp_path / "trajectory.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == "phi.npy":
                buf = io.BytesIO()
                header = {"descr": "<f8", "fortran_order": False, "shape": (10**12, n)}
                np.lib.format.write_array_header_1_0(buf, header)
                data = buf.getvalue() + data[-64:]
            dst.writestr(name, data)
    tracemalloc.start()
    with pytest.raises(RunFileError, match=r"key 'phi' declares shape \(1000000000000, 7\)"):
        load_run(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6, peak  # [bytes] far below the 56 TB the header declares


# ---------------------------------------------------------------------- keys
def test_missing_key(tmp_path: Path) -> None:
    arrays = make_arrays()
    del arrays["tau"], arrays["momentum"]
    assert _problem(tmp_path, arrays) == "missing key(s) 'tau', 'momentum'"


def test_unknown_key(tmp_path: Path) -> None:
    arrays = {**make_arrays(), "extra": np.zeros(3)}
    assert _problem(tmp_path, arrays) == "unknown key(s) 'extra'"


# ---------------------------------------------------------------------- dtypes and shapes
def test_wrong_dtype(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["dphi"] = np.zeros((N, n), dtype=np.int64)
    assert _problem(tmp_path, arrays) == "key 'dphi' has dtype int64, expected float"
    arrays = make_arrays()
    arrays["param_names"] = np.arange(NUM_PARAMS, dtype=float)
    assert "key 'param_names' has dtype float64, expected unicode str" == _problem(tmp_path, arrays)


def test_wrong_joint_width(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["phi"] = arrays["phi"][:, :6]
    assert _problem(tmp_path, arrays) == "key 'phi' has shape (10, 6), expected (10, 7)"


def test_joint_names_do_not_match_n(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["metadata"]["joint_names"] = arrays["metadata"]["joint_names"][:6]
    assert _problem(tmp_path, arrays) == (
        "metadata 'joint_names' has 6 names but 'phi', 'dphi', 'tau' have 7 columns"
    )


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("t", np.zeros((N, 1)), "key 't' has shape (10, 1), expected (N,) with N >= 1"),
        ("t", np.zeros(0), "key 't' has shape (0,), expected (N,) with N >= 1"),
        ("base_pose", np.zeros((N, 6)), "key 'base_pose' has shape (10, 6), expected (10, 7)"),
        ("ee_twist", np.zeros((N - 1, 6)), "key 'ee_twist' has shape (9, 6), expected (10, 6)"),
        ("a_hat", np.zeros((N, 19)), "key 'a_hat' has shape (10, 19), expected (10, 20)"),
        ("lyapunov", np.zeros((N, 1)), "key 'lyapunov' has shape (10, 1), expected (10,)"),
        ("momentum", np.zeros(6), "key 'momentum' has shape (6,), expected (10, 6)"),
        ("a_true", np.zeros(10), "key 'a_true' has shape (10,), expected (20,)"),
        ("param_names", np.array(["a"] * 21), "key 'param_names' has shape (21,), expected (20,)"),
    ],
)
def test_wrong_shape(tmp_path: Path, key: str, value: np.ndarray, expected: str) -> None:
    arrays = make_arrays()
    arrays[key] = value
    assert _problem(tmp_path, arrays) == expected


# ---------------------------------------------------------------------- values
@pytest.mark.parametrize("key", ["t", "phi", "tau", "ee_pose_des", "a_true", "momentum"])
def test_non_finite(tmp_path: Path, key: str) -> None:
    arrays = make_arrays()
    a = np.array(arrays[key], dtype=float)
    a.flat[a.size - 1] = np.nan
    arrays[key] = a
    assert f"key {key!r} has a non-finite entry nan at index" in _problem(tmp_path, arrays)


def test_lyapunov_allows_nan_but_not_inf(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["lyapunov"] = np.full(N, np.nan)
    save_run(tmp_path / "ok.npz", arrays)  # all NaN: a run without a Lyapunov function
    assert np.isnan(load_run(tmp_path / "ok.npz").lyapunov).all()
    arrays["lyapunov"][3] = np.inf
    assert _problem(tmp_path, arrays) == "key 'lyapunov' has a non-finite entry inf at index (3,)"


def test_time_not_increasing(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["t"][5] = arrays["t"][4]
    assert _problem(tmp_path, arrays).startswith("key 't' is not strictly increasing (t[4]")


@pytest.mark.parametrize("key", ["base_pose", "ee_pose", "ee_pose_des"])
def test_quaternion_not_unit(tmp_path: Path, key: str) -> None:
    arrays = make_arrays()
    arrays[key][7, 3:] *= 1 + 1e-5  # 10x the tolerance
    problem = _problem(tmp_path, arrays)
    assert problem.startswith(f"key {key!r} row 7 has quaternion norm 1.00001")
    # within tolerance (float32 round-off of a unit quaternion): accepted
    arrays = make_arrays()
    arrays[key][7, 3:] *= 1 + 1e-7
    save_run(tmp_path / "ok.npz", arrays)


# ---------------------------------------------------------------------- metadata
def test_metadata_not_a_json_string(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["metadata"] = np.array("{not json")
    assert _problem(tmp_path, arrays).startswith("key 'metadata' is not valid JSON")
    arrays["metadata"] = np.array(["{}"])
    assert "expected a 0-d unicode str array holding JSON" in _problem(tmp_path, arrays)
    arrays["metadata"] = np.array("[1, 2]")
    assert _problem(tmp_path, arrays) == "key 'metadata' holds a JSON list, expected an object"


@pytest.mark.parametrize("field", sorted(METADATA_FIELDS))
def test_metadata_missing_field(tmp_path: Path, field: str) -> None:
    arrays = make_arrays()
    del arrays["metadata"][field]
    assert _problem(tmp_path, arrays) == f"metadata is missing field(s) {field!r}"


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("ee_link", 3, "metadata field 'ee_link' is 3, expected str"),
        ("complete", "yes", "metadata field 'complete' is 'yes', expected bool"),
        ("dt", True, "metadata field 'dt' is True, expected int or float"),
        ("dt", -1.0, "metadata field 'dt' is -1.0, expected a positive number"),
        ("control_rate", 0, "metadata field 'control_rate' is 0, expected a positive number"),
        ("control_rate", "1kHz", "metadata field 'control_rate' is '1kHz', expected int or float"),
        ("gains", [1, 2], "metadata field 'gains' is [1, 2], expected dict"),
        ("joint_names", [], "metadata field 'joint_names' is [], expected a list of str"),
        ("joint_names", ["a", 1], "metadata field 'joint_names' is ['a', 1], expected a list"),
        ("joint_names", ["j"] * n, "metadata field 'joint_names' has duplicates"),
    ],
)
def test_metadata_bad_field(tmp_path: Path, field: str, value: Any, expected: str) -> None:
    arrays = make_arrays()
    arrays["metadata"][field] = value
    assert _problem(tmp_path, arrays).startswith(expected)


def test_metadata_not_serialisable_on_save(tmp_path: Path) -> None:
    arrays = make_arrays()
    arrays["metadata"]["gains"] = {"K": object()}
    with pytest.raises(RunFileError, match="metadata cannot be written as JSON"):
        save_run(tmp_path / "trajectory.npz", arrays)
    arrays["metadata"]["gains"] = {"K": float("nan")}
    with pytest.raises(RunFileError, match="metadata cannot be written as JSON"):
        save_run(tmp_path / "trajectory.npz", arrays)


def test_docs_show_the_schema() -> None:
    """docs/runfiles.md holds the schema's table as ffadapt.sim.schema makes it."""
    from pathlib import Path

    from ffadapt.sim.schema import schema_table

    docs = (Path(__file__).resolve().parents[1] / "docs" / "runfiles.md").read_text("utf-8")
    assert schema_table() in docs, "regenerate the table: ffadapt.sim.schema.schema_table()"
