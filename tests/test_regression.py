"""Regression against the saved short runs of ``tests/data/`` (see ``regression_cases.py``;
regenerate with ``python scripts/make_regression_data.py --write`` only when a change of
results is intended).

Tolerances: the saved and the new run execute the same arithmetic; they can differ only by
floating-point evaluation order (BLAS kernels, library versions), ~1e-16 relative per
operation. Over 1 s of closed loop that grows to ~1e-12 here (measured between the
implementations before and after the hot-path work), so 1e-9 [m, rad] leaves three orders
of margin while a real change shows far above it (see ``test_tolerance_detects_a_change``).
"""

from __future__ import annotations

import numpy as np
import pytest
from regression_cases import CASES, path_of, simulate_case

from ffadapt.analysis import load_run

ATOL_POSE = 1e-9  # [m], [quaternion units]
ATOL_JOINT = 1e-9  # [rad], [rad/s]
RTOL_TAU = 1e-7  # of the largest torque: torques react to the state through large gains
RTOL_PARAM = 1e-9  # of each parameter's scale (max |a_true| of its body)


def _compare(saved, new) -> dict[str, float]:
    scale = np.maximum(np.abs(saved.a_true).reshape(2, 10).max(axis=1).repeat(10), 1.0)
    return {
        "base_pose": float(np.abs(saved.base_pose - new.base_pose).max()),
        "ee_pose": float(np.abs(saved.ee_pose - new.ee_pose).max()),
        "phi": float(np.abs(saved.phi - new.phi).max()),
        "dphi": float(np.abs(saved.dphi - new.dphi).max()),
        "tau": float(np.abs(saved.tau - new.tau).max() / max(np.abs(saved.tau).max(), 1e-12)),
        "a_hat": float((np.abs(saved.a_hat - new.a_hat) / scale).max()),
    }


def _backends() -> list:
    from ffadapt.sim import compiled

    skip = pytest.mark.skipif(not compiled.is_available(), reason=compiled.unavailable_reason())
    return ["python", pytest.param("compiled", marks=skip)]


@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("name", sorted(CASES))
def test_resimulation_matches_saved_run(name: str, backend: str) -> None:
    """Both backends reproduce the saved runs (made on the Python backend) unchanged."""
    saved = load_run(path_of(name))
    result = simulate_case(name, backend)
    assert result.complete, result.message
    assert result.metadata["backend"] == backend
    new = result.run
    np.testing.assert_array_equal(saved.t, new.t)
    dev = _compare(saved, new)
    assert dev["base_pose"] <= ATOL_POSE and dev["ee_pose"] <= ATOL_POSE, dev
    assert dev["phi"] <= ATOL_JOINT and dev["dphi"] <= ATOL_JOINT, dev
    assert dev["tau"] <= RTOL_TAU, dev
    assert dev["a_hat"] <= RTOL_PARAM, dev


def test_tolerance_detects_a_change() -> None:
    """A small change of the controller (Λ_q by 1 %) moves the run far beyond the
    tolerances: the comparison can fail."""
    from ffadapt.control import Gains
    from ffadapt.scenarios import practical_scenario, simulate

    name = "practical_continuous_adaptive"
    saved = load_run(path_of(name))
    sc = practical_scenario()
    g = sc.gains
    sc = sc.replace(gains=Gains(g.K_v, g.Lambda, 1.01 * g.Lambda_q, g.Gamma_inv, name="perturbed"))
    settings = {k: v for k, v in CASES[name].items() if k != "adapt"}
    new = simulate(sc, adapt=True, **settings).run
    dev = _compare(saved, new)
    assert dev["phi"] > 100 * ATOL_JOINT or dev["tau"] > 100 * RTOL_TAU, dev


def test_saved_sampled_runs_conserve_momentum() -> None:
    """Sampled mode at 1 kHz: total momentum stays zero (no external force) — linear
    [kg m/s] and angular [kg m^2/s] to 1e-9, round-off of ~300 kg x 1 m/s sums."""
    for name in ("practical_sampled_adaptive", "practical_sampled_non_adaptive"):
        run = load_run(path_of(name))
        assert np.abs(run.momentum).max() <= 1e-9, (name, np.abs(run.momentum).max())
