"""The momentum rows (M1) and the world-to-root momentum map (M2) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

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
