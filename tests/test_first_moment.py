"""The first-moment least squares (S1)-(S2): an exact run identified, the Gram against the rows
written out, the normal equations about any point, the translation-noise term, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import momentum_state
from scipy import signal

from ffadapt.control.estimation import MomentumRLS, RLSSettings
from ffadapt.control.first_moment import FirstMomentLS
from ffadapt.exceptions import ConfigError


@pytest.fixture(scope="module")
def exact_states(practical):
    """4 s of the practical circle, exact, as inverted-chain states at 1 kHz."""
    from ffadapt.scenarios import simulate

    run = simulate(practical, duration=4.0, backend="python", record_dt=1e-3).run
    states = []
    for k in range(run.num_samples):
        pose, tw = run.ee_pose[k], run.ee_twist[k]
        R = pin.XYZQUATToSE3(pose).rotation
        states.append(practical.robot.inverted_state_from_ee(
            pose, run.phi[k], np.r_[R.T @ tw[:3], R.T @ tw[3:]], run.dphi[k]))  # fmt: skip
    return states


def _settings(**kw):
    return RLSSettings(
        control_period=1e-3, velocity_std=(1e-3,) * 13, linear_rows="first-moment", **kw
    )


@pytest.mark.parametrize("angular_information", [1.0, 0.24])
def test_an_exact_run_gives_the_parameters(practical, exact_states, angular_information):
    """Exact rows fit exactly: what is left is the prior's pull under the residual's floor.

    Measured: masses to 4e-9, weighted error 3e-9, L to 2e-11 kg m^2/s (the online
    MomentumRLS on the same rows: weighted error 3e-3, its noise model's weights); two
    updates held at the start, when one sample's rows cannot be factorised. Weighing the
    angular rows less changes nothing here: rows that all hold exactly have the same least
    squares under any weights.
    """
    from ffadapt.analysis.excitation import weighted_parameter_error

    settings = _settings(update_period=0.01, angular_information=angular_information)
    est = FirstMomentLS(practical.regressor, settings, practical.a_nominal)
    assert est.d == 26
    s = est.initial_state()
    for q, v in exact_states:
        s = est.step(q, v, s)
        assert np.all(np.isfinite(est.estimate(s)))
    a = est.estimate(s)[:20]
    assert a[0] == pytest.approx(practical.a_true[0], rel=1e-6)
    assert a[10] == pytest.approx(practical.a_true[10], rel=1e-6)
    assert weighted_parameter_error(a, practical.a_true) < 1e-6
    assert np.allclose(est.momentum(s), 0.0, atol=1e-8)
    assert est.failures(s) <= 5
    assert est.plausible(s)


def test_the_gram_is_the_sum_of_the_filtered_rows(practical, rng):
    """Step 1 against the rows filtered by scipy over the whole sequence, forgotten alike."""
    lam, N = 0.97, 40
    est = FirstMomentLS(practical.regressor, _settings(cutoff=200.0, forgetting=lam),
                        practical.a_nominal)  # fmt: skip
    s = est.initial_state()
    raw = []
    for _ in range(N):
        q, v = momentum_state(practical, rng)
        raw.append(est.raw_rows(q, v))
        s = est.step(q, v, s)
    filtered = signal.sosfilt(est.filter.sos, np.array(raw), axis=0)
    G = np.zeros((9 * 27, 9 * 27))
    n = 0.0
    for u in filtered:
        z = est.stacked(u).ravel()
        G = lam * G + np.outer(z, z)
        n = lam * n + 1.0
    # the rows reach ~1e3 (kg m, kg m^2/s), their squares ~1e6: round-off of 40 sums
    assert np.allclose(est.gram(s).reshape(G.shape), G, rtol=1e-12, atol=1e-12 * np.abs(G).max())
    assert s[est._n] == pytest.approx(n, rel=1e-14)


def test_normal_equations_are_the_weighted_rows_about_the_centre_of_mass(practical, rng):
    """Step 3's contraction of the Gram against the sum written out over the rows."""
    est = FirstMomentLS(practical.regressor, _settings(cutoff=200.0), practical.a_nominal)
    s = est.initial_state()
    Z = []
    for _ in range(60):
        q, v = momentum_state(practical, rng)
        q[:3] += 1e-3 * rng.standard_normal(3)  # not a motion: the first moment varies
        u_f, _ = est.filter.step(est.raw_rows(q, v), s[est._zi])
        s = est.step(q, v, s)
        Z.append(est.stacked(u_f))
    x = est.x0 + est.prior_std * 0.1 * rng.standard_normal(est.d)
    x[20:23] = est.rows.known_mass * np.array([0.3, -0.1, 0.2])  # M c, c inside the system
    c = est.centre_of_mass(x)
    K = np.hstack([np.eye(3), -pin.skew(c)])
    xt = np.append(x, -1.0)
    e_F = np.array([z[:3] @ xt for z in Z])
    e_A = np.array([K @ (z[3:] @ xt) for z in Z])
    y2 = np.array([[z[m, -1] ** 2 for m in range(6)] for z in Z]).mean(0)
    floor_F, floor_A = 1e-12 * y2[:3].mean(), 1e-12 * y2[3:].mean()
    dof = 1.0 - est.d / (6.0 * len(Z) * est.noise_gain)  # 6 rows, d unknowns
    assert 0 < dof and est.residual_dof(len(Z)) == pytest.approx(dof, rel=1e-14)
    w_F = dof * est.noise_gain / ((e_F**2).sum(1).mean() / 3.0 + floor_F)
    W_A = dof * est.noise_gain * np.linalg.inv(e_A.T @ e_A / len(Z) + floor_A * np.eye(3))
    m = est.mass_functional()
    N_F = sum(z[:3].T @ z[:3] for z in Z)
    expected = w_F * (N_F - est.translation_noise(s) * np.outer(m, m)) + sum(
        (K @ z[3:]).T @ W_A @ (K @ z[3:]) for z in Z
    )
    got = est.normal_equations(s, x)
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-10 * np.abs(expected).max())


