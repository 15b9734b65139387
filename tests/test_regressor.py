"""The regressor ``H a_r + C(q, v) v_r = W + Yfull a`` (Property 1) against Pinocchio.

Three independent references:

* ``crba`` + ``computeCoriolisMatrix`` of the model that carries ``a`` (:meth:`model_with`),
  for any ``v_r``, ``a_r`` (the mixed form the controller needs);
* ``computeJointTorqueRegressor`` at ``v_r = v``, ``a_r = a`` (Pinocchio's own regressor,
  same velocity twice) and ``rnea`` of the known links for ``W``;
* finite differences of ``H`` for Property 3 (``Hdot - 2C`` skew) of the Coriolis matrix used.

Every check runs on both robots of ``conftest.py`` at seeded random states (base-rooted
``random_state`` converted with ``to_inverted``) and random physical parameters. Scales, for
the tolerances: H up to ~1e3 (the whole robot about the end-effector), twists and rates ~1,
so torques are ~1e3; every tolerance is relative to the size of the terms summed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics import Regressor, is_physical, physical_to_dynamic
from ffadapt.robot import FreeFloatingRobot
from ffadapt.scenarios import planned_parameters

N_STATES = 20  # random states per robot and check
EPS = np.finfo(float).eps

#: Relative tolerance of the regressor identity. Both sides are O(nv) recursions over ~10
#: bodies of products of numbers up to ~1e3, so round-off is ~10 eps ~ 1e-15 of the terms'
#: size (measured <= 1e-14); a wrong sign, frame or missing term (J̇, the polarised quadratic
#: part) shows at 1e-3 or more. 1e-10 sits between the two with room for other BLAS/CPUs.
RTOL_IDENTITY = 1e-10


@pytest.fixture
def reg(robot: FreeFloatingRobot) -> Regressor:
    return Regressor(robot)


def inverted_states(robot: FreeFloatingRobot, rng: np.random.Generator, count: int = N_STATES):
    for _ in range(count):
        yield robot.to_inverted(*robot.random_state(rng))


def random_body(rng: np.random.Generator, mass: tuple[float, float]) -> np.ndarray:
    """A physical body's ten parameters: mass in ``mass`` [kg], CoM within 0.3 m, a rotated
    box's inertia (so that the triangle inequality holds)."""
    m = rng.uniform(*mass)
    x, y, z = rng.uniform(0.2, 1.5, 3)  # box edges [m]
    R = pin.exp3(rng.normal(size=3))
    Ic = R @ np.diag(m / 12 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])) @ R.T
    return physical_to_dynamic(m, rng.uniform(-0.3, 0.3, 3), Ic)


def random_parameters(rng: np.random.Generator) -> np.ndarray:
    """Physical base and target: masses around the paper's 168 kg and 140 kg."""
    a = np.concatenate([random_body(rng, (50.0, 300.0)), random_body(rng, (1.0, 300.0))])
    assert is_physical(a[:10]) and is_physical(a[10:])
    return a


def crba_coriolis(model: pin.Model, q: np.ndarray, v: np.ndarray):
    data = model.createData()
    return pin.crba(model, data, q).copy(), pin.computeCoriolisMatrix(model, data, q, v).copy()


def term_scale(H: np.ndarray, C: np.ndarray, a_r: np.ndarray, v_r: np.ndarray) -> float:
    """Size of the terms summed in H a_r + C v_r: the scale of its round-off."""
    return float(np.max(np.abs(H) @ np.abs(a_r) + np.abs(C) @ np.abs(v_r)))


# --------------------------------------------------------------------------- the identity


