"""Gains (§IV) and their validation; the adaptive controller's refusal of bad input; and what
the controller's outputs satisfy at one instant (no integration: closed-loop runs are tested
elsewhere).

The instant checks use the paper scenario's robot and regressor at a seeded random state, a
random estimate ``a_hat`` and non-scalar gains (so that the frame change ``R^T Λ R`` of the
Cartesian gain is exercised). Scales: H ~1e3, references and rates ~1, gains ~1-10.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.control import AdaptiveController, Gains, Measurement, Reference
from ffadapt.dynamics import PARAM_NAMES, orientation_error, orientation_error_rate
from ffadapt.exceptions import ConfigError, FFAdaptError, GainError, SingularityError, StateError
from ffadapt.scenarios import Scenario, practical_scenario

GAIN_SIZES = {"K_v": 6, "Lambda": 6, "Lambda_q": 7, "Gamma_inv": 20}


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return practical_scenario()


def random_spd(rng: np.random.Generator, n: int, low: float, high: float) -> np.ndarray:
    """Symmetric positive definite, eigenvalues in [low, high], not diagonal."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q @ np.diag(rng.uniform(low, high, n)) @ Q.T


def skew_mul(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    return pin.skew(w) @ x


# --------------------------------------------------------------------------- gain sets


def test_paper_gains_are_the_printed_ones() -> None:
    """§IV: K_v = diag(20, 20, 20, 3000, 3000, 3000), Λ = 0.3 I, Λ_q = 0.2 I (7), Γ⁻¹ of
    the paper (its mapping to our order is tested in test_parameters.py)."""
    g = Gains.paper()
    assert g.name == "paper"
    np.testing.assert_array_equal(g.K_v, np.diag([20.0, 20.0, 20.0, 3000.0, 3000.0, 3000.0]))
    np.testing.assert_array_equal(g.Lambda, 0.3 * np.eye(6))
    np.testing.assert_array_equal(g.Lambda_q, 0.2 * np.eye(7))
    diag = dict(zip(PARAM_NAMES, np.diag(g.Gamma_inv), strict=True))
    assert (diag["base.m"], diag["base.Ixx"], diag["target.m"], diag["target.Izz"]) == (
        5e2,
        50.0,
        1e3,
        5e3,
    )
    np.testing.assert_array_equal(g.Gamma_inv, np.diag(np.diag(g.Gamma_inv)))
    # Γ = (Γ⁻¹)⁻¹ of a diagonal: reciprocal entries to one rounding
    np.testing.assert_allclose(np.diag(g.Gamma), 1.0 / np.diag(g.Gamma_inv), rtol=1e-15)
    for M in (g.K_v, g.Lambda, g.Lambda_q, g.Gamma_inv):  # frozen like the dataclass
        with pytest.raises(ValueError):
            M[0, 0] = 1.0


def test_practical_gains() -> None:
    """The paper's gains with K_v's orientation entries lowered (default 20) and Λ, Λ_q
    scaled (default 10x); Γ⁻¹ as printed."""
    p, g = Gains.paper(), Gains.practical()
    assert g.name == "practical"
    np.testing.assert_array_equal(g.K_v, 20.0 * np.eye(6))
    np.testing.assert_array_equal(np.diag(Gains.practical(K_o=50.0).K_v), [20] * 3 + [50] * 3)
    np.testing.assert_array_equal(g.Lambda, 10.0 * p.Lambda)
    np.testing.assert_array_equal(g.Lambda_q, 10.0 * p.Lambda_q)
    np.testing.assert_array_equal(Gains.practical(feedback_scale=1.0).Lambda, p.Lambda)
    np.testing.assert_array_equal(g.Gamma_inv, p.Gamma_inv)
    assert Gains.paper(n=6).Lambda_q.shape == (6, 6)


def _bad(kind: str, size: int) -> np.ndarray:
    M = np.eye(size)
    if kind == "shape":
        return np.eye(size + 1)
    if kind == "vector shape":
        return np.ones(size - 1)
    if kind == "asymmetric":
        M[0, 1] = 0.1
    elif kind == "not positive definite":
        M[-1, -1] = -1.0
    elif kind == "singular":
        M[-1, -1] = 0.0
    elif kind == "NaN":
        M[0, 0] = np.nan
    elif kind == "inf":
        M[0, 0] = np.inf
    return M


@pytest.mark.parametrize("gain", list(GAIN_SIZES))
@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("shape", "shape"),
        ("vector shape", "shape"),
        ("asymmetric", "not symmetric"),
        ("not positive definite", "not positive definite"),
        ("singular", "not positive definite"),
        ("NaN", "non-finite"),
        ("inf", "non-finite"),
    ],
)
def test_bad_gain_is_refused_by_name(gain: str, kind: str, message: str) -> None:
    good = Gains.paper()
    kwargs = {name: getattr(good, name) for name in GAIN_SIZES}
    kwargs[gain] = _bad(kind, GAIN_SIZES[gain])
    with pytest.raises(GainError, match=message) as info:
        Gains(**kwargs)
    assert info.value.name == gain
    assert gain in str(info.value)
    assert isinstance(info.value, FFAdaptError)


