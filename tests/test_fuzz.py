"""Property-based fuzzing of every entry point with Hypothesis: generated URDFs (valid and
broken), sweep configurations, run files (truncated, wrong keys and shapes, NaN rows, lying
headers, pickles) and command lines.

The promise checked for each example (docs/promises.md): the result is a success or an
ffadapt error (exit code 0 or 2 on the CLI), the error is one line with no traceback, at
most one line reaches stderr (native libraries' output included), no file outside the
output directory changes, and the files that were there before are intact.

The examples are bounded so that the module stays inside the suite's time budget: the
``ci`` profile (the default, see ``conftest.py``) is derandomised, so CI runs the same
examples every time; ``HYPOTHESIS_PROFILE=dev`` runs ten times as many, randomised.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ffadapt._capture import native_stderr
from ffadapt.analysis import load_run, save_run
from ffadapt.cli import main
from ffadapt.exceptions import FFAdaptError, RunFileError
from ffadapt.robot import FreeFloatingRobot
from ffadapt.scenarios import paper

FIXTURES = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


def examples(n: int) -> int:
    """``n`` examples in the ci profile, ten times as many in dev."""
    return 10 * n if os.environ.get("HYPOTHESIS_PROFILE") == "dev" else n


# --------------------------------------------------------------------------- harness


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory with files a user cares about: a run directory written by ffadapt, a
    note, a URDF, and a sweep configuration; every fuzzed command runs with it as cwd."""
    root = tmp_path_factory.mktemp("fuzz")
    assert main(["simulate", "--scenario", "practical", "--duration", "0.05", "--out",
                 str(root / "run"), "--quiet"]) == 0  # fmt: skip
    (root / "notes.txt").write_text("my notes", encoding="utf-8")
    shutil.copy(paper.CHASER_URDF, root / "chaser.urdf")
    (root / "sweep.toml").write_text("[sweep]\nduration = 0.02\n", encoding="utf-8")
    return root


def _snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def run_cli(argv: list[str], cwd: Path, outputs: tuple[str, ...] = ("out",)) -> int:
    """Run ``ffadapt argv`` in-process in ``cwd`` and check the promise; returns the code.

    Only paths under ``outputs`` (relative to ``cwd``) may be created; every file that was
    there before must be byte-identical afterwards.
    """
    before = _snapshot(cwd)
    err, out = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with native_stderr() as native, contextlib.redirect_stderr(err):
            with contextlib.redirect_stdout(out):
                try:
                    code = main(argv)
                except SystemExit as e:  # argparse's exits
                    code = int(e.code or 0)
    finally:
        os.chdir(old)
    text = err.getvalue() + native.text
    assert code in (0, 2), (argv, code, text)
    assert "Traceback" not in text, (argv, text)
    assert text.count("\n") <= 1, (argv, text)
    if code == 2:
        assert text.count("\n") == 1 and "error:" in text, (argv, text)
    after = _snapshot(cwd)
    for name, digest in before.items():
        assert after.get(name) == digest, (argv, f"{name} changed or vanished")
    for name in set(after) - set(before):
        assert name.split(os.sep)[0] in outputs, (argv, f"{name} written outside the outputs")
    for sub in outputs:  # the next example starts from the same workspace
        shutil.rmtree(cwd / sub, ignore_errors=True)
    return code


@contextlib.contextmanager
def inputs(workspace: Path):
    """A directory ``in/`` for an example's generated input files, removed afterwards."""
    d = workspace / "in"
    d.mkdir()
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


# --------------------------------------------------------------------------- URDFs

_NUMBER = st.one_of(
    st.floats(-5, 5, allow_nan=False, width=32),
    st.sampled_from([0.0, -1.0, 1e-12, 1e9, math.nan, math.inf]),
)