def test_the_translation_noise_is_the_least_ratio(practical, rng):
    """lambda = min of x^T N_F x / M^2: reached at N_F^-1 m, exceeded everywhere else."""
    est = FirstMomentLS(practical.regressor, _settings(cutoff=200.0), practical.a_nominal)
    s = est.initial_state()
    for _ in range(60):
        q, v = momentum_state(practical, rng)
        s = est.step(q, v, s)
    lam = est.translation_noise(s)
    assert lam > 0
    G = est.gram(s)
    cols = np.r_[0:4, 10:14, 20:23, 26]  # each body's m and m c, g0, the right-hand side
    N = (G[0, :, 0, :] + G[1, :, 1, :] + G[2, :, 2, :])[np.ix_(cols, cols)]
    m = est.mass_functional()[cols]
    best = np.linalg.solve(N, m)
    assert best @ N @ best / (m @ best) ** 2 == pytest.approx(lam, rel=1e-8)
    for _ in range(20):
        x = best + 1e-2 * np.abs(best).max() * rng.standard_normal(best.size)
        assert x @ N @ x / (m @ x) ** 2 >= lam * (1 - 1e-9)


def test_an_implausible_estimate_leaves_the_applied_one_as_it_is():
    """A mass that is not positive: the identifying controller keeps what it applies."""
    from ffadapt.scenarios import get_scenario

    sc = get_scenario("paper-noisy")
    ctrl = sc.make_controller("momentum_identification", linear_rows="first-moment")
    est = ctrl.identifier
    s = est.initial_state()
    s[est._P] = np.diag((1e-3 * est.prior_std) ** 2).ravel()  # as if well informed
    s[est._x] = est.x0 + 1e-3 * est.prior_std
    assert est.plausible(s)
    applied, informed, _ = ctrl._applied(s, est.x0[:20])
    assert informed == est.d and not np.allclose(applied, est.x0[:20])
    s[est._x.start + 10] = -5.0  # the target's mass
    assert not est.plausible(s)
    previous = sc.a_true.copy()
    applied, informed, projected = ctrl._applied(s, previous)
    assert applied is previous and informed == 0 and not projected