# --------------------------------------------------------------------------- controller input


def _start(scenario: Scenario) -> tuple[Measurement, Reference]:
    q, v = scenario.initial_state()
    return Measurement(0.0, q, v), Reference(q[:7].copy(), np.zeros(6), np.zeros(6))


def _with(x: np.ndarray, index: int | slice, value: float) -> np.ndarray:
    y = np.array(x, dtype=float)
    y[index] = value
    return y


def test_bad_construction(scenario: Scenario) -> None:
    a0 = scenario.a_nominal
    for bad in (a0[:19], np.concatenate([a0, [0.0]]), a0.reshape(2, 10), _with(a0, 3, np.nan)):
        with pytest.raises(StateError) as info:
            AdaptiveController(scenario.robot, Gains.paper(), bad)
        assert info.value.name == "a_hat0"
    for option, value in (
        ("reading", "as printed"),
        ("dls_damping", -1.0),
        ("dls_damping", np.nan),
        ("nullspace_gain", -1.0),
    ):
        with pytest.raises(ConfigError) as info:  # options are configuration, not state
            AdaptiveController(scenario.robot, Gains.paper(), a0, **{option: value})
        assert str(info.value).startswith(f"{option}:"), str(info.value)
    with pytest.raises(ConfigError, match=r"^gains: they are for n=6"):  # gains for another arm
        AdaptiveController(scenario.robot, Gains.paper(n=6), a0)


def _bad_inputs(scenario: Scenario):
    """(argument named in the error, measurement, reference, state-or-None) cases."""
    meas, ref = _start(scenario)
    q, v = meas.q, meas.v
    M, Rf = Measurement, Reference
    yield "measurement.q", M(0.0, _with(q, 9, np.nan), v), ref
    yield "measurement.q", M(0.0, q[:-1], v), ref
    yield "measurement.v", M(0.0, q, _with(v, 7, np.nan)), ref
    yield "measurement.v", M(0.0, q, _with(v, 0, np.inf)), ref
    yield "measurement.q[3:7]", M(0.0, _with(q, 6, 1.1 * q[6] + 0.1), v), ref
    yield "measurement.q[3:7]", M(0.0, _with(q, slice(3, 7), 0.0), v), ref
    yield "reference.pose[3:7]", meas, Rf(_with(ref.pose, slice(3, 7), 0.6), ref.twist, ref.accel)
    yield "reference.pose", meas, Rf(ref.pose[:6], ref.twist, ref.accel)
    yield "reference.pose", meas, Rf(_with(ref.pose, 0, np.nan), ref.twist, ref.accel)
    yield "reference.twist", meas, Rf(ref.pose, np.zeros(5), ref.accel)
    yield "reference.twist", meas, Rf(ref.pose, np.zeros((6, 1)), ref.accel)
    yield "reference.accel", meas, Rf(ref.pose, ref.twist, _with(ref.accel, 2, np.nan))


