"""The paper's quaternion orientation error (§III-A) and its exact time derivative.

Quaternions are (x, y, z, w); angular velocities are world-frame. Trajectories with
non-constant angular velocity are built in closed form, ``Q(t) = exp(w1 t) exp(w2 t) Q0``
(quaternion products), whose world angular velocity is ``w1 + R(w1 t) w2``: the exact
integral of the quaternion kinematics, so finite differences of it test the rates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics import orientation_error, orientation_error_rate, quaternion_rate

N_DRAWS = 50
EPS = np.finfo(float).eps


def qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions, written out here (not the package's)."""
    pv, pw, qv, qw = p[:3], p[3], q[:3], q[3]
    return np.concatenate([pw * qv + qw * pv + np.cross(pv, qv), [pw * qw - pv @ qv]])


def qexp(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``rotvec`` [rad] (w >= 0 for |rotvec| < pi)."""
    theta = np.linalg.norm(rotvec)
    if theta == 0.0:
        return np.array([0.0, 0.0, 0.0, 1.0])
    return np.concatenate([np.sin(theta / 2) * rotvec / theta, [np.cos(theta / 2)]])


def rotation(q: np.ndarray) -> np.ndarray:
    return pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


class Trajectory:
    """``Q(t) = exp(w1 t) exp(w2 t) Q0`` and its world angular velocity."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.w1, self.w2 = rng.normal(size=3), rng.normal(size=3)
        self.Q0 = random_quaternion(rng)

    def quat(self, t: float) -> np.ndarray:
        return qmul(qmul(qexp(self.w1 * t), qexp(self.w2 * t)), self.Q0)

    def omega(self, t: float) -> np.ndarray:
        return self.w1 + pin.exp3(self.w1 * t) @ self.w2


def error_along(actual: Trajectory, desired: Trajectory):
    """t -> e_o(Q(t), Q_d(t))."""
    return lambda t: orientation_error(actual.quat(t), desired.quat(t))


def central_difference(f, t: float, h: float) -> np.ndarray:
    """Five-point central difference: truncation h^4/30 |f^(5)|, round-off ~eps |f| / h."""
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


# --------------------------------------------------------------------------- the error


def test_zero_when_orientations_agree(rng: np.random.Generator) -> None:
    """e_o(Q, Q) = 0 exactly (identical products cancel), also for the opposite sign."""
    for _ in range(N_DRAWS):
        q = random_quaternion(rng)
        np.testing.assert_array_equal(orientation_error(q, q), 0.0)
        np.testing.assert_array_equal(orientation_error(q, -q), 0.0)


def test_error_is_the_vector_part_of_the_relative_rotation(rng: np.random.Generator) -> None:
    """With R_d = exp(δ) R (δ the world-frame rotation vector from actual to desired),
    e_o = sin(|δ|/2) δ/|δ| exactly, so e_o ≈ δ/2 for small rotations (error |δ|^3/48)."""
    for _ in range(N_DRAWS):
        q = random_quaternion(rng)
        delta = rng.uniform(0.0, 3.0) * rng.normal(size=3) / np.sqrt(3)
        q_d = qmul(qexp(delta), q)
        # the test's convention: q_d is R_d = exp(δ) R (world frame, left multiplication)
        np.testing.assert_allclose(rotation(q_d), pin.exp3(delta) @ rotation(q), rtol=0, atol=1e-14)
        theta = np.linalg.norm(delta)
        # a few roundings of unit-size numbers
        np.testing.assert_allclose(
            orientation_error(q, q_d), np.sin(theta / 2) * delta / theta, rtol=0, atol=1e-15
        )
        # both quaternions negated: the same rotations, the same error
        np.testing.assert_allclose(orientation_error(-q, -q_d), orientation_error(q, q_d), atol=0)
    for scale in (1e-2, 1e-4, 1e-6):
        q = random_quaternion(rng)
        delta = scale * rng.normal(size=3)
        e = orientation_error(q, qmul(qexp(delta), q))
        bound = np.linalg.norm(delta) ** 3 / 48 + 4 * EPS  # sin(x/2) = x/2 - x^3/48 + ...
        assert np.linalg.norm(e - delta / 2) <= bound, scale


# --------------------------------------------------------------------------- the rates


def test_quaternion_rate_matches_finite_differences(rng: np.random.Generator) -> None:
    h = 1e-3  # [s]
    worst = 0.0
    for _ in range(N_DRAWS // 5):
        traj = Trajectory(rng)
        for t in (0.0, 0.3, 1.7):
            q = traj.quat(t)
            dq = quaternion_rate(q, traj.omega(t))
            fd = central_difference(traj.quat, t, h)
            # truncation h^4/30 |Q^(5)| ~ 1e-12 (rates up to ~3 rad/s), round-off eps/h ~ 2e-13;
            # a wrong sign or frame of omega shows at O(1)
            np.testing.assert_allclose(dq, fd, rtol=0, atol=1e-10)
            worst = max(worst, np.abs(dq - fd).max())
            assert abs(q @ dq) < 4 * EPS * np.linalg.norm(dq)  # keeps |Q| = 1
    print(f"worst |dQ/dt - finite difference| = {worst:.2e}")


def test_orientation_error_rate_matches_finite_differences(rng: np.random.Generator) -> None:
    """d/dt e_o(Q(t), Q_d(t)) from the two angular velocities alone (no acceleration)."""
    h = 1e-3  # [s]
    worst = 0.0
    for _ in range(N_DRAWS // 5):
        actual, desired = Trajectory(rng), Trajectory(rng)
        for t in (0.0, 0.3, 1.7):
            rate = orientation_error_rate(
                actual.quat(t), desired.quat(t), actual.omega(t), desired.omega(t)
            )
            fd = central_difference(error_along(actual, desired), t, h)
            # as above (e_o is bilinear in the two quaternions): ~1e-12
            np.testing.assert_allclose(rate, fd, rtol=0, atol=1e-10)
            worst = max(worst, np.abs(rate - fd).max())
    print(f"worst |de_o/dt - finite difference| = {worst:.2e}")


def test_rate_is_zero_when_rotating_together(rng: np.random.Generator) -> None:
    """Same orientation and same angular velocity: the error stays zero."""
    for _ in range(N_DRAWS):
        q, w = random_quaternion(rng), rng.normal(size=3)
        assert orientation_error_rate(q, q, w, w) == pytest.approx(np.zeros(3), abs=1e-15)