def test_identity_against_crba_and_coriolis(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """H(q) a_r + C(q, v) v_r = W + Yfull a for random states, references and parameters."""
    worst = 0.0
    for q, v in inverted_states(robot, rng):
        a = random_parameters(rng)
        v_r, a_r = rng.normal(size=reg.nv), rng.normal(size=reg.nv)
        H, C = crba_coriolis(reg.model_with(a), q, v)
        reg.update(q, v)
        W, Yfull = reg.regressor(v_r, a_r)
        assert W.shape == (reg.nv,) and Yfull.shape == (reg.nv, 20)
        scale = term_scale(H, C, a_r, v_r)
        err = np.max(np.abs(W + Yfull @ a - (H @ a_r + C @ v_r))) / scale
        assert err < RTOL_IDENTITY
        worst = max(worst, err)
        # the same Data gives the same answer when asked twice (no hidden state)
        W2, Y2 = reg.regressor(v_r, a_r)
        np.testing.assert_array_equal(W2, W)
        np.testing.assert_array_equal(Y2, Yfull)
    print(f"{robot.name}: worst relative error of the identity {worst:.2e}")


def test_identity_with_planned_parameters(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """The same with the §IV planned model (target parameters zero, the model built with the
    end-effector link alone in the root body)."""
    a = planned_parameters(reg.parameters_from_urdf())
    assert np.all(a[10:] == 0.0)
    model = reg.model_with(a)
    for q, v in inverted_states(robot, rng, 5):
        v_r, a_r = rng.normal(size=reg.nv), rng.normal(size=reg.nv)
        H, C = crba_coriolis(model, q, v)
        reg.update(q, v)
        W, Yfull = reg.regressor(v_r, a_r)
        err = np.max(np.abs(W + Yfull @ a - (H @ a_r + C @ v_r))) / term_scale(H, C, a_r, v_r)
        assert err < RTOL_IDENTITY


def test_urdf_parameters_rebuild_the_true_model(robot: FreeFloatingRobot, reg: Regressor) -> None:
    """``model_with(parameters_from_urdf())`` has the inverted model's body inertias."""
    a = reg.parameters_from_urdf()
    model = reg.model_with(a)
    assert model.njoints == robot.inverted_model.njoints
    for k in range(model.njoints):
        got = model.inertias[k].toDynamicParameters()
        want = robot.inverted_model.inertias[k].toDynamicParameters()
        # parameters up to ~1e3 merged in another order: a few eps of that
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
    # the uncertain links are massless in the known part, and only there
    known_mass = sum(i.mass for i in reg.known_model.inertias)
    assert known_mass + a[0] + a[10] == pytest.approx(robot.total_mass, rel=1e-14)


# --------------------------------------------------------------------------- H(a)


def test_inertia_matches_crba_and_is_linear(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """``inertia(a)`` = crba of ``model_with(a)``; it is linear in ``a`` (affine: H_known +
    linear) and right for any ``a`` (checked there against ``W + Yfull a`` at ``v_r = 0``,
    which is ``H(a) a_r`` without building a model): zero target mass, negative masses."""
    a_planned = planned_parameters(reg.parameters_from_urdf())
    for q, v in inverted_states(robot, rng, 10):
        reg.update(q, v)
        for a in (random_parameters(rng), a_planned):
            H = reg.inertia(a)
            H_crba, _ = crba_coriolis(reg.model_with(a), q, v)
            # entries ~1e3 summed over ~10 bodies in another order
            np.testing.assert_allclose(H, H_crba, rtol=0, atol=1e-13 * np.abs(H_crba).max())
            np.testing.assert_allclose(H, H.T, rtol=0, atol=1e-13 * np.abs(H).max())
        a1 = rng.normal(size=20) * 100.0  # not physical
        a2 = rng.normal(size=20) * 100.0
        alpha, beta = rng.normal(size=2)
        H0 = reg.inertia(np.zeros(20))
        np.testing.assert_array_equal(H0, reg.H_known)
        lhs = reg.inertia(alpha * a1 + beta * a2) - H0
        rhs = alpha * (reg.inertia(a1) - H0) + beta * (reg.inertia(a2) - H0)
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12 * np.abs(rhs).max())
        for a in (a1, a_planned):
            a_r = rng.normal(size=reg.nv)
            W, Yfull = reg.regressor(np.zeros(reg.nv), a_r)
            H = reg.inertia(a)
            np.testing.assert_allclose(
                W + Yfull @ a, H @ a_r, rtol=0, atol=1e-12 * np.max(np.abs(H) @ np.abs(a_r))
            )


def test_inertia_derivatives_are_the_columns_of_the_linear_map(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """``dH/da_i`` = ``inertia(e_i) - H_known`` (an independent product per column), and
    ``H_known + sum_i a_i dH/da_i = inertia(a)``; the leading rows alone are the same rows."""
    for q, v in inverted_states(robot, rng, 5):
        reg.update(q, v)
        D = reg.inertia_derivatives()
        assert D.shape == (20, reg.nv, reg.nv)
        cols = np.stack([reg.inertia(e) - reg.H_known for e in np.eye(20)])
        # entries ~1e3 with ~1e-16 relative round-off in both products
        np.testing.assert_allclose(D, cols, rtol=0, atol=1e-13 * np.abs(cols).max())
        a = random_parameters(rng)
        H = reg.inertia(a)
        np.testing.assert_allclose(
            reg.H_known + np.tensordot(a, D, axes=1), H, rtol=0, atol=1e-13 * np.abs(H).max()
        )
        np.testing.assert_allclose(
            reg.inertia_derivatives(6), D[:, :6], rtol=0, atol=1e-14 * np.abs(D).max()
        )


# --------------------------------------------------------------------------- Pinocchio's regressor


def test_columns_are_pinocchios_joint_torque_regressor(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """At ``v_r = v``, ``a_r = a``: body k's columns of ``computeJointTorqueRegressor`` (joint
    id k, columns 10(k-1):10k), mapped to the link frame by ``bodies[i].M``, are Yfull's; and
    W = rnea of the known links. At v = 0 the same holds for any v_r (C(q, 0) = 0): the
    regressor of H a_r alone."""
    model = robot.inverted_model  # the regressor of Pinocchio does not depend on inertias
    data = model.createData()
    known_data = reg.known_model.createData()
    assert [b.joint_id for b in reg.bodies] == [robot.tip_joint, 1]  # base at the tip, target root
    for q, v in inverted_states(robot, rng):
        acc = rng.normal(size=reg.nv)
        for vel, v_r in ((v, v), (np.zeros(reg.nv), rng.normal(size=reg.nv))):
            R_pin = pin.computeJointTorqueRegressor(model, data, q, vel, acc).copy()
            reg.update(q, vel)
            W, Yfull = reg.regressor(v_r, acc)
            for i, body in enumerate(reg.bodies):
                k = body.joint_id
                expected = R_pin[:, 10 * (k - 1) : 10 * k] @ body.M
                # products of ~1e1 entries of R_pin and M (|p| ~ 2 m): relative round-off
                np.testing.assert_allclose(
                    Yfull[:, 10 * i : 10 * i + 10],
                    expected,
                    rtol=0,
                    atol=1e-12 * max(1.0, np.abs(expected).max()),
                    err_msg=body.link,
                )
            rnea = pin.rnea(reg.known_model, known_data, q, vel, acc)
            np.testing.assert_allclose(W, rnea, rtol=0, atol=1e-12 * max(1.0, np.abs(rnea).max()))


# --------------------------------------------------------------------------- the Coriolis matrix


def test_coriolis_matrix_is_skew_compatible(
    robot: FreeFloatingRobot, reg: Regressor, rng: np.random.Generator
) -> None:
    """For the Coriolis matrix the identity uses: C(q, v) v = nonLinearEffects (no gravity),
    and Hdot - 2C is skew (Property 3), Hdot by central differences on the manifold.

    Done twice: for ``model_with(a)`` (crba, computeCoriolisMatrix) and for a non-physical
    estimate through the regressor alone (C column j = W + Yfull a at v_r = e_j, a_r = 0;
    H from ``inertia``), which is what the controller's proof needs of Ĥ, Ĉ.
    """
    h = 1e-6  # [s]
    worst = 0.0
    for q, v in inverted_states(robot, rng, 10):
        a = random_parameters(rng)
        model = reg.model_with(a)
        data = model.createData()
        H, C = crba_coriolis(model, q, v)
        nle = pin.nonLinearEffects(model, data, q, v)
        # two O(n) recursions of ~10 bodies (measured ~1e-15 relative)
        np.testing.assert_allclose(C @ v, nle, rtol=0, atol=1e-12 * term_scale(H, C, v, v))
        q_p, q_m = pin.integrate(model, q, h * v), pin.integrate(model, q, -h * v)
        H_dot = (crba_coriolis(model, q_p, v)[0] - crba_coriolis(model, q_m, v)[0]) / (2 * h)
        # the difference quotient loses ~eps max|H| / h ~ 2e-7 per entry (max|H| ~ 1e3) to
        # cancellation, a few times that over crba's sums; truncation h^2/6 |d3H/dt3| ~ 1e-9
        tol = 20 * EPS * np.abs(H).max() / h
        S = H_dot - 2 * C
        np.testing.assert_allclose(S + S.T, 0.0, rtol=0, atol=tol)
        worst = max(worst, np.abs(S + S.T).max() / np.abs(H_dot).max())

        # an estimate with a negative target mass, through the regressor only
        a_hat = a.copy()
        a_hat[10:] *= -0.5
        reg.update(q, v)
        H_hat = reg.inertia(a_hat)
        C_hat = np.zeros((reg.nv, reg.nv))
        for j, e in enumerate(np.eye(reg.nv)):
            W, Yfull = reg.regressor(e, np.zeros(reg.nv))
            C_hat[:, j] = W + Yfull @ a_hat
        reg.update(q_p, v)
        H_p = reg.inertia(a_hat)
        reg.update(q_m, v)
        H_m = reg.inertia(a_hat)
        S_hat = (H_p - H_m) / (2 * h) - 2 * C_hat
        tol_hat = 20 * EPS * np.abs(H_hat).max() / h
        np.testing.assert_allclose(S_hat + S_hat.T, 0.0, rtol=0, atol=tol_hat)
        # and C_hat v is the estimated model's nonlinear effects: W + Yfull a_hat at v_r = v
        reg.update(q, v)
        W, Yfull = reg.regressor(v, np.zeros(reg.nv))
        np.testing.assert_allclose(
            C_hat @ v, W + Yfull @ a_hat, rtol=0, atol=1e-12 * term_scale(H_hat, C_hat, v, v)
        )
    print(f"{robot.name}: worst |S + S^T| / max |Hdot| = {worst:.2e}")
