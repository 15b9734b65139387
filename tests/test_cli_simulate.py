"""``ffadapt simulate``: the files it writes, and one-line errors with exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ffadapt.analysis import load_run
from ffadapt.cli import main
from ffadapt.scenarios.scenario import RUN_LABELS

SHORT = ["--duration", "0.05", "--quiet"]


def _no_constants(name: str) -> None:
    raise AssertionError(f"summary.json holds {name}, which is not JSON")


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith("ffadapt simulate: error:"), err
    return err


def test_writes_run_directory(tmp_path: Path) -> None:
    out = tmp_path / "practical"
    assert main(["simulate", "--out", str(out), *SHORT]) == 0
    for name in (
        "robot.urdf",
        "summary.json",
        "fig4_trajectory.png",
        "fig5_error.png",
        "fig6_parameters.png",
    ):
        assert (out / name).is_file(), name
    # strict JSON: undefined figures (e.g. the CoM of a zero-mass estimate) are null, not NaN
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_no_constants)
    assert set(summary["runs"]) == {"adaptive", "non_adaptive"}
    for label, adapt in (("adaptive", True), ("non_adaptive", False)):
        run = load_run(out / label / "trajectory.npz")
        assert run.complete and run.metadata["adapt"] is adapt
        assert run.metadata["mode"] == "continuous" and run.metadata["control_rate"] is None
        assert run.t[-1] == pytest.approx(0.05)
        assert summary["runs"][label]["steps"] == 50  # the default (practical) step is 1 ms
    # the URDF written is the true model: its base mass is the paper's
    assert '<mass value="134.4' in (out / "robot.urdf").read_text()


def test_sampled_mode_and_format(tmp_path: Path) -> None:
    out = tmp_path / "s"
    argv = ["simulate", "--out", str(out), "--mode", "sampled", "--control-rate", "500",
            "--adapt", "on", "--format", "svg", *SHORT]  # fmt: skip
    assert main(argv) == 0
    assert (out / "fig5_error.svg").is_file() and not (out / "non_adaptive").exists()
    run = load_run(out / "adaptive" / "trajectory.npz")
    assert run.metadata["control_rate"] == 500.0
    np.testing.assert_allclose(np.diff(run.t), 0.002)  # a row per control sample
    # zero-order hold: the torque is constant over each 2 ms sample (two 1 ms steps)
    assert run.num_samples == 26


def test_existing_output_needs_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    assert main(["simulate", "--out", str(out), *SHORT]) == 2
    assert "--force" in _one_line_error(capsys)
    assert keep.read_text() == "mine" and sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 0
    assert (out / "summary.json").is_file() and keep.read_text() == "mine"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scenario", "nope"], "unknown scenario"),
        (["--dt", "0"], "dt must be"),
        (["--dt", "-0.001"], "dt must be"),
        (["--duration", "0"], "duration must be"),
        (["--mode", "sampled", "--control-rate", "300"], "not a whole number of steps"),
        (["--mode", "sampled", "--control-rate", "-5"], "positive control rate"),
        # the recording would need 1e11 rows (it used to fail allocating 745 GiB after
        # robot.urdf was written)
        (["--duration", "1e9"], "would record 1e+11 rows"),
        # a scenario with a sensor model, asked for continuous mode: refused before the
        # first run, not after robot.urdf was written
        (["--scenario", "paper-noisy", "--mode", "continuous"], "sensor model needs sampled"),
    ],
)
def test_bad_settings(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv, words) -> None:
    out = tmp_path / "bad"
    assert main(["simulate", "--out", str(out), "--quiet", *argv]) == 2
    assert words in _one_line_error(capsys)
    assert not out.exists()  # refused before anything was written


def test_unwritable_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["simulate", "--out", str(blocker / "sub"), *SHORT]) == 2
    assert "cannot be written" in _one_line_error(capsys)
    assert main(["simulate", "--out", str(blocker), *SHORT]) == 2
    assert "not a directory" in _one_line_error(capsys)


def test_diverged_run_is_kept_and_exit_code_2(tmp_path: Path, capsys) -> None:
    """A 0.25 s step is far too coarse (RK4 is unstable beyond h K_v = 2.8, here 5): the run
    leaves the joint limits; what was simulated is written, marked incomplete, and the CLI
    exits with 2."""
    out = tmp_path / "dv"
    argv = [
        "simulate",
        "--out",
        str(out),
        "--dt",
        "0.25",
        "--duration",
        "30",
        "--adapt",
        "on",
        "--quiet",
    ]
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert "stopped early" in err and "kept in" in err
    run = load_run(out / "adaptive" / "trajectory.npz")
    assert not run.complete and "left its position limits" in run.message
    assert 0 < run.t[-1] < 30
    assert (out / "summary.json").is_file() and (out / "fig5_error.png").is_file()


@pytest.mark.parametrize(("sig", "code"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupted_run_is_kept(tmp_path: Path, sig: str, code: int) -> None:
    """Ctrl-C (SIGINT) or SIGTERM during ``ffadapt simulate``: the run simulated so far is
    written as an incomplete run file (stop_reason "interrupted") with summary.json and the
    figures, one line says what was kept, and the exit code is 128 + the signal's number."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "int"
    cmd = [sys.executable, "-m", "ffadapt.cli", "simulate", "--scenario", "paper",
           "--adapt", "on", "--out", str(out), "--quiet"]  # fmt: skip
    # SIGINT at its default, as a terminal starts it (a background job starts it ignored)
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60.0
        while not (out / "robot.urdf").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)  # [s] into the simulation (the paper's 32 s take much longer)
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted at t = " in lines[0] and "kept" in lines[0], err
    run = load_run(out / "adaptive" / "trajectory.npz")
    assert not run.complete and run.stop_reason == "interrupted" and 0 < run.t[-1] < 32
    assert (out / "summary.json").is_file() and (out / "fig5_error.png").is_file()


def test_paper_noisy_writes_one_run_per_controller(tmp_path: Path) -> None:
    """paper-noisy: one directory per label of RUN_LABELS, each in summary.json with the
    same metrics, its saturated-sample count and what the controller measured."""
    out = tmp_path / "noisy"
    assert main(["simulate", "--scenario", "paper-noisy", "--duration", "0.1", "--quiet",
                 "--out", str(out)]) == 0  # fmt: skip
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_no_constants)
    assert tuple(summary["runs"]) == RUN_LABELS
    expected = {
        "adaptive": "AdaptiveController",
        "non_adaptive": "AdaptiveController",
        "acceleration_based": "AccelerationBasedController",
        "momentum_identification": "MomentumIdentificationController",
        "composite": "MemoryCompositeController",
    }
    for label in RUN_LABELS:
        run = load_run(out / label / "trajectory.npz")
        entry = summary["runs"][label]
        assert run.metadata["controller"] == expected[label]
        assert entry["saturated_samples"] == run.metadata["saturated_samples"] == 0
        assert entry["final_second_rms_position_error"] > 0
        assert run.phi_measured is not None and run.tau_commanded is not None
        assert not np.array_equal(run.phi_measured, run.phi)  # noisy encoders
