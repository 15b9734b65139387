"""The uncertain parameter vector ``a = [a_base, a_target]`` (10 + 10).

Each body's ten parameters are *linear* (barycentric) ones, in Pinocchio's
``Inertia.toDynamicParameters`` order::

    (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)

with ``c`` the centre of mass and ``I`` the rotational inertia about the origin of the body's
own URDF link frame (the geometric centre for the paper's base and target boxes). The
dynamics are linear in these (Property 1), not in the paper's physical form
``(m, r_g, I about the CoM)``, which is offered here for input, files and plots.

The paper lists its adaptation gain Γ⁻¹ in the order
``(m, r_gx, r_gy, r_gz, Ixx, Iyy, Izz, Ixy, Iyz, Izx)``; :data:`PAPER_TO_PINOCCHIO` maps that
order to ours and :func:`gamma_inv_from_paper` applies it (each diagonal entry then weighs the
corresponding linear parameter: the r_g gains act on m·r_g, the inertia gains on I about the
link origin).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import StateError

#: names of one body's ten parameters, Pinocchio order; units kg, kg m, kg m^2
BODY_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: the paper's order of one body's parameters (§IV)
PAPER_ORDER = ("m", "rgx", "rgy", "rgz", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Izx")
#: ``PAPER_TO_PINOCCHIO[k]`` = index in our order of the paper's k-th parameter
PAPER_TO_PINOCCHIO = (0, 1, 2, 3, 4, 6, 9, 5, 8, 7)
#: the bodies whose parameters are uncertain, in the order of ``a``
BODIES = ("base", "target")
#: the 20 names of ``a``: ``"base.m"``, ..., ``"target.Izz"``
PARAM_NAMES = tuple(f"{b}.{p}" for b in BODIES for p in BODY_PARAMETER_NAMES)


def _skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def _sym_from(pi: np.ndarray) -> np.ndarray:
    xx, xy, yy, xz, yz, zz = pi[4:10]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _sym_to(S: np.ndarray) -> np.ndarray:
    return np.array([S[0, 0], S[0, 1], S[1, 1], S[0, 2], S[1, 2], S[2, 2]])


def physical_to_dynamic(
    mass: float, com: np.ndarray | Sequence[float], inertia_com: np.ndarray | Sequence[float]
) -> np.ndarray:
    """(m [kg], CoM [m] (3,), inertia about the CoM [kg m^2] (3,3) or principal (3,)) -> (10,)."""
    c = np.asarray(com, dtype=float)
    Ic = np.asarray(inertia_com, dtype=float)
    if Ic.shape == (3,):
        Ic = np.diag(Ic)
    if c.shape != (3,) or Ic.shape != (3, 3):
        raise StateError("inertia", f"{c.shape=} {Ic.shape=}, expected (3,) and (3, 3)")
    Io = Ic - mass * _skew(c) @ _skew(c)
    return np.concatenate([[mass], mass * c, _sym_to(Io)])


def dynamic_to_physical(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(10,) linear parameters -> (m, CoM (3,), inertia about the CoM (3,3)).

    For a (near-)zero mass the centre of mass is undefined: returns NaN for it and the
    inertia about the frame origin.
    """
    pi = np.asarray(pi, dtype=float)
    m = float(pi[0])
    Io = _sym_from(pi)
    if abs(m) < 1e-12:
        return m, np.full(3, np.nan), Io
    c = pi[1:4] / m
    return m, c, Io + m * _skew(c) @ _skew(c)


def spatial_inertia_matrix(pi: np.ndarray) -> np.ndarray:
    """6x6 spatial inertia (linear first, as Pinocchio) of linear parameters ``pi``.

    Linear in ``pi`` and valid for any value (zero or negative mass included), unlike
    ``pin.Inertia.FromDynamicParameters`` which divides by the mass.
    """
    h_x = _skew(pi[1:4])
    out = np.zeros((6, 6))
    out[:3, :3] = pi[0] * np.eye(3)
    out[:3, 3:] = -h_x
    out[3:, :3] = h_x
    out[3:, 3:] = _sym_from(pi)
    return out


def transform_dynamic_parameters(pi: np.ndarray, X: pin.SE3) -> np.ndarray:
    """Parameters of a body given in frame L, expressed in frame F, with ``X`` the pose of L in F.

    ``h_F = R h + m p`` and ``I_F = R I_L R^T - [Rh]x[p]x - [p]x[Rh]x - m [p]x[p]x``:
    linear in ``pi`` (and equal to Pinocchio's ``X.act(inertia)`` for a physical inertia).
    """
    pi = np.asarray(pi, dtype=float)
    R, p = X.rotation, X.translation
    m = pi[0]
    Rh = R @ pi[1:4]
    P, RH = _skew(p), _skew(Rh)
    I_F = R @ _sym_from(pi) @ R.T - RH @ P - P @ RH - m * P @ P
    return np.concatenate([[m], Rh + m * p, _sym_to(I_F)])


