"""The momentum rows (M1) and the world-to-root momentum map (M2) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import momentum_state

from ffadapt.dynamics.momentum import (
    MomentumRegressor,
    root_to_world_momentum_map,
    world_to_root_momentum_map,
)
from ffadapt.sim.recording import world_momentum


def _random_state(scenario, rng):
    qb, vb = scenario.robot.random_state(rng)
    return scenario.robot.to_inverted(qb, vb)


def test_rows_equal_the_first_six_rows_of_H_v(practical, rng):
    """W0 + A a = (H v)[:6] with the true parameters, H from crba of the plant model."""
    rows = MomentumRegressor(practical.regressor)
    model = practical.plant_model()
    data = model.createData()
    for _ in range(20):
        q, v = _random_state(practical, rng)
        W0, A = rows.rows(q, v)
        h = pin.crba(model, data, q)[:6] @ v
        # round-off of a 13x13 product with entries up to ~1e3 kg m^2: 1e-12 relative
        assert np.allclose(W0 + A @ practical.a_true, h, rtol=0, atol=1e-12 * np.abs(h).max())


def test_rows_are_linear_in_v_and_the_known_part_is_the_massless_model(practical, rng):
    """A(q, v) is linear in v; W0 is (H_known v)[:6]."""
    rows = MomentumRegressor(practical.regressor)
    q, v = _random_state(practical, rng)
    _, v2 = _random_state(practical, rng)
    W0a, Aa = rows.rows(q, v)
    _, Ab = rows.rows(q, v2)
    _, Ac = rows.rows(q, v + 2.0 * v2)
    assert np.allclose(Aa + 2.0 * Ab, Ac, atol=1e-11)  # round-off of the sums
    known = practical.regressor.known_model
    H_known = pin.crba(known, known.createData(), q)
    assert np.allclose(W0a, H_known[:6] @ v, atol=1e-11)


def test_world_to_root_map_against_centroidal_momentum(practical, rng):
    """X(q) h_world = (H v)[:6] with h_world from pin.computeCentroidalMomentum."""
    model = practical.plant_model()
    data = model.createData()
    for _ in range(20):
        q, v = _random_state(practical, rng)
        h_world = world_momentum(model, data, q, v)  # computeCentroidalMomentum + c x l
        h_root = pin.crba(model, data, q)[:6] @ v
        X = world_to_root_momentum_map(q[:7])
        # both sides are sums of ~1e3-sized terms: 1e-12 relative
        assert np.allclose(X @ h_world, h_root, atol=1e-12 * np.abs(h_root).max())


def test_world_to_root_map_is_pinocchios_dual_action(practical, rng):
    """X = the force action of the inverse root pose; X^-1 is the force action of the pose."""
    q, _ = _random_state(practical, rng)
    M = pin.XYZQUATToSE3(q[:7])
    f = rng.normal(size=6)
    X, X_inv = world_to_root_momentum_map(q[:7]), root_to_world_momentum_map(q[:7])
    assert np.allclose(X @ f, M.actInv(pin.Force(f)).vector, atol=1e-14)  # one 6x6 product
    assert np.allclose(X_inv @ X, np.eye(6), atol=1e-14)


def test_world_rows_are_constant_along_a_free_motion(practical, rng):
    """With no torque the world-frame rows with the true a stay at the initial momentum."""
    model = practical.plant_model()
    data = model.createData()
    q, v = _random_state(practical, rng)
    rows = MomentumRegressor(practical.regressor)
    W0, A = rows.rows(q, v, frame="world")
    h0 = W0 + A @ practical.a_true
    dt = 1e-3
    for _ in range(200):  # semi-implicit Euler of the free plant: momentum is kept to round-off
        v = v + dt * pin.aba(model, data, q, v, np.zeros(model.nv))
        q = pin.integrate(model, q, dt * v)
    W0, A = rows.rows(q, v, frame="world")
    h = W0 + A @ practical.a_true
    # Euler does not conserve momentum exactly: its drift over 0.2 s is O(dt) of |h|
    assert np.allclose(h, h0, atol=1e-2 * np.abs(h0).max())
    assert np.allclose(h, world_momentum(model, data, q, v), atol=1e-10 * np.abs(h).max())


def test_first_moment_rows_are_the_mass_times_the_centre_of_mass(practical, rng):
    """(M3): G0 + G a is the total mass times Pinocchio's centre of mass of the true model."""
    model = practical.plant_model()
    data = model.createData()
    rows = MomentumRegressor(practical.regressor)
    total = sum(inertia.mass for inertia in model.inertias)
    for _ in range(5):
        q, _ = _random_state(practical, rng)
        G0, G = rows.first_moment_rows(q)
        expected = total * pin.centerOfMass(model, data, q)
        # kg m of ~1e2: round-off of the sums
        assert np.allclose(G0 + G @ practical.a_true, expected, atol=1e-11 * np.abs(expected).max())
    # the inertia columns do not enter, the known part is the massless-uncertain model's
    assert np.all(G[:, 4:10] == 0.0) and np.all(G[:, 14:20] == 0.0)
    known = practical.regressor.known_model
    assert rows.known_mass == pytest.approx(sum(i.mass for i in known.inertias), rel=1e-15)


def test_first_moment_is_constant_along_a_free_motion(practical, rng):
    """With zero linear momentum the first moment stays put (it is the momentum's integral).

    Semi-implicit Euler keeps it only to O(dt): halving the step halves the drift, which
    shows that what is left is the integrator's, not the rows'.
    """
    model = practical.plant_model()
    data = model.createData()
    q0, v0 = momentum_state(practical, rng)
    rows = MomentumRegressor(practical.regressor)
    G0, G = rows.first_moment_rows(q0)
    g0 = G0 + G @ practical.a_true
    drift = []
    for steps in (200, 400):  # 0.2 s at 1 ms and at 0.5 ms
        q, v, dt = q0.copy(), v0.copy(), 0.2 / steps
        for _ in range(steps):
            v = v + dt * pin.aba(model, data, q, v, np.zeros(model.nv))
            q = pin.integrate(model, q, dt * v)
        G0, G = rows.first_moment_rows(q)
        drift.append(np.abs(G0 + G @ practical.a_true - g0).max())
    # measured: 5e-4 kg m of ~5 kg m at 1 ms
    assert drift[0] < 1e-3 * np.abs(g0).max()
    assert 1.6 < drift[0] / drift[1] < 2.4