def test_the_momentum_identifier_takes_it_unless_told_or_moving():
    from ffadapt.scenarios import get_scenario

    sc = get_scenario("paper-noisy")
    assert isinstance(sc.make_controller("momentum_identification").identifier, FirstMomentLS)
    rows = sc.make_controller("momentum_identification", linear_rows="momentum").identifier
    assert isinstance(rows, MomentumRLS)
    # a linear momentum at the start moves the first moment: the momentum rows then
    tumbling = get_scenario("paper-tumbling")
    assert isinstance(tumbling.make_controller("momentum_identification").identifier, FirstMomentLS)
    h = tumbling.initial_momentum.copy()
    h[:3] = (0.1, 0.0, 0.0)
    moving = tumbling.replace(initial_momentum=h)
    assert isinstance(moving.make_controller("momentum_identification").identifier, MomentumRLS)


def test_the_rows_get_no_weight_until_they_outnumber_the_unknowns(practical):
    est = FirstMomentLS(practical.regressor, _settings(), practical.a_nominal)  # 1 Hz, 1 kHz
    g = est.noise_gain  # ~2.2e-3: one independent sample per ~450
    assert 2e-3 < g < 2.5e-3
    first = est.d / (6.0 * g)  # samples: ~2 s
    assert est.residual_dof(0.0) == 0.0 and est.residual_dof(0.99 * first) == 0.0
    assert est.residual_dof(2.0 * first) == pytest.approx(0.5, rel=1e-12)


def test_bad_input_is_refused(practical):
    with pytest.raises(ConfigError, match="linear_rows"):
        FirstMomentLS(practical.regressor, RLSSettings(control_period=1e-3,
                      velocity_std=(1.0,) * 13), practical.a_nominal)  # fmt: skip
    with pytest.raises(ConfigError, match="x0"):
        FirstMomentLS(practical.regressor, _settings(), np.zeros(7))
    with pytest.raises(ConfigError, match="settings"):
        FirstMomentLS(practical.regressor, {"linear_rows": "first-moment"}, practical.a_nominal)


def test_the_angular_rows_weight_scales_their_normal_equations(practical, rng):
    """(S2) is linear in the angular rows' weight: N(1) - N(1/2) = 2 (N(1/2) - N(1/4)), and
    the first-moment block alone (N(1) - 2 (N(1) - N(1/2))) is positive semi-definite."""
    make = lambda f: FirstMomentLS(  # noqa: E731
        practical.regressor, _settings(cutoff=50.0, angular_information=f), practical.a_nominal
    )
    est = make(1.0)
    s = est.initial_state()
    for _ in range(300):
        s = est.step(*momentum_state(practical, rng), s)
    x = est.estimate(s)  # the same rows and estimate, weighed three ways
    N = {f: make(f).normal_equations(s, x) for f in (1.0, 0.5, 0.25)}
    scale = np.abs(N[1.0]).max()
    assert np.abs(N[1.0] - N[0.5]).max() > 1e-3 * scale  # the angular rows carry weight
    assert np.abs((N[1.0] - N[0.5]) - 2.0 * (N[0.5] - N[0.25])).max() < 1e-10 * scale
    first_moment = N[1.0] - 2.0 * (N[1.0] - N[0.5])
    assert np.linalg.eigvalsh(first_moment).min() > -1e-9 * np.abs(first_moment).max()


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan"), True, "1"])
def test_angular_information_out_of_range_is_refused(bad):
    with pytest.raises(ConfigError, match="angular_information"):
        _settings(angular_information=bad)