def transform_matrix(X: pin.SE3) -> np.ndarray:
    """The 10x10 matrix ``M`` with ``transform_dynamic_parameters(pi, X) == M @ pi``."""
    return np.column_stack([transform_dynamic_parameters(e, X) for e in np.eye(10)])


def gamma_inv_from_paper(base: Sequence[float], target: Sequence[float]) -> np.ndarray:
    """The 20x20 diagonal Γ⁻¹ from the paper's two 10-entry lists (paper order).

    Args:
        base: (10,) the base's diagonal entries in :data:`PAPER_ORDER`.
        target: (10,) the target's diagonal entries in :data:`PAPER_ORDER`.
    """
    out = np.zeros(20)
    for b, entries in enumerate((base, target)):
        values = np.asarray(entries, dtype=float)
        if values.shape != (10,):
            raise StateError("gamma_inv", f"{values.shape=} but expected (10,)")
        for k, idx in enumerate(PAPER_TO_PINOCCHIO):
            out[10 * b + idx] = values[k]
    return np.diag(out)


def is_physical(pi: np.ndarray, tol: float = 0.0) -> bool:
    """Whether ``pi`` is a physically valid body.

    Valid: m > 0, and the inertia about the CoM positive definite (smallest eigenvalue above
    ``tol``) and satisfying the triangle inequality.
    """
    m, _, Ic = dynamic_to_physical(pi)
    if not m > 0:
        return False
    eig = np.linalg.eigvalsh(Ic)
    return bool(eig[0] > tol and eig[2] <= eig[0] + eig[1] + 1e-12 * eig[2])


def check_physical(a: np.ndarray, name: str) -> None:
    """Refuse parameters (10 per body, base then target) that are not rigid bodies.

    Each body needs a mass in ``(0, MAX_MASS]``, a centre of mass within ``MAX_LENGTH`` of
    its frame, and a rotational inertia about it with entries up to ``MAX_INERTIA``, positive
    definite and satisfying the triangle inequality (the bounds of
    :mod:`ffadapt.validation`: a space station's mass and size, well beyond any robot).

    Raises:
        ConfigError: naming ``name``, the body and what is wrong.
    """
    from ..exceptions import ConfigError
    from ..validation import MAX_INERTIA, MAX_LENGTH, MAX_MASS

    for b, body in enumerate(BODIES[: len(a) // 10]):
        m, c, Ic = dynamic_to_physical(a[10 * b : 10 * b + 10])
        what = f"{name}: the {body} is not a rigid body"
        if not (m > 0 and m <= MAX_MASS):
            raise ConfigError(f"{what}: mass {m:.6g} kg (expected > 0 and <= {MAX_MASS:g} kg)")
        if not np.all(np.abs(c) <= MAX_LENGTH):
            raise ConfigError(f"{what}: centre of mass {c.tolist()} is over {MAX_LENGTH:g} m away")
        if not np.all(np.abs(Ic) <= MAX_INERTIA):
            raise ConfigError(f"{what}: an inertia entry is above {MAX_INERTIA:g} kg m^2")
        eig = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
        if not (eig[0] > 1e-12 * max(eig[2], 1e-300) and eig[2] <= eig[0] + eig[1] + 1e-9 * eig[2]):
            raise ConfigError(
                f"{what}: principal moments {np.array2string(eig, precision=4)} kg m^2 are not "
                "positive or violate the triangle inequality"
            )


def link_parameters(urdf_link: object) -> np.ndarray:
    """The (10,) linear parameters of a yourdfpy link in its own frame (zeros if massless)."""
    inertial = getattr(urdf_link, "inertial", None)
    if inertial is None or not inertial.mass:
        return np.zeros(10)
    T = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin)
    R = T[:3, :3]
    Ic = R @ np.asarray(inertial.inertia, dtype=float) @ R.T
    return physical_to_dynamic(float(inertial.mass), T[:3, 3], Ic)


def describe(a: np.ndarray) -> dict[str, dict[str, object]]:
    """Physical form of ``a`` per body: ``{"base": {"mass", "com", "inertia"}, "target": ...}``."""
    a = np.asarray(a, dtype=float)
    out = {}
    for b, body in enumerate(BODIES):
        m, c, Ic = dynamic_to_physical(a[10 * b : 10 * b + 10])
        out[body] = {"mass": m, "com": c.tolist(), "inertia": Ic.tolist()}
    return out
