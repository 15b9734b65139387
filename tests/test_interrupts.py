"""SIGINT and SIGTERM at every phase of ``ffadapt simulate`` and ``ffadapt sweep``.

docs/promises.md: what was simulated is written before the process honours the signal,
whenever it arrives — in a run's loop, after the loop while the run file is derived, between
two runs, while the summary and figures are written, while a staged run directory is put in
place — once or repeatedly; the message lists what was kept and the exit code is 130 (143
for SIGTERM). Each phase is reached here by sending the signal to this process from inside
the step that runs then.
"""

from __future__ import annotations

import json
import os
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ffadapt import interrupts
from ffadapt.analysis import load_run
from ffadapt.cli import main

SHORT = ["--duration", "0.05", "--quiet"]
FIGURES = ("fig4_trajectory.png", "fig5_error.png", "fig6_parameters.png")


def _signalling(fn: Callable[..., Any], sig: int, times: int = 1, when: int = 1) -> Callable:
    """``fn`` that sends ``sig`` to this process ``times`` times at its ``when``-th call."""
    calls = {"n": 0}

    def wrapped(*args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == when:
            for _ in range(times):
                os.kill(os.getpid(), sig)
        return fn(*args, **kwargs)

    return wrapped


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


PHASES = {
    # after the compiled loop, while the run's excitation and clearance are derived
    "derivation": ("ffadapt.scenarios.run._run_excitation", 1),
    # the adaptive run is saved; the signal comes before the next run starts
    "between runs": ("ffadapt.studies.comparison.save_run", 1),
    # both runs done, while the summary is written
    "summary": ("ffadapt.studies.comparison.finite_or_null", 1),
    # while the figures are written
    "figures": ("ffadapt.analysis.plots.write_atomic", 2),
}


@pytest.mark.parametrize("times", [1, 5])
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("phase", sorted(PHASES))
def test_a_signal_after_a_loop_keeps_everything_simulated(
    tmp_path: Path, capsys, monkeypatch, phase: str, sig: int, code: int, times: int
) -> None:
    """A signal after the compiled loop finished used to lose the run (only robot.urdf was
    left); two or five quick SIGINTs lost everything."""
    target, when = PHASES[phase]
    module, name = target.rsplit(".", 1)
    import importlib

    mod = importlib.import_module(module)
    monkeypatch.setattr(mod, name, _signalling(getattr(mod, name), sig, times, when))
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), *SHORT]) == code
    err = _one_line(capsys)
    assert err.startswith("ffadapt simulate: interrupted (") and "kept" in err, err
    kept = load_run(out / "adaptive" / "trajectory.npz")
    assert kept.complete  # the signal came after its loop: the run is whole
    for name in ("robot.urdf", "summary.json", *FIGURES):
        assert (out / name).is_file() and str(out / name) in err, (name, err)
    summary = json.loads((out / "summary.json").read_text())
    if phase in ("derivation", "between runs"):  # no run started after the signal
        assert list(summary["runs"]) == ["adaptive"] and "not run: non_adaptive" in err
        assert not (out / "non_adaptive").exists()
    else:
        assert list(summary["runs"]) == ["adaptive", "non_adaptive"]
    assert not interrupts.pending()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_python_loop_keeps_the_rows_and_the_figures(
    tmp_path: Path, capsys, monkeypatch, sig: int
) -> None:
    """The Python backend lost its figures to a signal, and did not say what was kept."""
    from ffadapt.sim.loop import Simulator

    monkeypatch.setattr(Simulator, "_record", _signalling(Simulator._record, sig, 3, when=3))
    out = tmp_path / "o"
    code = main(["simulate", "--out", str(out), "--backend", "python", *SHORT])
    assert code == (130 if sig == signal.SIGINT else 143)
    err = _one_line(capsys)
    assert "interrupted at t = 0.02 s; kept" in err and "(incomplete)" in err, err
    run = load_run(out / "adaptive" / "trajectory.npz")
    assert run.stop_reason == "interrupted" and run.num_samples == 2
    assert all((out / name).is_file() for name in FIGURES)


def test_a_signal_while_a_staged_directory_is_put_in_place(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    """--force over an older run: the signal during the commit waits for it; the directory
    then holds the new run whole."""
    from ffadapt.outputs import StagedDirectory

    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), "--format", "svg", *SHORT]) == 0
    monkeypatch.setattr(
        StagedDirectory, "commit", _signalling(StagedDirectory.commit, signal.SIGINT, 2)
    )
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 130
    assert "interrupted (Ctrl-C) after the non_adaptive run; kept" in _one_line(capsys)
    assert not list(out.glob("*.svg")) and all((out / name).is_file() for name in FIGURES)


def test_a_signal_before_any_run_over_an_older_run_keeps_the_older_one(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), *SHORT]) == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.rglob("*")}
    import ffadapt.studies.comparison as C

    monkeypatch.setattr(C, "write_atomic", _signalling(C.write_atomic, signal.SIGINT))
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 130
    assert "before any run was simulated; nothing was kept" in _one_line(capsys)
    assert {p.name: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_held_signals_are_raised_by_honour_and_the_handlers_restored() -> None:
    before = signal.getsignal(signal.SIGINT)
    with interrupts.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
        assert interrupts.pending() == [signal.SIGINT, signal.SIGINT]
    assert signal.getsignal(signal.SIGINT) is before
    with pytest.raises(KeyboardInterrupt):
        interrupts.honour()
    assert not interrupts.pending()
    with interrupts.deferred(), interrupts.delivered(), pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10**6):  # the handler runs between two bytecodes
            pass
    interrupts.reset()


def test_an_ignored_signal_stays_ignored() -> None:
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupts.deferred():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


# --------------------------------------------------------------------------- sweeps


def test_a_signal_while_a_part_is_written_keeps_the_part(tmp_path: Path, monkeypatch) -> None:
    from test_sweep import fake_evaluate

    from ffadapt.exceptions import Interrupted
    from ffadapt.studies import sweep as S
    from ffadapt.studies.sweep.storage import SweepDirectory

    monkeypatch.setattr(
        SweepDirectory, "write_part", _signalling(SweepDirectory.write_part, signal.SIGINT, 3)
    )
    out = tmp_path / "s"
    with pytest.raises(Interrupted, match="1 of 4 draws are kept"):
        S.run_sweep(S.load_config(), 4, out, workers=1, evaluate=fake_evaluate, progress=False)
    assert len(list((out / "parts").glob("draw_*.json"))) == 1


def test_a_signal_while_the_table_is_written_keeps_the_table(tmp_path: Path, monkeypatch) -> None:
    from test_sweep import fake_evaluate

    import ffadapt.studies.sweep.run as R
    from ffadapt.exceptions import Interrupted
    from ffadapt.studies import sweep as S

    monkeypatch.setattr(R, "_write_outputs", _signalling(R._write_outputs, signal.SIGTERM))
    out = tmp_path / "s"
    with pytest.raises(Interrupted, match=r"all 2 draws are kept .* sweep\.parquet"):
        S.run_sweep(S.load_config(), 2, out, workers=1, evaluate=fake_evaluate, progress=False)
    assert (out / "sweep.parquet").is_file() and len(list(out.glob("sweep_*.png"))) == 3