@st.composite
def urdfs(draw: st.DrawFn) -> tuple[str, str]:
    """A serial chain URDF of 1-6 joints with random axes, limits, masses, inertias and
    shapes, then 0-2 structural mutations; returns (XML, end-effector link)."""
    n = draw(st.integers(1, 6))

    def num() -> str:
        return repr(float(draw(_NUMBER)))

    def vec() -> str:
        return " ".join(num() for _ in range(draw(st.sampled_from([3, 3, 3, 2]))))

    def inertial() -> str:
        if draw(st.booleans()):
            return ""
        m = draw(st.sampled_from(["1.0", "3.3", "0", "-1", "nan", num()]))
        i = [draw(st.sampled_from(["0.1", "0.01", "0", "-0.1", num()])) for _ in range(3)]
        return (f'<inertial><origin xyz="{vec()}"/><mass value="{m}"/><inertia ixx="{i[0]}" '
                f'iyy="{i[1]}" izz="{i[2]}" ixy="0" ixz="0" iyz="0"/></inertial>')  # fmt: skip

    def shape() -> str:
        kind = draw(st.sampled_from(["box", "cylinder", "sphere", "mesh", "none"]))
        geo = {
            "box": f'<box size="{vec()}"/>',
            "cylinder": f'<cylinder radius="{num()}" length="{num()}"/>',
            "sphere": f'<sphere radius="{num()}"/>',
            "mesh": '<mesh filename="package://nowhere/x.stl"/>',
        }.get(kind)
        if geo is None:
            return ""
        tag = draw(st.sampled_from(["visual", "collision"]))
        return f"<{tag}><geometry>{geo}</geometry></{tag}>"

    links = [f'<link name="l0">{inertial()}{shape()}</link>']
    joints = []
    for i in range(1, n + 1):
        kind = draw(st.sampled_from(["revolute", "revolute", "prismatic", "continuous",
                                     "fixed", "floating"]))  # fmt: skip
        lo, hi = draw(st.sampled_from([("-1", "1"), ("1", "-1"), ("nan", "1"), ("-3", "3")]))
        limit = (f'<limit lower="{lo}" upper="{hi}" effort="{num()}" velocity="1"/>'
                 if draw(st.booleans()) else "")  # fmt: skip
        joints.append(
            f'<joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="{vec()}" rpy="{vec()}"/><axis xyz="{vec()}"/>{limit}</joint>'
        )
        links.append(f'<link name="l{i}">{inertial()}{shape()}</link>')
    parts = links + joints
    for _ in range(draw(st.integers(0, 2))):
        op = draw(st.sampled_from(["dup_link", "two_parents", "cycle", "dangling", "truncate"]))
        if op == "dup_link":
            parts.append('<link name="l0"/>')
        elif op == "two_parents":
            parts.append(f'<joint name="x{len(parts)}" type="fixed"><parent link="l0"/>'
                         f'<child link="l{n}"/></joint>')  # fmt: skip
        elif op == "cycle" and n >= 2:
            parts.append('<joint name="back" type="fixed"><parent link="l2"/>'
                         '<child link="l1"/></joint>')  # fmt: skip
        elif op == "dangling":
            parts.append('<joint name="d" type="fixed"><parent link="l0"/>'
                         '<child link="ghost"/></joint>')  # fmt: skip
    xml = '<robot name="fuzz">' + "".join(parts) + "</robot>"
    if draw(st.integers(0, 9)) == 0:
        xml = xml[: draw(st.integers(0, len(xml) - 1))]
    ee = draw(st.sampled_from([f"l{n}", "l0", "ghost"]))
    return xml, ee


@settings(max_examples=examples(60), suppress_health_check=FIXTURES)
@given(urdf=urdfs())
def test_any_urdf_loads_or_is_refused_in_one_line(urdf: tuple[str, str]) -> None:
    xml, ee = urdf
    with native_stderr() as native:
        try:
            FreeFloatingRobot.from_string(xml, ee)
        except FFAdaptError as e:
            assert "\n" not in str(e), str(e)
    assert native.text == "", native.text


@settings(max_examples=examples(15), suppress_health_check=FIXTURES)
@given(urdf=urdfs(), target=st.sampled_from([None, "l1", "ghost"]))
def test_model_command_on_any_urdf(workspace: Path, urdf: tuple[str, str], target) -> None:
    xml, ee = urdf
    with inputs(workspace) as d:
        (d / "robot.urdf").write_text(xml, encoding="utf-8")
        argv = ["model", "in/robot.urdf", "--ee", ee]
        run_cli(argv + ([] if target is None else ["--target", target]), workspace)


# --------------------------------------------------------------------------- sweep configs

