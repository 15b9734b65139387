"""Quaternion orientation error of the paper (§III-A) and its exact time derivative.

Quaternions are ``(x, y, z, w)`` as Pinocchio stores them; the paper writes ``Q = [xi, eps]``
with ``xi = w`` the scalar and ``eps = (x, y, z)`` the vector part. Angular velocities are in
the world frame, for which ``Qdot = 1/2 [0, omega] ⊗ Q``, i.e.::

    xidot = -1/2 omega . eps,    epsdot = 1/2 (xi omega + omega x eps)
"""

from __future__ import annotations

import numpy as np


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs tens of microseconds on 3-vectors; this is the same formula
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def orientation_error(quat: np.ndarray, quat_d: np.ndarray) -> np.ndarray:
    """``e_o = xi eps_d - xi_d eps - eps_d x eps`` (world frame) for actual and desired
    quaternions ``(x, y, z, w)``. Zero when the orientations agree; for small errors it is
    half the rotation vector taking the actual orientation to the desired one."""
    eps, xi = quat[:3], quat[3]
    eps_d, xi_d = quat_d[:3], quat_d[3]
    return xi * eps_d - xi_d * eps - _cross(eps_d, eps)


def quaternion_rate(quat: np.ndarray, omega_world: np.ndarray) -> np.ndarray:
    """``d/dt (x, y, z, w)`` for a world-frame angular velocity."""
    eps, xi = quat[:3], quat[3]
    deps = 0.5 * (xi * omega_world + _cross(omega_world, eps))
    dxi = -0.5 * float(omega_world @ eps)
    return np.array([deps[0], deps[1], deps[2], dxi])


def orientation_error_rate(
    quat: np.ndarray, quat_d: np.ndarray, omega: np.ndarray, omega_d: np.ndarray
) -> np.ndarray:
    """Exact ``d/dt e_o`` from the measured and desired angular velocities (world frame):
    no acceleration enters, and ``eta`` of eq. (9) gets its exact derivative."""
    dq = quaternion_rate(quat, omega)
    dq_d = quaternion_rate(quat_d, omega_d)
    eps, xi, deps, dxi = quat[:3], quat[3], dq[:3], dq[3]
    eps_d, xi_d, deps_d, dxi_d = quat_d[:3], quat_d[3], dq_d[:3], dq_d[3]
    return (
        dxi * eps_d + xi * deps_d - dxi_d * eps - xi_d * deps
        - _cross(deps_d, eps) - _cross(eps_d, deps)
    )
