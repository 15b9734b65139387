"""Quaternion orientation error of the paper (§III-A) and its exact time derivative.

Quaternions are ``(x, y, z, w)`` as Pinocchio stores them; the paper writes ``Q = [xi, eps]``
with ``xi = w`` the scalar and ``eps = (x, y, z)`` the vector part. Angular velocities are in
the world frame, for which ``Qdot = 1/2 [0, omega] ⊗ Q``, i.e.::

    xidot = -1/2 omega . eps,    epsdot = 1/2 (xi omega + omega x eps)

The formulas are written on Python floats (:func:`error_and_rate`): on 3-vectors each numpy
call costs a microsecond or more (``np.cross`` tens), the whole error and rate here less.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Vec = Sequence[float]


def _cross(a: Vec, b: Vec) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _error(quat: Vec, quat_d: Vec) -> tuple[float, float, float]:
    # e_o = xi eps_d - xi_d eps - eps_d x eps
    x, y, z, xi = quat
    xd, yd, zd, xi_d = quat_d
    c = _cross((xd, yd, zd), (x, y, z))
    return (xi * xd - xi_d * x - c[0], xi * yd - xi_d * y - c[1], xi * zd - xi_d * z - c[2])


def _rate(quat: Vec, omega: Vec) -> tuple[float, float, float, float]:
    # epsdot = 1/2 (xi omega + omega x eps), xidot = -1/2 omega . eps
    x, y, z, xi = quat
    c = _cross(omega, (x, y, z))
    return (
        0.5 * (xi * omega[0] + c[0]),
        0.5 * (xi * omega[1] + c[1]),
        0.5 * (xi * omega[2] + c[2]),
        -0.5 * (omega[0] * x + omega[1] * y + omega[2] * z),
    )


def error_and_rate(
    quat: Vec, quat_d: Vec, omega: Vec, omega_d: Vec
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """:func:`orientation_error` and :func:`orientation_error_rate` on sequences of floats.

    Returned as tuples: the controller's hot path, the same formulas written out.
    """
    x, y, z, xi = quat
    xd, yd, zd, xi_d = quat_d
    wx, wy, wz = omega
    ux, uy, uz = omega_d
    # e_o = xi eps_d - xi_d eps - eps_d x eps
    e = (
        xi * xd - xi_d * x - (yd * z - zd * y),
        xi * yd - xi_d * y - (zd * x - xd * z),
        xi * zd - xi_d * z - (xd * y - yd * x),
    )
    # quaternion rates: epsdot = 1/2 (xi omega + omega x eps), xidot = -1/2 omega . eps
    dx, dy, dz = (
        0.5 * (xi * wx + (wy * z - wz * y)),
        0.5 * (xi * wy + (wz * x - wx * z)),
        0.5 * (xi * wz + (wx * y - wy * x)),
    )
    dxi = -0.5 * (wx * x + wy * y + wz * z)
    dxd, dyd, dzd = (
        0.5 * (xi_d * ux + (uy * zd - uz * yd)),
        0.5 * (xi_d * uy + (uz * xd - ux * zd)),
        0.5 * (xi_d * uz + (ux * yd - uy * xd)),
    )
    dxi_d = -0.5 * (ux * xd + uy * yd + uz * zd)
    # d/dt e_o = xidot eps_d + xi epsdot_d - xidot_d eps - xi_d epsdot
    #            - epsdot_d x eps - eps_d x epsdot
    de = (
        dxi * xd + xi * dxd - dxi_d * x - xi_d * dx - (dyd * z - dzd * y) - (yd * dz - zd * dy),
        dxi * yd + xi * dyd - dxi_d * y - xi_d * dy - (dzd * x - dxd * z) - (zd * dx - xd * dz),
        dxi * zd + xi * dzd - dxi_d * z - xi_d * dz - (dxd * y - dyd * x) - (xd * dy - yd * dx),
    )
    return e, de


def orientation_error(quat: np.ndarray, quat_d: np.ndarray) -> np.ndarray:
    """(3,) ``e_o = xi eps_d - xi_d eps - eps_d x eps`` (world frame).

    For actual and desired quaternions ``(x, y, z, w)``. Zero when the orientations agree; for
    small errors it is half the rotation vector taking the actual orientation to the desired
    one.
    """
    return np.array(_error(np.asarray(quat).tolist(), np.asarray(quat_d).tolist()))


def quaternion_rate(quat: np.ndarray, omega_world: np.ndarray) -> np.ndarray:
    """``d/dt (x, y, z, w)`` for a world-frame angular velocity."""
    return np.array(_rate(np.asarray(quat).tolist(), np.asarray(omega_world).tolist()))


def orientation_error_rate(
    quat: np.ndarray, quat_d: np.ndarray, omega: np.ndarray, omega_d: np.ndarray
) -> np.ndarray:
    """(3,) exact ``d/dt e_o`` from the measured and desired angular velocities (world frame).

    No acceleration enters, and ``eta`` of eq. (9) gets its exact derivative.
    """
    args = (np.asarray(x).tolist() for x in (quat, quat_d, omega, omega_d))
    return np.array(error_and_rate(*args)[1])
