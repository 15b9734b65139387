"""The recursive estimator (R1) on exact rows, its bounded covariance, the gate, bad settings."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import momentum_state

from ffadapt.control.estimation import (
    MomentumRLS,
    RLSSettings,
    gate,
    momentum_noise_covariance,
)
from ffadapt.dynamics.momentum import root_to_world_momentum_map
from ffadapt.exceptions import ConfigError


def _run(scenario, rng, settings, N, h_world=None, x0=None):
    est = MomentumRLS(scenario.regressor, settings, scenario.a_nominal if x0 is None else x0)
    s = est.initial_state()
    for _ in range(N):
        q, v = momentum_state(scenario, rng, h_world)
        s = est.step(q, v, s)
    return est, s


#: the samples here are independent random states, not a motion: a 1 Hz filter would average
#: them away, so these tests filter at 200 Hz (the filtered relation is exact at any cut-off)
CUTOFF = 200.0


def test_exact_rows_give_the_posterior_identity(practical, rng):
    """With exact rows, Omega (x_hat - a) = Omega_0 (x0 - a): only the prior pulls."""
    st = RLSSettings(
        control_period=1e-3, velocity_std=(1.0,) * 13, noise_update_period=1e-3, cutoff=CUTOFF
    )
    est, s = _run(practical, rng, st, 300)
    x = est.estimate(s)
    Om, Om0 = est.information(s), np.diag(est.prior_std**-2.0)
    lhs = Om @ (x - practical.a_true)
    rhs = Om0 @ (est.x0 - practical.a_true)
    # Omega grows to ~1e10 over 300 random samples: the identity holds to ~1e-12 of |Omega x|
    assert np.allclose(lhs, rhs, atol=1e-11 * np.abs(Om @ x).max())
    assert est.failures(s) == 0


def test_momentum_is_estimated_with_the_parameters(practical, rng):
    h = np.array([2.0, 1.0, -1.0, 3.0, -2.0, 1.5])
    # a wide prior (so that it hardly pulls) and the plug-in noise model: the posterior-averaged
    # one (R2) would, rightly, make the rows as uncertain as a 1e4 kg prior makes them
    # (velocity noise 1e-3: the weights S^-1 ~1e6 times those of unit noise, so that the
    # information dwarfs the prior's 1e-8)
    st = RLSSettings(
        control_period=1e-3,
        velocity_std=(1e-3,) * 13,
        estimate_momentum=True,
        prior_std=(1e4,) * 20,
        momentum_prior_std=(1e4,) * 6,
        noise_model="plug-in",
        cutoff=CUTOFF,
        noise_update_period=1e-3,
    )
    est, s = _run(practical, rng, st, 300, h_world=h)
    x = est.estimate(s)
    Om, Om0 = est.information(s), np.diag(est.prior_std**-2.0)
    truth = np.concatenate([practical.a_true, h])
    assert np.allclose(Om @ (x - truth), Om0 @ (est.x0 - truth), atol=1e-11 * np.abs(Om @ x).max())
    # the prior's pull Omega^-1 Omega_0 (x0 - truth): smallest information ~1 against 1e-8
    assert np.allclose(x[20:], h, atol=1e-5)
    assert np.allclose(x[:20], practical.a_true, atol=1e-4)


def test_forgetting_keeps_the_covariance_below_the_prior(practical, rng):
    st = RLSSettings(control_period=1e-3, velocity_std=(1.0,) * 13, forgetting=0.9, cutoff=CUTOFF)
    est, s = _run(practical, rng, st, 50)
    Om, Om0 = est.information(s), np.diag(est.prior_std**-2.0)
    # Omega - Omega_0 >= 0 is a sum of PSD terms; round-off ~1e-16 of |Omega|
    assert np.linalg.eigvalsh(Om - Om0)[0] >= -1e-12 * np.abs(Om).max()


def test_momentum_noise_covariance_is_its_definition(practical, rng):
    """(R2): ``S = H6(a) Sigma_v H6(a)^T + sum_ij P_ij B_i Sigma_v B_j^T`` (``B_i`` the column
    ``i`` of H6's linear map, here ``inertia(e_i) - H_known`` one by one), plus the floor on
    the diagonal; ``X^-1 S X^-T`` in the world frame. The double sum written out is an
    independent computation of the one product the function makes."""
    reg = practical.regressor
    for _ in range(3):
        q, v = momentum_state(practical, rng)
        reg.update(q, v)
        var = rng.uniform(1e-6, 1e-4, reg.nv)
        a = practical.a_true + rng.normal(size=20)
        A = rng.normal(size=(20, 20))
        P = 1e-2 * A @ A.T
        H6 = reg.inertia(a)[:6]
        B = [reg.inertia(e)[:6] - reg.H_known[:6] for e in np.eye(20)]
        S = (H6 * var) @ H6.T
        for i in range(20):
            for j in range(20):
                S += P[i, j] * (B[i] * var) @ B[j].T
        floor = 1e-6 * np.trace(S) / 6.0
        expected = S + floor * np.eye(6)
        got = momentum_noise_covariance(reg, q, a, var, P=P, noise_floor=1e-6)
        # entries ~1e2 x 1e-4 summed over 400 terms in another order
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
        X_inv = root_to_world_momentum_map(q[:7])
        world = momentum_noise_covariance(reg, q, a, var, P=P, frame="world", noise_floor=0.0)
        S_w = X_inv @ S @ X_inv.T
        np.testing.assert_allclose(world, S_w, rtol=0, atol=1e-13 * np.abs(S_w).max())
        plug_in = momentum_noise_covariance(reg, q, a, var, noise_floor=0.0)
        P0 = (H6 * var) @ H6.T
        np.testing.assert_allclose(plug_in, P0, rtol=0, atol=1e-14 * np.abs(P0).max())


def test_gate_takes_the_estimate_where_informed_only():
    x0, x = np.zeros(3), np.array([1.0, 2.0, 3.0])
    prior = np.ones(3)
    assert np.allclose(gate(x, x0, np.diag([1e-4, 1e-4, 1e-4]), prior, 0.1)[0], x)
    assert np.allclose(gate(x, x0, np.eye(3), prior, 0.1)[0], x0)
    out, n = gate(x, x0, np.diag([1e-4, 1.0, 1e-4]), prior, 0.1)
    assert n == 2 and np.allclose(out, [1.0, 0.0, 3.0])
    with pytest.raises(ConfigError, match="threshold"):
        gate(x, x0, np.eye(3), prior, 1.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"forgetting": 0.0},
        {"forgetting": 1.5},
        {"cutoff": 500.0},  # Nyquist of 1 kHz
        {"cutoff": -1.0},
        {"velocity_std": (-1.0,) * 13},
        {"noise_model": "oracle"},
        {"noise_update_period": 1.5e-3},  # not a multiple of 1 ms
        {"linear_rows": "position"},
        {"position_std": -1e-3},
        {"pose_delay": -1},
        {"pose_delay": 1.5},
        {"angular_std": -1.0},
    ],
)
def test_bad_settings_are_refused(kwargs):
    base = {"control_period": 1e-3, "velocity_std": (1.0,) * 13}
    with pytest.raises(ConfigError):
        RLSSettings(**{**base, **kwargs})


def test_first_moment_rows_online_on_an_exact_run(practical):
    """(F1) online: the recorded states of an exact run identify the parameters, zero momentum.

    4 s of the practical circle recorded at 1 kHz, the filter at 1 Hz: the filtered relation
    is exact, so what is left is the prior's weight after 4 s of a slow circle.
    """
    from ffadapt.analysis.excitation import weighted_parameter_error
    from ffadapt.scenarios import simulate

    run = simulate(practical, duration=4.0, backend="python", record_dt=1e-3).run
    robot = practical.robot
    std = (1e-3,) * 3 + (1e-4,) * 3 + (4e-5,) * 7
    settings = RLSSettings(control_period=1e-3, velocity_std=std, linear_rows="first-moment",
                           position_std=1e-3, update_period=0.01)  # fmt: skip
    est = MomentumRLS(practical.regressor, settings, practical.a_nominal)
    assert est.d == 26 and est.frame == "world"
    s = est.initial_state()
    for k in range(run.num_samples):
        pose, tw = run.ee_pose[k], run.ee_twist[k]
        R = pin.XYZQUATToSE3(pose).rotation
        q, v = robot.inverted_state_from_ee(pose, run.phi[k], np.r_[R.T @ tw[:3], R.T @ tw[3:]],
                                            run.dphi[k])  # fmt: skip
        s = est.step(q, v, s)
    a = est.estimate(s)[:20]
    # measured: masses -0.24 % and -0.16 %, weighted error 3.0e-3 (the momentum rows' 1.2e-3),
    # angular momentum 9e-5 kg m^2/s; the planned model was 0.36 away
    assert a[0] == pytest.approx(practical.a_true[0], rel=5e-3)
    assert a[10] == pytest.approx(practical.a_true[10], rel=5e-3)
    assert weighted_parameter_error(a, practical.a_true) < 1e-2
    assert np.allclose(est.momentum(s), 0.0, atol=1e-3)
    assert est.momentum(s)[:3].tolist() == [0.0, 0.0, 0.0]


def test_pose_delay_pairs_the_previous_pose_with_the_joints_of_now(practical, rng):
    settings = RLSSettings(control_period=1e-3, velocity_std=(1.0,) * 13, cutoff=CUTOFF,
                           linear_rows="first-moment", pose_delay=1)  # fmt: skip
    est = MomentumRLS(practical.regressor, settings, practical.a_nominal)
    rows = est.rows
    s = est.initial_state()
    (q1, v1), (q2, v2) = momentum_state(practical, rng), momentum_state(practical, rng)
    s = est.step(q1, v1, s)
    new = s.copy()
    W0, A, used = est._rows(q2, v2, s, new, True)
    assert np.array_equal(used[:7], q1[:7]) and np.array_equal(used[7:], q2[7:])
    G0, G = rows.first_moment_rows(used)
    assert np.allclose(W0[:3], G0) and np.allclose(A[:3], G)


def test_noise_free_sensors_build_every_identifier():
    """Sensors scaled to zero noise give zero position and velocity noise: the identifiers
    are still built (a relative floor keeps the rows' weights finite), as the study's x0 needs."""
    from ffadapt.scenarios import get_scenario

    sc = get_scenario("paper-noisy")
    quiet = sc.replace(sensors=sc.sensors.scaled(0.0))
    q, v = momentum_state(quiet, np.random.default_rng(0))
    ctrl = quiet.make_controller("momentum_identification")  # the first-moment rows
    assert ctrl.identifier.settings.position_std == 0.0
    ident = ctrl.identifier  # weights from the residual, floored (no noise model)
    s = ident.step(q, v, ident.initial_state())
    assert np.all(np.isfinite(ident.estimate(s))) and np.all(np.isfinite(ident.covariance(s)))
    rows = quiet.make_controller("momentum_identification", linear_rows="momentum").identifier
    quiet.regressor.update(q, v)
    assert np.all(np.linalg.eigvalsh(rows.noise_covariance(q, rows.initial_state())) > 0)