@pytest.mark.parametrize("method", ["initial_state", "compute"])
def test_bad_measurement_or_reference(scenario: Scenario, method: str) -> None:
    """Each bad argument raises a StateError naming it, from both entry points."""
    controller = scenario.controller(adapt=True)
    meas0, ref0 = _start(scenario)
    state = controller.initial_state(meas0, ref0)
    for name, meas, ref in _bad_inputs(scenario):
        with pytest.raises(StateError) as info:
            if method == "initial_state":
                controller.initial_state(meas, ref)
            else:
                controller.compute(meas, ref, state)
        assert info.value.name == name, (name, str(info.value))
        assert isinstance(info.value, FFAdaptError)
    if method == "compute":
        for bad in (state[:-1], _with(state, 0, np.nan)):
            with pytest.raises(StateError) as info:
                controller.compute(meas0, ref0, bad)
            assert info.value.name == "state"


# --------------------------------------------------------------------------- singular H_em


def test_singular_coupling_inertia_natural(scenario: Scenario) -> None:
    """A zero estimate (base and target massless: the tip body of the known model is massless,
    so its column of Ĥ_em vanishes) with the arm straight (coaxial roll joints) makes Ĥ_em
    rank deficient: ``dls_damping=0`` raises, a damped inverse stays finite."""
    robot = scenario.robot
    q_b = robot.base_configuration(np.array([0.0, 0, 0, 0, 0, 0, 1]), np.zeros(robot.n))
    q, _ = robot.to_inverted(q_b)
    v = np.zeros(robot.inverted_model.nv)
    meas, ref = Measurement(0.0, q, v), Reference(q[:7].copy(), np.zeros(6), np.zeros(6))
    a_zero = np.zeros(20)
    reg = scenario.regressor
    reg.update(q, v)
    sv = np.linalg.svd(reg.inertia(a_zero)[:6, 6:], compute_uv=False)
    assert sv[-1] < 1e-12 * sv[0]  # the premise: numerically rank deficient (measured rank 4)

    exact = AdaptiveController(robot, Gains.paper(), a_zero, dls_damping=0.0, regressor=reg)
    with pytest.raises(SingularityError, match="dls_damping"):
        exact.initial_state(meas, ref)
    state = np.zeros(exact.state_size())
    with pytest.raises(SingularityError):
        exact.compute(meas, ref, state)

    damped = AdaptiveController(robot, Gains.paper(), a_zero, dls_damping=1e-6, regressor=reg)
    out = damped.compute(meas, ref, damped.initial_state(meas, ref))
    assert np.all(np.isfinite(out.tau)) and np.all(np.isfinite(out.state_derivative))