_TOML_VALUES = st.sampled_from([
    "1.0", "-1.0", "0", "nan", "inf", '"paper"', '"practical-sampled"', '"nope"', "true",
    "[1, 2]", '{ dist = "uniform", low = 1.0, high = 2.0 }',
    '{ dist = "uniform", low = 2.0, high = 1.0 }', '{ dist = "normal", mean = 1.0, std = -1 }',
    '{ dist = "loguniform", low = -1.0, high = 2.0 }', '{ dist = "cauchy" }', "{ }", "1e400",
])  # fmt: skip
_TOML_KEYS = {
    "sweep": ["scenario", "duration", "seed", "speed"],
    "report": ["success_threshold", "colour"],
    "target": ["mass", "Ixx", "Iyy", "Izz", "com_x", "com_y", "com_z", "random_rotation", "x"],
    "base": ["true_ratio", "com_x", "com_y", "com_z", "scale"],
    "bogus": ["a"],
}


@st.composite
def tomls(draw: st.DrawFn) -> str:
    lines = []
    for section in draw(st.lists(st.sampled_from(sorted(_TOML_KEYS)), max_size=4)):
        lines.append(f"[{section}]")
        for key in draw(st.lists(st.sampled_from(_TOML_KEYS[section]), max_size=4, unique=True)):
            lines.append(f"{key} = {draw(_TOML_VALUES)}")
    if draw(st.integers(0, 5)) == 0:
        lines.append(draw(st.sampled_from(["= 1", "[sweep", "x = ", 'y = "unterminated'])))
    return "\n".join(lines) + "\n"


@settings(max_examples=examples(80), suppress_health_check=FIXTURES)
@given(text=tomls())
def test_any_sweep_config_loads_or_is_refused_in_one_line(tmp_path: Path, text: str) -> None:
    from ffadapt.studies import sweep

    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    try:
        sweep.load_config(path)
    except FFAdaptError as e:
        assert "\n" not in str(e), str(e)


@settings(max_examples=examples(6), suppress_health_check=FIXTURES)
@given(text=tomls(), n=st.sampled_from(["1", "0", "-2", "x"]))
def test_sweep_command_on_any_config(workspace: Path, text: str, n: str) -> None:
    with inputs(workspace) as d:
        (d / "c.toml").write_text(text, encoding="utf-8")
        argv = ["sweep", "--n", n, "--config", "in/c.toml", "--out", "out/s", "--duration",
                "0.02", "--workers", "1", "--quiet"]  # fmt: skip
        run_cli(argv, workspace)


# --------------------------------------------------------------------------- run files


