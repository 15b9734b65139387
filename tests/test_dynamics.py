"""The §II quantities of :func:`ffadapt.compute_dynamics` on the inverted chain (eqs. 1-7).

Every check runs on both robots of ``conftest.py``, on seeded random states drawn base-rooted
(:meth:`FreeFloatingRobot.random_state`) and converted with ``to_inverted``. Scales, for the
tolerances below: H has entries up to ~1e3 (kg m^2 of the whole robot about the
end-effector), the light wrist links make cond(H) ~1e5, twists and rates are ~1.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics import compute_dynamics, kinetic_energy, spatial_momentum_world
from ffadapt.robot import FreeFloatingRobot

N_STATES = 20  # random states per robot and check
EPS = np.finfo(float).eps


def inverted_states(robot: FreeFloatingRobot, rng: np.random.Generator, count: int = N_STATES):
    """``count`` random inverted-chain states (q, v)."""
    for _ in range(count):
        yield robot.to_inverted(*robot.random_state(rng))


def zero_momentum_velocity(robot: FreeFloatingRobot, q: np.ndarray, dphi: np.ndarray):
    """Inverted-chain velocity with joint rates ``dphi`` (inverted order) and L_e = 0 (eq. 5)."""
    J_star_e = compute_dynamics(robot, q, np.zeros(6 + robot.n)).J_star_e
    return np.concatenate([J_star_e @ dphi, dphi])


def inertia_by_rnea(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """H column by column as rnea(q, 0, e_i): both triangles, independent of crba.

    Valid because the models have no gravity (tested in test_model.py).
    """
    zero = np.zeros(model.nv)
    return np.column_stack([pin.rnea(model, data, q, zero, e).copy() for e in np.eye(model.nv)])


# --------------------------------------------------------------------------- Property 2


def test_inertia_symmetric_positive_definite(
    robot: FreeFloatingRobot, rng: np.random.Generator
) -> None:
    """H, H_e, H_m and H* are symmetric positive definite (Property 2, eq. 6)."""
    data = robot.inverted_model.createData()
    smallest = np.inf
    for q, v in inverted_states(robot, rng):
        dyn = compute_dynamics(robot, q, v)
        H_rnea = inertia_by_rnea(robot.inverted_model, data, q)
        scale = np.max(np.abs(dyn.H))
        # two recursions of ~10 bodies: relative round-off (measured 1e-15 of max |H|)
        np.testing.assert_allclose(H_rnea, H_rnea.T, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(dyn.H, H_rnea, rtol=0, atol=1e-13 * scale)
        for name in ("H", "H_e", "H_m", "H_star"):
            M = getattr(dyn, name)
            np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13 * scale, err_msg=name)
            eig = np.linalg.eigvalsh(M)
            # strictly positive, well above eigvalsh's round-off eps max|H| (the light wrist
            # makes the smallest ~3e-6 max|H|: cond(H) up to 3e5)
            assert eig[0] > 1e3 * EPS * scale, (name, eig[0])
            smallest = min(smallest, eig[0] / eig[-1])
        # v^T H v / 2 is the kinetic energy
        ke = kinetic_energy(robot.inverted_model, data, q, v)
        # round-off of a quadratic form (measured 2e-15)
        assert 0.5 * v @ dyn.H @ v == pytest.approx(ke, rel=1e-12)
    print(f"{robot.name}: smallest 1/cond of H, H_e, H_m, H*: {smallest:.3g}")


# --------------------------------------------------------------------------- Property 3


def test_coriolis_is_nonlinear_effects(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """C v = nonLinearEffects(q, v) = rnea(q, v, 0): no gravity, C is a Coriolis matrix."""
    model = robot.inverted_model
    data = model.createData()
    for q, v in inverted_states(robot, rng):
        dyn = compute_dynamics(robot, q, v)
        nle = pin.nonLinearEffects(model, data, q, v).copy()
        scale = max(1.0, np.max(np.abs(nle)))
        # relative round-off of two O(n) recursions of ~10 bodies (measured 2e-15)
        np.testing.assert_allclose(dyn.C @ v, nle, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(
            pin.rnea(model, data, q, v, np.zeros(model.nv)), nle, rtol=0, atol=1e-12 * scale
        )
        # at rest there is nothing left: no gravity in orbit
        np.testing.assert_array_equal(pin.nonLinearEffects(model, data, q, np.zeros(model.nv)), 0.0)


def test_property_3_skew(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """Hdot - 2C is skew (Property 3), Hdot by central differences along v on the manifold."""
    h = 1e-6  # [s]
    model = robot.inverted_model
    worst = 0.0
    for q, v in inverted_states(robot, rng):
        dyn = compute_dynamics(robot, q, v)
        H_plus = compute_dynamics(robot, pin.integrate(model, q, h * v), v).H
        H_minus = compute_dynamics(robot, pin.integrate(model, q, -h * v), v).H
        H_dot = (H_plus - H_minus) / (2 * h)
        S = H_dot - 2 * dyn.C
        # the difference quotient loses ~eps max|H| / h = 2e-7 (max|H| ~ 850) per entry to
        # cancellation, a few times that over crba's sums; truncation h^2/6 |d3H/dt3| ~ 1e-9
        # is smaller. Measured |S + S^T| <= 4.9e-7 (1.8e-9 of max |Hdot|).
        tol = 20 * EPS * np.max(np.abs(dyn.H)) / h
        np.testing.assert_allclose(S + S.T, 0.0, rtol=0, atol=tol)
        for block in (np.s_[:6, :6], np.s_[6:, 6:]):  # S_e and S_m of Property 3
            np.testing.assert_allclose(S[block] + S[block].T, 0.0, rtol=0, atol=tol)
        # nu^T S nu = 0 for any nu
        nu = rng.normal(size=model.nv)
        assert abs(nu @ S @ nu) < tol * np.sum(np.abs(nu)) ** 2
        worst = max(worst, np.max(np.abs(S + S.T)) / np.max(np.abs(H_dot)))
    print(f"{robot.name}: worst |S + S^T| / max |Hdot| = {worst:.2e}")


# --------------------------------------------------------------------------- eqs. 4, 5


def test_eq5_zero_momentum(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """xdot_e = J*_e phidot makes the total momentum zero, in both models (eqs. 4, 5)."""
    mb = robot.base_model
    db = mb.createData()
    for q, _ in inverted_states(robot, rng):
        v = zero_momentum_velocity(robot, q, rng.normal(size=robot.n))
        dyn = compute_dynamics(robot, q, v)
        # L_e = H_e J*_e phidot + H_em phidot cancels terms of ~|H_em| |phidot| ~ 1e2:
        # round-off of a 6x6 solve with cond(H_e) <= 25, measured 3e-16 of that scale
        scale = np.max(np.abs(dyn.H_em)) * np.linalg.norm(v)
        np.testing.assert_allclose(dyn.L_e, 0.0, rtol=0, atol=1e-12 * scale)
        q_b, v_b = robot.to_base(q, v)
        np.testing.assert_allclose(
            spatial_momentum_world(mb, db, q_b, v_b), 0.0, rtol=0, atol=1e-12 * scale
        )


def test_eq5_general(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """xdot_e = J*_e phidot + H_e^-1 L_e for any state; L_e is the world momentum seen from
    the end-effector (eq. 4)."""
    model = robot.inverted_model
    data = model.createData()
    for q, v in inverted_states(robot, rng):
        dyn = compute_dynamics(robot, q, v)
        xdot_e = dyn.J_star_e @ v[6:] + np.linalg.solve(dyn.H_e, dyn.L_e)
        # a 6x6 solve with cond(H_e) <= 25 on twists ~1: round-off, measured 5e-15
        np.testing.assert_allclose(xdot_e, v[:6], rtol=0, atol=1e-12)
        h_world = spatial_momentum_world(model, data, q, v)
        oMe = pin.XYZQUATToSE3(q[:7])
        L_e = oMe.actInv(pin.Force(h_world[:3], h_world[3:])).vector
        scale = np.linalg.norm(h_world)
        # round-off of ~10 body momenta moved to the world (measured 1e-15 of |h|)
        np.testing.assert_allclose(dyn.L_e, L_e, rtol=0, atol=1e-12 * scale)


# --------------------------------------------------------------------------- eq. 6, 7


def test_eq6_reduced_dynamics(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """H* phidd + c* = tau with phidd from aba on the whole inverted model (no external force).

    Also the upper rows of eq. 1 with F_e = F_b = 0:
    H_e xdd_e + H_em phidd + c_e xdot_e + c_em phidot = 0.
    """
    model = robot.inverted_model
    data = model.createData()
    for q, v in inverted_states(robot, rng):
        tau = rng.normal(scale=10.0, size=robot.n)  # inverted chain's order and sign [N m]
        a = pin.aba(model, data, q, v, np.concatenate([np.zeros(6), tau])).copy()
        dyn = compute_dynamics(robot, q, v)
        lhs = dyn.H_star @ a[6:] + dyn.c_star
        # terms of up to ~900 N m cancel to tau ~ 10: relative round-off of the Schur
        # complement and of aba with cond(H) up to 3e5, measured 3e-13 of the largest term
        scale = max(np.max(np.abs(dyn.H_star @ a[6:])), np.max(np.abs(dyn.c_star)), 1.0)
        np.testing.assert_allclose(lhs, tau, rtol=0, atol=1e-11 * scale)
        upper = dyn.H_e @ a[:6] + dyn.H_em @ a[6:] + dyn.c_e @ v[:6] + dyn.c_em @ v[6:]
        scale = max(np.max(np.abs(dyn.H[:6] @ a)), 1.0)  # same reason, measured 6e-14
        np.testing.assert_allclose(upper, 0.0, rtol=0, atol=1e-11 * scale)
        # the lower rows too: H_em^T xdd_e + H_m phidd + c_me xdot_e + c_m phidot = tau
        lower = dyn.H_em.T @ a[:6] + dyn.H_m @ a[6:] + dyn.c_me @ v[:6] + dyn.c_m @ v[6:]
        scale = max(np.max(np.abs(dyn.H[6:] @ a)), 1.0)  # same reason, measured 8e-14
        np.testing.assert_allclose(lower, tau, rtol=0, atol=1e-11 * scale)


# --------------------------------------------------------------------------- J_b, J*_b


def test_base_jacobians(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """J_b v is the base twist (LOCAL, base link frame); J*_b phidot when L_e = 0."""
    for q, v in inverted_states(robot, rng):
        dyn = compute_dynamics(robot, q, v)
        _, v_b = robot.to_base(q, v)
        # a 6 x (6+n) product on twists ~1 with lever arms ~2 m: round-off, measured 4e-15
        np.testing.assert_allclose(dyn.J_b @ v, v_b[:6], rtol=0, atol=1e-12)
        v0 = zero_momentum_velocity(robot, q, v[6:])
        _, v_b0 = robot.to_base(q, v0)
        dyn0 = compute_dynamics(robot, q, v0)
        # through the 6x6 solve of J*_b (cond(H_e) <= 25): measured 2e-15
        np.testing.assert_allclose(dyn0.J_star_b @ v0[6:], v_b0[:6], rtol=0, atol=1e-12)
        np.testing.assert_allclose(dyn0.J_star_b, dyn.J_star_b, rtol=0, atol=0)  # J* of q only


# --------------------------------------------------------------------------- free motion


def test_free_motion_conserves_momentum_and_energy(
    robot: FreeFloatingRobot, rng: np.random.Generator, rk4_step
) -> None:
    """Zero torque for 1 s from a state with nonzero momentum: momentum and energy conserved.

    Integrated with RK4 on the manifold in both models; the two end states agree.
    """
    dt, steps = 1e-3, 1000  # [s], 1 s
    # rates ~0.1 rad/s and m/s, as a space robot moves. Faster starts can whip the paper's
    # light wrist (I = 0.0056 kg m^2) up: from 0.3x this seed's state reached 33 rad/s, and
    # RK4 at 1 ms then drifted by 5e-8 — the integrator's limit, not the model's.
    q_b, v_b = robot.random_state(rng, velocity_scale=0.1)
    q_i, v_i = robot.to_inverted(q_b, v_b)
    end = {}
    for key, model, q, v in (
        ("base", robot.base_model, q_b, v_b),
        ("inverted", robot.inverted_model, q_i, v_i),
    ):
        data = model.createData()
        tau = np.zeros(model.nv)
        h0 = spatial_momentum_world(model, data, q, v)
        e0 = kinetic_energy(model, data, q, v)
        peak = 0.0
        for _ in range(steps):
            q, v = rk4_step(model, data, q, v, tau, dt)
            peak = max(peak, np.max(np.abs(v[6:])))
        h1 = spatial_momentum_world(model, data, q, v)
        e1 = kinetic_energy(model, data, q, v)
        drift_lin = np.linalg.norm(h1[:3] - h0[:3]) / np.linalg.norm(h0[:3])
        drift_ang = np.linalg.norm(h1[3:] - h0[3:]) / np.linalg.norm(h0[3:])
        drift_e = abs(e1 - e0) / e0
        print(
            f"{robot.name} {key}: relative drift linear {drift_lin:.2e}, "
            f"angular {drift_ang:.2e}, energy {drift_e:.2e}; peak joint rate {peak:.2f}"
        )
        # the bound asked of the integrator; RK4's dt^4 truncation and 1000 steps of
        # round-off: measured at most 7e-14 (momenta) and 3e-14 (energy)
        assert drift_lin < 1e-9
        assert drift_ang < 1e-9
        assert drift_e < 1e-9
        end[key] = (q, v)
    q_b2, v_b2 = robot.to_base(*end["inverted"])
    q_b1, v_b1 = end["base"]
    pose = np.linalg.norm(pin.log6(pin.XYZQUATToSE3(q_b1[:7]).actInv(pin.XYZQUATToSE3(q_b2[:7]))))
    print(
        f"{robot.name}: base vs inverted after 1 s: pose {pose:.2e}, "
        f"velocity {np.max(np.abs(v_b2 - v_b1)):.2e}"
    )
    # two integrations with different truncation errors (dt^4 each) and round-off over
    # 1000 steps: measured 4e-14 (pose) and 7e-14 (velocity)
    assert pose < 1e-11
    np.testing.assert_allclose(q_b2[7:], q_b1[7:], rtol=0, atol=1e-11)
    np.testing.assert_allclose(v_b2, v_b1, rtol=0, atol=1e-11)