def test_singular_coupling_inertia_rank_5(
    scenario: Scenario, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ĥ_em of rank 5 (one singular value set to zero in a real Ĥ): ``SingularityError``."""
    robot = scenario.robot
    q, v = robot.to_inverted(*robot.random_state(rng, velocity_scale=0.3))
    reg = scenario.regressor
    true_inertia = reg.inertia

    def rank5(a: np.ndarray) -> np.ndarray:
        H = true_inertia(a).copy()
        U, S, Vt = np.linalg.svd(H[:6, 6:], full_matrices=False)
        S[-1] = 0.0
        H[:6, 6:] = (U * S) @ Vt
        H[6:, :6] = H[:6, 6:].T
        return H

    monkeypatch.setattr(reg, "inertia", rank5)
    meas = Measurement(0.0, q, v)
    ref = Reference(q[:7].copy(), np.zeros(6), np.zeros(6))
    controller = scenario.controller(adapt=True, dls_damping=0.0)
    with pytest.raises(SingularityError):
        controller.initial_state(meas, ref)
    state = np.concatenate([scenario.a_nominal, np.zeros(robot.n)])
    with pytest.raises(SingularityError):
        controller.compute(meas, ref, state)
    out = scenario.controller(adapt=True, dls_damping=1e-6).compute(meas, ref, state)
    assert np.all(np.isfinite(out.tau)) and np.all(np.isfinite(out.state_derivative))


# --------------------------------------------------------------------------- one instant


def _instant(scenario: Scenario, rng: np.random.Generator):
    """A well-conditioned random state, reference, estimate and controller (exact, λ = 0)."""
    robot = scenario.robot
    reg = scenario.regressor
    a_hat = scenario.a_nominal + rng.normal(size=20) * np.abs(scenario.a_true) * 0.3
    for _ in range(100):  # cond(Ĥ_em) <= 100, so that λ = 0 is well-posed (most draws)
        q, v = robot.to_inverted(*robot.random_state(rng, velocity_scale=0.5))
        reg.update(q, v)
        sv = np.linalg.svd(reg.inertia(a_hat)[:6, 6:], compute_uv=False)
        if sv[-1] > 1e-2 * sv[0]:
            break
    else:
        raise AssertionError("no well-conditioned Ĥ_em in 100 random states")
    gains = Gains(
        K_v=random_spd(rng, 6, 1.0, 20.0),
        Lambda=random_spd(rng, 6, 0.5, 5.0),
        Lambda_q=random_spd(rng, 7, 0.1, 2.0),
        Gamma_inv=Gains.paper().Gamma_inv,
    )
    dq = np.concatenate([rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.1])
    pose_d = pin.SE3ToXYZQUAT(pin.XYZQUATToSE3(q[:7]) * pin.exp6(dq))
    ref = Reference(pose_d, rng.normal(size=6) * 0.3, rng.normal(size=6) * 0.3)
    state = np.concatenate([a_hat, rng.normal(size=robot.n) * 0.3])
    controller = AdaptiveController(
        robot, gains, scenario.a_nominal, dls_damping=0.0, regressor=reg
    )
    return controller, Measurement(0.0, q, v), ref, state


def _eta(q: np.ndarray, v: np.ndarray, ref: Reference, K_v: np.ndarray):
    """(9)-(10) recomputed here, independently of the controller's code.

    Returns eta_L, etadot_L (LOCAL, DESIGN "Frames": eta_L = R^T eta_w, etadot_L = R^T etadot_w
    - omega_L x eta_L, blockwise), s_w (world frame) and the end-effector rotation R."""
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    v_w, w_w = R @ v[:3], R @ v[3:6]
    x_tilde = np.concatenate([ref.pose[:3] - q[:3], orientation_error(q[3:7], ref.pose[3:])])
    xdot_tilde = np.concatenate(
        [ref.twist[:3] - v_w, orientation_error_rate(q[3:7], ref.pose[3:], w_w, ref.twist[3:])]
    )
    eta_w = ref.twist + K_v @ x_tilde
    etadot_w = ref.accel + K_v @ xdot_tilde
    s_w = eta_w - np.concatenate([v_w, w_w])
    eta = np.concatenate([R.T @ eta_w[:3], R.T @ eta_w[3:]])
    etadot = np.concatenate(
        [
            R.T @ etadot_w[:3] - skew_mul(v[3:6], eta[:3]),
            R.T @ etadot_w[3:] - skew_mul(v[3:6], eta[3:]),
        ]
    )
    return eta, etadot, s_w, R


def _eta_along(
    controller: AdaptiveController, meas: Measurement, ref: Reference, state: np.ndarray, t: float
) -> np.ndarray:
    """The controller's eta at time t later: q moved with the constant twist v (pin.integrate),
    the reference pose and twist moved with its twist and acceleration to second order in t
    (an O(t^3) error costs O(h^2) in a central difference)."""
    q_t = pin.integrate(controller.robot.inverted_model, meas.q, t * meas.v)
    M_d = pin.XYZQUATToSE3(ref.pose)
    M_d = pin.SE3(
        pin.exp3(t * ref.twist[3:] + 0.5 * t * t * ref.accel[3:]) @ M_d.rotation,
        M_d.translation + t * ref.twist[:3] + 0.5 * t * t * ref.accel[:3],
    )
    ref_t = Reference(pin.SE3ToXYZQUAT(M_d), ref.twist + t * ref.accel, ref.accel)
    out = controller.compute(Measurement(meas.t + t, q_t, meas.v), ref_t, state)
    return out.reference_velocity[:6]


def test_eta_and_its_exact_derivative(scenario: Scenario, rng: np.random.Generator) -> None:
    """The controller's eta (the head of ``reference_velocity``) is (9) in the LOCAL frame, and
    the etadot recomputed by the formulas above is its time derivative along the motion
    (q moving with v, the reference with its twist and acceleration), by finite differences."""
    worst = 0.0
    for _ in range(3):
        controller, meas, ref, state = _instant(scenario, rng)
        q, v = meas.q, meas.v
        eta, etadot, _, _ = _eta(q, v, ref, controller.gains.K_v)
        out = controller.compute(meas, ref, state)
        # a handful of roundings of ~1-10 numbers
        np.testing.assert_allclose(out.reference_velocity[:6], eta, rtol=0, atol=1e-13)

        h = 1e-5  # [s]
        fd = (
            _eta_along(controller, meas, ref, state, h)
            - _eta_along(controller, meas, ref, state, -h)
        ) / (2 * h)
        # truncation h^2/6 |eta'''| with |eta'''| <~ K_v^3 |x_tilde| ~ 20^3 x 0.1: ~1e-8
        # absolute, ~1e-9 of |etadot| ~ 10; round-off eps |eta| / h ~ 1e-10 (measured 2e-10);
        # a missing omega x eta term, a wrong frame, or omega_d - omega for de_o shows at
        # O(|omega| |eta|) or O(|omega| |e_o|), 1e-2 or more
        scale = max(1.0, np.abs(fd).max())
        np.testing.assert_allclose(etadot, fd, rtol=0, atol=1e-8 * scale)
        worst = max(worst, np.abs(etadot - fd).max() / scale)
    print(f"worst relative |etadot - finite difference| = {worst:.2e}")


def test_outputs_satisfy_11a_12_13(scenario: Scenario, rng: np.random.Generator) -> None:
    """Exact reading, λ = 0, at one instant, with v_r = ``reference_velocity`` and
    a_r = [etadot; phiddot_r] (phiddot_r the tail of ``state_derivative``):

    * (11a) with phidot_r: Ĥ[:6] a_r + Ĉ[:6] v_r + R^T Λ R s = 0 (the estimated end-effector
      rows; Ĥ a_r + Ĉ v_r = W + Yfull a_hat, and Ĥ from ``inertia`` cross-checked);
    * (12): τ (inverted order) = Ĥ[6:] a_r + Ĉ[6:] v_r + Λ_q s_q;
    * (13): a_hat_dot = Γ⁻¹ (Yᵀ s + Zᵀ s_q);
    * (11b) at the start: Ĥ_e η + Ĥ_em φ̇_r(0) = 0;
    * adapt=False: a_hat_dot = 0 and the same torque and φ̈_r.
    """
    reg = scenario.regressor
    worst = 0.0
    for _ in range(5):
        controller, meas, ref, state = _instant(scenario, rng)
        q, v = meas.q, meas.v
        p, n = 20, scenario.robot.n
        a_hat, phidot_r = state[:p], state[p:]
        out = controller.compute(meas, ref, state)
        np.testing.assert_array_equal(out.a_hat, a_hat)
        eta, etadot, s_w, R = _eta(q, v, ref, controller.gains.K_v)
        v_r = out.reference_velocity
        np.testing.assert_array_equal(v_r[6:], phidot_r)
        a_r = np.concatenate([etadot, out.state_derivative[p:]])
        s = eta - v[:6]
        Lam = controller.gains.Lambda
        # the LOCAL form of the world-frame gain: R^T Λ R with R = diag(R, R) for a 6x6 Λ
        Rb = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
        RtLR = Rb.T @ Lam @ Rb
        np.testing.assert_allclose(RtLR @ s, Rb.T @ (Lam @ s_w), rtol=0, atol=1e-13)

        reg.update(q, v)
        W, Yfull = reg.regressor(v_r, a_r)
        b = W + Yfull @ a_hat  # Ĥ a_r + Ĉ v_r
        H_hat = reg.inertia(a_hat)
        W0, Y0 = reg.regressor(v_r, np.zeros_like(a_r))
        C_hat_v_r = W0 + Y0 @ a_hat
        scale = float(np.max(np.abs(H_hat) @ np.abs(a_r)) + np.max(np.abs(C_hat_v_r)))
        np.testing.assert_allclose(b, H_hat @ a_r + C_hat_v_r, rtol=0, atol=1e-12 * scale)

        # (11a): the solve with H_em H_em^T (cond(Ĥ_em) <= 100 here) loses ~cond^2 eps
        residual = b[:6] + RtLR @ s
        assert np.max(np.abs(residual)) < 1e-9 * scale
        worst = max(worst, np.max(np.abs(residual)) / scale)

        # (12), torques back in URDF order and sign; Λ_q (a full random SPD matrix here) is
        # in URDF joint order, so it acts on s_q in URDF order and sign
        s_q = phidot_r - v[6:]
        robot = scenario.robot
        expected_tau = robot.phi_from_inverted(b[6:]) + controller.gains.Lambda_q @ (
            robot.phi_from_inverted(s_q)
        )
        np.testing.assert_allclose(out.tau, expected_tau, rtol=0, atol=1e-12 * scale)

        # (13)
        a_hat_dot = controller.gains.Gamma_inv @ (Yfull[:6].T @ s + Yfull[6:].T @ s_q)
        np.testing.assert_allclose(
            out.state_derivative[:p],
            a_hat_dot,
            rtol=0,
            atol=1e-12 * max(1.0, np.abs(a_hat_dot).max()),
        )

        # (11b) at the start, for this measurement and reference
        x0 = controller.initial_state(meas, ref)
        np.testing.assert_array_equal(x0[:p], controller.a_hat0)
        reg.update(q, v)
        H0 = reg.inertia(controller.a_hat0)
        r0 = H0[:6, :6] @ eta + H0[:6, 6:] @ x0[p:]
        assert np.max(np.abs(r0)) < 1e-9 * np.max(np.abs(H0[:6, :6]) @ np.abs(eta))

        # adapt=False: frozen estimates, the same instant otherwise
        frozen = AdaptiveController(
            scenario.robot,
            controller.gains,
            controller.a_hat0,
            adapt=False,
            dls_damping=0.0,
            regressor=reg,
        )
        out_frozen = frozen.compute(meas, ref, state)
        np.testing.assert_array_equal(out_frozen.state_derivative[:p], 0.0)
        np.testing.assert_array_equal(out_frozen.state_derivative[p:], out.state_derivative[p:])
        np.testing.assert_array_equal(out_frozen.tau, out.tau)
        assert out_frozen.state_derivative.shape == (p + n,)
    print(f"worst relative residual of (11a): {worst:.2e}")


def test_scenario_controller_not_adapting(scenario: Scenario, rng: np.random.Generator) -> None:
    """``scenario.controller(adapt=False)``: the first 20 entries of the state derivative are
    zero at the start and at a random instant."""
    controller = scenario.controller(adapt=False)
    meas, ref = _start(scenario)
    out = controller.compute(meas, ref, controller.initial_state(meas, ref))
    np.testing.assert_array_equal(out.state_derivative[:20], 0.0)
    _, meas, ref, state = _instant(scenario, rng)
    out = controller.compute(meas, ref, state)
    np.testing.assert_array_equal(out.state_derivative[:20], 0.0)
    assert np.any(out.state_derivative[20:] != 0.0)


def test_lambda_q_acts_in_urdf_joint_order(scenario: Scenario, rng: np.random.Generator) -> None:
    """Raising Λ_q's entry of one joint (URDF order) changes that joint's torque, and only
    that one, by the raise times its reference error s_q (URDF order and sign)."""
    controller, meas, ref, state = _instant(scenario, rng)
    robot, g = scenario.robot, controller.gains
    base = Gains(g.K_v, g.Lambda, np.diag(np.linspace(0.1, 0.7, 7)), g.Gamma_inv)
    for joint in (0, 2, 6):  # URDF indices: shoulder roll, first roll, last wrist pitch
        raised = base.Lambda_q.copy()
        raised[joint, joint] += 5.0
        taus = []
        for L in (base.Lambda_q, raised):
            c = AdaptiveController(
                robot, Gains(g.K_v, g.Lambda, L, g.Gamma_inv), controller.a_hat0,
                dls_damping=0.0, regressor=scenario.regressor,
            )  # fmt: skip
            taus.append(c.compute(meas, ref, state).tau)
        s_q = robot.phi_from_inverted(state[20:] - meas.v[6:])  # phidot_r - phidot, URDF
        expected = np.zeros(7)
        expected[joint] = 5.0 * s_q[joint]
        np.testing.assert_allclose(taus[1] - taus[0], expected, rtol=0, atol=1e-12)
