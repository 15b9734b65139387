"""The saved runs of ``tests/data/`` and how they are made (shared by the regression test
and ``scripts/make_regression_data.py``)."""

from __future__ import annotations

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"

#: name -> simulate() settings on the practical scenario; short runs, recorded every 10 ms
CASES: dict[str, dict[str, object]] = {
    "practical_continuous_adaptive": {
        "adapt": True,
        "mode": "continuous",
        "duration": 1.0,
        "record_dt": 0.01,
    },
    "practical_continuous_non_adaptive": {
        "adapt": False,
        "mode": "continuous",
        "duration": 1.0,
        "record_dt": 0.01,
    },
    "practical_sampled_adaptive": {
        "adapt": True,
        "mode": "sampled",
        "control_rate": 1000.0,
        "duration": 1.0,
        "record_dt": 0.01,
    },
    "practical_sampled_non_adaptive": {
        "adapt": False,
        "mode": "sampled",
        "control_rate": 1000.0,
        "duration": 1.0,
        "record_dt": 0.01,
    },
}


def simulate_case(name: str, backend: str = "python"):
    """Re-simulate one case (on the Python reference by default, as the saved runs were
    made); returns the :class:`~ffadapt.scenarios.run.SimulationResult`."""
    from ffadapt.scenarios import practical_scenario, simulate

    settings = dict(CASES[name])
    adapt = bool(settings.pop("adapt"))
    return simulate(practical_scenario(), adapt=adapt, backend=backend, **settings)  # type: ignore[arg-type]


def path_of(name: str) -> Path:
    return DATA_DIR / f"{name}.npz"
