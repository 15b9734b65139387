"""A comparison's runs side by side: the next run's compiled loop in a background thread.

:func:`ffadapt.studies.run_comparison` starts the next run's loop (:meth:`RunPlan.start`)
while the current one runs, when the core's own controller runs it (no Python called back,
the GIL released). The runs must be the ones made one after the other, to the bit, and a
signal must stop them as it stops one run (docs/promises.md).
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from ffadapt import interrupts
from ffadapt.analysis import load_run
from ffadapt.cli import main
from ffadapt.exceptions import ConfigError
from ffadapt.scenarios import get_scenario, plan_run
from ffadapt.scenarios.run import RunPlan
from ffadapt.sim import compiled
from ffadapt.studies import comparison, run_comparison

pytestmark = pytest.mark.skipif(
    not compiled.is_available(), reason=compiled.unavailable_reason() or "core not built"
)

#: a few seconds of rows: long enough that both loops overlap for most of their time
DURATION = 2.0


def _background_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("ffadapt run of")]


@pytest.mark.parametrize("name", ["practical", "paper-noisy"])
def test_runs_side_by_side_are_the_runs_made_one_after_the_other(
    tmp_path: Path, monkeypatch, name: str
) -> None:
    """Every recorded array equal to the bit (the loops share nothing: each core simulator
    has its own model, data and noise streams). On paper-noisy, with its sensors' noise
    streams, the third run is a Python controller, which is not started beside the second
    (the momentum rivals, also Python controllers, are left out: they add only time)."""
    monkeypatch.setattr(comparison, "_cores", lambda: 2)  # side by side even on one CPU
    sc = get_scenario(name)
    if len(sc.runs) > 2:
        sc = sc.replace(runs=("adaptive", "non_adaptive", "acceleration_based"))
    starts: list[str] = []
    original = RunPlan.start

    def counting(self: RunPlan, **kwargs):  # type: ignore[no-untyped-def]
        starts.append(self.controller.__class__.__name__)
        return original(self, **kwargs)

    monkeypatch.setattr(RunPlan, "start", counting)
    together = run_comparison(sc, tmp_path / "c", duration=DURATION)
    later = list(sc.runs)[1:]  # each started beside the run before it, where it can be
    assert (
        len(starts)
        == sum(
            plan_run(sc, controller=sc.make_controller(k), duration=DURATION).concurrent
            for k in later
        )
        and starts
    ), starts
    for label, res in together.items():
        alone = plan_run(sc, controller=sc.make_controller(label), duration=DURATION).run()
        a, b = res.run.to_arrays(), alone.run.to_arrays()
        for key in b:
            if key == "metadata":
                continue
            numeric = np.asarray(b[key]).dtype.kind in "fc"
            assert np.array_equal(a[key], b[key], equal_nan=numeric), (label, key)
        assert res.complete == alone.complete and res.stop_reason == alone.stop_reason
    assert not _background_threads()


def test_only_the_cores_own_controller_runs_in_the_background() -> None:
    """A Python loop or a Python controller would only take turns with the caller."""
    sc = get_scenario("practical")
    with pytest.raises(ConfigError, match="only the compiled core's own controller"):
        plan_run(sc, duration=0.05, backend="python").start()
    plan = plan_run(sc, duration=0.05)
    started = plan.start()
    with pytest.raises(ConfigError, match="another plan"):
        plan_run(sc, duration=0.05).run(started=started)
    assert plan.run(started=started).complete


def test_a_run_stopped_in_the_background_keeps_its_rows() -> None:
    sc = get_scenario("practical")
    started = plan_run(sc, duration=30.0).start()
    started.stop()
    res = started.result()
    assert res.stop_reason == "interrupted" and 0 < res.steps < 30_000
    assert res.message.startswith("interrupted at t = ")


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_in_the_first_loop_stops_the_one_beside_it(
    tmp_path: Path, capsys, monkeypatch, sig: int, code: int
) -> None:
    """The signal arrives while both loops integrate: the first run is kept as interrupted,
    the second, stopped in its thread, is not kept (as if it had not started), and no thread
    is left running."""
    monkeypatch.setattr(comparison, "_cores", lambda: 2)
    original = RunPlan.start

    def start_then_signal(self: RunPlan, **kwargs):  # type: ignore[no-untyped-def]
        started = original(self, **kwargs)
        threading.Timer(0.3, os.kill, (os.getpid(), sig)).start()  # the first loop: 1.4 s
        return started

    monkeypatch.setattr(RunPlan, "start", start_then_signal)
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), "--quiet"]) == code
    err = capsys.readouterr().err
    assert "interrupted at t = " in err and "not run: non_adaptive" in err, err
    kept = load_run(out / "adaptive" / "trajectory.npz")
    assert kept.stop_reason == "interrupted" and not (out / "non_adaptive").exists()
    assert not _background_threads() and not interrupts.pending()
