"""Offline least squares (O2) recovers the parameters (and the momentum) from exact data."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import momentum_state

from ffadapt.analysis.excitation import weighted_parameter_error
from ffadapt.analysis.identification import fit_rows, identify_run, row_covariances
from ffadapt.dynamics.momentum import MomentumRegressor
from ffadapt.exceptions import ConfigError
from ffadapt.scenarios import simulate
from ffadapt.sim import SensorNoise


def _rows(scenario, rng, N, h_world=None, frame="root"):
    rows = MomentumRegressor(scenario.regressor)
    q = np.empty((N, 7 + scenario.robot.n))
    W0, A = np.empty((N, 6)), np.empty((N, 6, 20))
    for k in range(N):
        q[k], v = momentum_state(scenario, rng, h_world)
        W0[k], A[k] = rows.rows(q[k], v, frame=frame)
    return np.arange(N) * 1e-3, q, W0, A


@pytest.mark.parametrize("weighting", ["none", "residual", "model"])
def test_exact_random_states_give_the_parameters(practical, rng, weighting):
    t, q, W0, A = _rows(practical, rng, 60)
    cov = None
    if weighting == "model":
        std = np.ones(13)

        def cov(a):
            return row_covariances(practical.regressor, q, a, std)

    fit = fit_rows(t, W0, A, cutoff=None, weighting=weighting, row_covariance=cov)
    # random states excite every direction (cond ~1e2): round-off ~1e-12 of the largest column
    assert np.allclose(fit.a_hat, practical.a_true, rtol=1e-8, atol=1e-8)


def test_exact_random_states_give_the_momentum_too(practical, rng):
    h = np.array([3.0, -2.0, 1.0, 5.0, 0.5, -4.0])  # kg m/s, kg m^2/s
    t, _, W0, A = _rows(practical, rng, 60, h_world=h, frame="world")
    fit = fit_rows(t, W0, A, cutoff=None, estimate_momentum=True, weighting="none", frame="world")
    assert np.allclose(fit.a_hat, practical.a_true, rtol=1e-8, atol=1e-8)
    assert np.allclose(fit.h0, h, atol=1e-8)  # the same round-off, kg m/s


def test_a_run_with_exact_measurements_gives_the_parameters(practical):
    """Filtered rows of a simulated run (4 s of the practical circle, exact data)."""
    run = simulate(practical, duration=4.0, backend="python").run
    std = SensorNoise.servicer().velocity_noise_std(practical.robot, 1e-3)
    fit = identify_run(run, practical.robot, practical.regressor, cutoff=1.0, velocity_std=std)
    # the filter keeps W0_f + A_f a = 0 exactly; what is left is the rows' round-off amplified
    # by the conditioning of 4 s of a slow circle (~1e4): 1e-9 in the weighted error
    assert weighted_parameter_error(fit.a_hat, practical.a_true) < 1e-7


def test_bad_inputs_are_refused(practical, rng):
    t, _, W0, A = _rows(practical, rng, 10)
    with pytest.raises(ConfigError, match="weighting"):
        fit_rows(t, W0, A, weighting="ols")
    with pytest.raises(ConfigError, match="row_covariance"):
        fit_rows(t, W0, A, weighting="model")
    with pytest.raises(ConfigError, match="cutoff"):
        fit_rows(t, W0, A, cutoff=600.0)  # above Nyquist of 1 kHz rows
    with pytest.raises(ConfigError, match="evenly"):
        fit_rows(np.r_[t[:-1], 1.0], W0, A, cutoff=1.0)


def test_first_moment_rows_give_the_parameters_from_an_exact_run(practical):
    """(O4) on 4 s of an exact run: the first moment and the angular momentum rows suffice."""
    run = simulate(practical, duration=4.0, backend="python").run
    fit = identify_run(run, practical.robot, practical.regressor, linear="first-moment")
    assert fit.linear == "first-moment" and fit.first_moment is not None
    # the same conditioning as the momentum rows' test above: 1e-9 measured
    assert weighted_parameter_error(fit.a_hat, practical.a_true) < 1e-7
    # g0 / M is the system's centre of mass, and the momentum is zero
    model = practical.plant_model()
    total = sum(inertia.mass for inertia in model.inertias)
    robot = practical.robot
    pose = run.ee_pose[0]
    R = pin.XYZQUATToSE3(pose).rotation
    tw = run.ee_twist[0]
    q, _ = robot.inverted_state_from_ee(pose, run.phi[0], np.r_[R.T @ tw[:3], R.T @ tw[3:]],
                                        run.dphi[0])  # fmt: skip
    com = pin.centerOfMass(model, model.createData(), q)
    assert np.allclose(fit.first_moment / total, com, atol=1e-8)
    assert np.allclose(fit.h0, 0.0, atol=1e-8)
    with pytest.raises(ConfigError, match="linear"):
        identify_run(run, practical.robot, practical.regressor, linear="position")
    with pytest.raises(ConfigError, match="pose_delay"):
        identify_run(run, practical.robot, practical.regressor, pose_delay=-1.0)
    with pytest.raises(ConfigError, match="weighting"):
        identify_run(run, practical.robot, practical.regressor, linear="first-moment",
                     weighting="model")  # fmt: skip