@st.composite
def run_file_bytes(draw: st.DrawFn, good: bytes) -> bytes:
    """A valid run file's bytes, damaged in one of the ways files get damaged or forged."""
    kind = draw(st.sampled_from(["truncate", "flip", "drop", "extra", "shape", "dtype",
                                 "nan", "lie", "pickle", "metadata"]))  # fmt: skip
    if kind == "truncate":
        return good[: draw(st.integers(0, len(good) - 1))]
    if kind == "flip":
        b = bytearray(good)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] ^= draw(st.integers(1, 255))
        return bytes(b)
    with zipfile.ZipFile(io.BytesIO(good)) as z:
        members = {name: z.read(name) for name in z.namelist()}
    arrays = {k.removesuffix(".npy"): np.load(io.BytesIO(v), allow_pickle=False)
              for k, v in members.items()}  # fmt: skip
    key = draw(st.sampled_from(sorted(k for k in arrays if k != "metadata")))
    if kind == "drop":
        del arrays[key]
    elif kind == "extra":
        arrays["surprise"] = np.zeros(3)
    elif kind == "shape":
        arrays[key] = arrays[key].reshape(-1)[: max(1, arrays[key].size // 2)]
    elif kind == "dtype":
        arrays[key] = (
            np.zeros(arrays[key].shape, np.int32) if arrays[key].dtype.kind == "f" else np.zeros(3)
        )
    elif kind == "nan" and arrays[key].dtype.kind == "f":
        arrays[key] = arrays[key].copy()
        arrays[key].reshape(-1)[draw(st.integers(0, arrays[key].size - 1))] = np.inf
    elif kind == "pickle":
        arrays[key] = np.array([object()] * 2, dtype=object)
    elif kind == "metadata":
        meta = json.loads(str(arrays["metadata"]))
        meta[draw(st.sampled_from(sorted(meta)))] = draw(st.sampled_from([None, -1, "x", [], {}]))
        arrays["metadata"] = np.array(json.dumps(meta))
    buf = io.BytesIO()
    if kind == "lie":  # a header declaring 10^12 rows in front of a short member
        with zipfile.ZipFile(buf, "w") as z:
            for name, data in members.items():
                if name == f"{key}.npy":
                    h = io.BytesIO()
                    header = {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
                    np.lib.format.write_array_header_1_0(h, header)
                    data = h.getvalue() + data[-16:]
                z.writestr(name, data)
        return buf.getvalue()
    np.savez(buf, **arrays)
    return buf.getvalue()


@pytest.fixture(scope="module")
def good_run(workspace: Path) -> bytes:
    return (workspace / "run" / "adaptive" / "trajectory.npz").read_bytes()


@settings(max_examples=examples(80), suppress_health_check=FIXTURES)
@given(data=st.data())
def test_any_damaged_run_file_loads_or_is_refused(tmp_path: Path, good_run: bytes, data) -> None:
    import tracemalloc

    path = tmp_path / "trajectory.npz"
    path.write_bytes(data.draw(run_file_bytes(good_run)))
    tracemalloc.start()
    try:
        run = load_run(path)
    except RunFileError as e:
        assert "\n" not in str(e) and str(path) in str(e), str(e)
    else:  # what loads is valid: it writes back unchanged
        save_run(tmp_path / "again.npz", run)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 200e6, peak  # [bytes] a lying header allocates nothing


@settings(max_examples=examples(8), suppress_health_check=FIXTURES)
@given(data=st.data(), stride=st.sampled_from([None, "1", "0", "-3", "x"]))
def test_replay_command_on_any_run_file(workspace: Path, good_run: bytes, data, stride) -> None:
    with inputs(workspace) as d:
        (d / "trajectory.npz").write_bytes(data.draw(run_file_bytes(good_run)))
        argv = ["replay", "in/trajectory.npz", "--urdf", "run/robot.urdf", "--html", "in/r.html"]
        run_cli(argv + ([] if stride is None else ["--stride", stride]), workspace, ("in",))


# --------------------------------------------------------------------------- command lines

_PATHS = ["out/new", "notes.txt", "run", "run/adaptive/trajectory.npz", "run/robot.urdf",
          "chaser.urdf", "missing/deeper/x", ".", ""]  # fmt: skip


@st.composite
def simulate_argv(draw: st.DrawFn) -> list[str]:
    argv = ["simulate", "--quiet", "--duration", draw(st.sampled_from(
        ["0.02", "0.02", "-1", "0", "nan", "inf", "1e9", "x"]))]  # fmt: skip
    options = {
        "--scenario": ["paper", "practical", "practical-sampled", "paper-noisy", "nope", ""],
        "--dt": ["1e-3", "0", "-1", "2", "abc"],
        "--mode": ["continuous", "sampled", "bogus"],
        "--control-rate": ["1000", "300", "-5", "0", "inf"],
        "--adapt": ["both", "on", "off", "maybe"],
        "--out": _PATHS,
        "--format": ["png", "svg", "bmp"],
        "--seed": ["1", "-3", "x"],
    }
    for flag in draw(st.lists(st.sampled_from(sorted(options)), max_size=4, unique=True)):
        argv += [flag, draw(st.sampled_from(options[flag]))]
    if "--out" not in argv:
        argv += ["--out", "out/sim"]
    return argv


@settings(max_examples=examples(12), suppress_health_check=FIXTURES)
@given(argv=simulate_argv())
def test_simulate_command_lines(workspace: Path, argv: list[str]) -> None:
    run_cli(argv, workspace, outputs=("out", "missing"))


@settings(max_examples=examples(25), suppress_health_check=FIXTURES)
@given(
    argv=st.lists(
        st.sampled_from(
            [
                "model",
                "replay",
                "sweep",
                "simulate",
                "--out",
                "--html",
                "--n",
                "--ee",
                "notes.txt",
                "run",
                "chaser.urdf",
                "-1",
                "--force",
                "x",
                "--speed",
                "nan",
                "--stride",
                "--help-me",
                "--config",
                "",
            ]
        ),
        max_size=6,
    )
)
def test_random_words_never_crash(workspace: Path, argv: list[str]) -> None:
    """Any words at all: argparse's errors are one line too; "replay" without --html would
    serve forever, so such argument lists get --html."""
    if "replay" in argv and "--html" not in argv:
        argv = [*argv, "--html", "out/x.html"]
    if argv[:1] == ["simulate"]:
        argv = [*argv, "--duration", "0.02", "--quiet", "--out", "out/s"]
    if argv[:1] == ["sweep"]:
        argv = [*argv, "--duration", "0.02", "--n", "1", "--workers", "1", "--out", "out/w"]
    run_cli(argv, workspace)
