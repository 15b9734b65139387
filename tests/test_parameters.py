"""Linear (barycentric) body parameters, their frame changes and the paper's Γ⁻¹ order.

Pinocchio is the reference throughout: ``pin.Inertia`` gives the parameter order
(``toDynamicParameters``), the 6x6 matrix and the frame change (``SE3.act``); our functions must
agree with it on physical bodies and stay linear (and defined) on any parameter vector, which
the adaptation law produces (negative or zero masses included).

Scales, for the tolerances below: masses up to 300 kg, centres of mass within 0.5 m, link
frames within 2 m, so parameters are up to ~1e3 (kg m^2) and round-off ~1e3 eps ~ 1e-13.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.control import Gains
from ffadapt.control.gains import PAPER_GAMMA_INV_BASE, PAPER_GAMMA_INV_TARGET
from ffadapt.dynamics import (
    BODY_PARAMETER_NAMES,
    PARAM_NAMES,
    dynamic_to_physical,
    gamma_inv_from_paper,
    is_physical,
    physical_to_dynamic,
)
from ffadapt.dynamics.parameters import (
    PAPER_ORDER,
    PAPER_TO_PINOCCHIO,
    describe,
    spatial_inertia_matrix,
    transform_dynamic_parameters,
    transform_matrix,
)
from ffadapt.exceptions import StateError
from ffadapt.scenarios import planned_parameters

N_DRAWS = 50  # random bodies / frames per check
EPS = np.finfo(float).eps

#: the paper's name of each parameter -> ours, written out independently of PAPER_TO_PINOCCHIO
PAPER_NAME_TO_OURS = {
    "m": "m",
    "rgx": "mcx",
    "rgy": "mcy",
    "rgz": "mcz",
    "Ixx": "Ixx",
    "Iyy": "Iyy",
    "Izz": "Izz",
    "Ixy": "Ixy",
    "Iyz": "Iyz",
    "Izx": "Ixz",
}


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return pin.exp3(rng.uniform(-np.pi, np.pi) * _unit(rng.normal(size=3)))


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def random_se3(rng: np.random.Generator) -> pin.SE3:
    return pin.SE3(random_rotation(rng), rng.uniform(-2.0, 2.0, 3))


def random_body(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    """A physical body (m [kg], CoM [m], inertia about the CoM [kg m^2], rotated box)."""
    m = rng.uniform(0.5, 300.0)
    x, y, z = rng.uniform(0.05, 1.5, 3)  # box edges [m]: the triangle inequality holds
    principal = m / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    R = random_rotation(rng)
    return m, rng.uniform(-0.5, 0.5, 3), R @ np.diag(principal) @ R.T


def random_parameters(rng: np.random.Generator) -> np.ndarray:
    """Any ten numbers, of the size of real ones: not a physical body in general."""
    return rng.normal(size=10) * np.array([100, 10, 10, 10, 20, 5, 20, 5, 5, 20])


# --------------------------------------------------------------------------- physical <-> dynamic


def test_round_trip(rng: np.random.Generator) -> None:
    """physical -> dynamic -> physical gives the body back."""
    for _ in range(N_DRAWS):
        m, c, Ic = random_body(rng)
        m2, c2, Ic2 = dynamic_to_physical(physical_to_dynamic(m, c, Ic))
        assert m2 == m
        # c = (m c) / m: one rounding each way
        np.testing.assert_allclose(c2, c, rtol=0, atol=4 * EPS)
        # I_c = I_o + m [c]x^2 after I_o = I_c - m [c]x^2: cancellation of m |c|^2 <= 75 kg m^2
        np.testing.assert_allclose(Ic2, Ic, rtol=0, atol=1e-13 * max(1.0, m))


def test_agrees_with_pinocchio_order(rng: np.random.Generator) -> None:
    """Same numbers as ``pin.Inertia(m, c, I_c).toDynamicParameters()``, and each name of
    BODY_PARAMETER_NAMES is the entry it says (m, m c, inertia about the frame origin)."""
    for _ in range(N_DRAWS):
        m, c, Ic = random_body(rng)
        pi = physical_to_dynamic(m, c, Ic)
        pi_pin = pin.Inertia(m, c, Ic).toDynamicParameters()
        # the shift m [c]x^2 rounded in a different order: eps of the ~1e2 entries
        np.testing.assert_allclose(pi, pi_pin, rtol=0, atol=1e-13 * max(1.0, m))
        I_o = pin.Inertia(m, c, Ic).matrix()[3:, 3:]  # rotational inertia about the origin
        expected = {
            "m": m,
            "mcx": m * c[0],
            "mcy": m * c[1],
            "mcz": m * c[2],
            "Ixx": I_o[0, 0],
            "Ixy": I_o[0, 1],
            "Iyy": I_o[1, 1],
            "Ixz": I_o[0, 2],
            "Iyz": I_o[1, 2],
            "Izz": I_o[2, 2],
        }
        for k, name in enumerate(BODY_PARAMETER_NAMES):
            assert pi[k] == pytest.approx(expected[name], rel=1e-13, abs=1e-12), name


def test_principal_inertia_and_bad_shapes() -> None:
    """A (3,) inertia is principal; other shapes raise a StateError naming the inertia."""
    np.testing.assert_array_equal(
        physical_to_dynamic(2.0, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0]),
        physical_to_dynamic(2.0, [0.1, 0.2, 0.3], np.diag([1.0, 2.0, 3.0])),
    )
    for com, inertia in (([0.0, 0.0], np.eye(3)), ([0, 0, 0], np.eye(2)), ([0, 0, 0], [1, 2])):
        with pytest.raises(StateError, match="inertia") as info:
            physical_to_dynamic(1.0, com, inertia)
        assert info.value.name == "inertia"


def test_zero_mass_has_no_centre_of_mass() -> None:
    """For m = 0 the CoM is undefined (NaN) and the inertia returned is about the origin."""
    pi = np.array([0.0, 0, 0, 0, 1.0, 0.1, 2.0, 0.2, 0.3, 3.0])
    m, c, I_o = dynamic_to_physical(pi)
    assert m == 0.0
    assert np.all(np.isnan(c))
    np.testing.assert_array_equal(I_o, [[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])


# --------------------------------------------------------------------------- spatial inertia


def test_spatial_inertia_matrix_is_pinocchios(rng: np.random.Generator) -> None:
    """Equal to ``pin.Inertia.FromDynamicParameters(pi).matrix()`` for physical ``pi``."""
    for _ in range(N_DRAWS):
        pi = physical_to_dynamic(*random_body(rng))
        # FromDynamicParameters divides by m and multiplies back: a few eps of ~1e2 entries
        np.testing.assert_allclose(
            spatial_inertia_matrix(pi),
            pin.Inertia.FromDynamicParameters(pi).matrix(),
            rtol=0,
            atol=1e-12 * max(1.0, pi[0]),
        )


def test_spatial_inertia_matrix_is_linear_for_any_parameters(rng: np.random.Generator) -> None:
    """Linear in ``pi`` and right for non-physical ``pi`` (zero or negative mass), checked
    against ``pin.bodyRegressor(v, a) @ pi = I a + v x* I v``, which never builds an Inertia."""
    np.testing.assert_array_equal(spatial_inertia_matrix(np.zeros(10)), np.zeros((6, 6)))
    for _ in range(N_DRAWS):
        p1, p2 = random_parameters(rng), random_parameters(rng)
        alpha, beta = rng.normal(size=2)
        # a handful of products of ~1e2 numbers
        np.testing.assert_allclose(
            spatial_inertia_matrix(alpha * p1 + beta * p2),
            alpha * spatial_inertia_matrix(p1) + beta * spatial_inertia_matrix(p2),
            rtol=0,
            atol=1e-12 * np.abs(p1).max() * (abs(alpha) + abs(beta)),
        )
        for pi in (p1, np.concatenate([[0.0], p1[1:]]), np.concatenate([[-abs(p1[0])], p1[1:]])):
            I6 = spatial_inertia_matrix(pi)
            np.testing.assert_array_equal(I6, I6.T)
            v, a = rng.normal(size=6), rng.normal(size=6)
            expected = pin.bodyRegressor(pin.Motion(v), pin.Motion(a)) @ pi
            f = pin.Motion(v).cross(pin.Force(I6 @ v)).vector  # v x* (I v)
            # ~10-term sums of ~1e2 products: round-off ~1e-13
            np.testing.assert_allclose(I6 @ a + f, expected, rtol=0, atol=1e-11 * np.abs(pi).max())


# --------------------------------------------------------------------------- frame changes


def test_transform_agrees_with_se3_act(rng: np.random.Generator) -> None:
    """``transform_dynamic_parameters(pi, X)`` = parameters of ``X.act(Inertia(pi))``."""
    for _ in range(N_DRAWS):
        pi = physical_to_dynamic(*random_body(rng))
        X = random_se3(rng)
        expected = X.act(pin.Inertia.FromDynamicParameters(pi)).toDynamicParameters()
        # entries up to m |p|^2 ~ 1e3 kg m^2 (|p| <= 3.5 m): relative round-off of those
        np.testing.assert_allclose(
            transform_dynamic_parameters(pi, X),
            expected,
            rtol=0,
            atol=1e-13 * np.abs(expected).max(),
        )


def test_transform_matrix_is_linear_and_composes(rng: np.random.Generator) -> None:
    """``transform_matrix(X) @ pi`` = the transform for any ``pi``; matrices compose like the
    frames (``M(X1 X2) = M(X1) M(X2)``) and ``M(X^-1) = M(X)^-1``."""
    for _ in range(N_DRAWS // 5):
        X1, X2 = random_se3(rng), random_se3(rng)
        M1 = transform_matrix(X1)
        # entries of M up to |p|^2 ~ 12, products of ~1e2 parameters: round-off ~1e-12
        tol = 1e-12 * max(1.0, np.abs(M1).max())
        for _ in range(5):
            pi = random_parameters(rng)
            np.testing.assert_allclose(
                M1 @ pi, transform_dynamic_parameters(pi, X1), rtol=0, atol=tol * 1e2
            )
        assert M1[0, 0] == 1.0 and np.all(M1[0, 1:] == 0.0)  # mass is frame-independent
        M12 = transform_matrix(X1 * X2)
        np.testing.assert_allclose(
            M12, M1 @ transform_matrix(X2), rtol=0, atol=1e-12 * np.abs(M12).max()
        )
        np.testing.assert_allclose(
            transform_matrix(X1.inverse()) @ M1, np.eye(10), rtol=0, atol=1e-12 * np.abs(M1).max()
        )


# --------------------------------------------------------------------------- physical validity


def test_is_physical(rng: np.random.Generator) -> None:
    for _ in range(N_DRAWS):
        assert is_physical(physical_to_dynamic(*random_body(rng)))
    valid = physical_to_dynamic(2.0, [0.1, 0.0, -0.1], [0.3, 0.4, 0.5])
    assert is_physical(valid)
    # a thin disc sits exactly on the triangle inequality (I_zz = I_xx + I_yy) and is physical
    assert is_physical(physical_to_dynamic(1.0, np.zeros(3), [1.0, 1.0, 2.0]))
    bad = {
        "zero mass": np.concatenate([[0.0], valid[1:]]),
        "negative mass": physical_to_dynamic(-2.0, [0.1, 0.0, -0.1], [0.3, 0.4, 0.5]),
        "negative inertia": physical_to_dynamic(2.0, np.zeros(3), [0.3, -0.4, 0.5]),
        "zero inertia": physical_to_dynamic(2.0, np.zeros(3), np.zeros(3)),
        "triangle inequality": physical_to_dynamic(2.0, np.zeros(3), [1.0, 1.0, 3.0]),
        # fine about the frame origin, but the CoM 1 m away makes I_c = I_o + m [c]x^2 < 0
        "centre of mass too far": np.concatenate([[2.0, 2.0, 0.0, 0.0], valid[4:]]),
        "non-finite": np.concatenate([[np.nan], valid[1:]]),
    }
    for why, pi in bad.items():
        assert not is_physical(pi), why
    # tol: the smallest principal inertia must exceed it
    assert not is_physical(valid, tol=0.31)


# --------------------------------------------------------------------------- names and Γ⁻¹


def test_param_names() -> None:
    assert len(PARAM_NAMES) == 20 and len(set(PARAM_NAMES)) == 20
    assert PARAM_NAMES[:10] == tuple(f"base.{p}" for p in BODY_PARAMETER_NAMES)
    assert PARAM_NAMES[10:] == tuple(f"target.{p}" for p in BODY_PARAMETER_NAMES)
    assert (PARAM_NAMES[0], PARAM_NAMES[19]) == ("base.m", "target.Izz")
    for k, idx in enumerate(PAPER_TO_PINOCCHIO):
        assert BODY_PARAMETER_NAMES[idx] == PAPER_NAME_TO_OURS[PAPER_ORDER[k]]


def test_gamma_inv_puts_paper_entries_at_their_names() -> None:
    """Distinct values in the paper's order land at the names they belong to."""
    base = np.arange(1.0, 11.0)
    target = np.arange(11.0, 21.0)
    G = gamma_inv_from_paper(base, target)
    assert G.shape == (20, 20)
    np.testing.assert_array_equal(G, np.diag(np.diag(G)))
    diag = dict(zip(PARAM_NAMES, np.diag(G), strict=True))
    for body, values in (("base", base), ("target", target)):
        for paper_name, value in zip(PAPER_ORDER, values, strict=True):
            assert diag[f"{body}.{PAPER_NAME_TO_OURS[paper_name]}"] == value, (body, paper_name)
    assert diag["target.Iyy"] == 16.0  # the paper's 6th target entry
    assert diag["target.Ixz"] == 20.0  # the paper's last (Izx) target entry


def test_paper_gamma_inv_values() -> None:
    """§IV: Γ⁻¹_base = diag(5e2, 0.1 x3, 50 x3, 5e-4 x3), Γ⁻¹_target = diag(1e3, 0.1 x3,
    5e3 x3, 5e-4 x3), in the paper's order."""
    assert PAPER_GAMMA_INV_BASE == (5e2, 0.1, 0.1, 0.1, 50.0, 50.0, 50.0, 5e-4, 5e-4, 5e-4)
    assert PAPER_GAMMA_INV_TARGET == (1e3, 0.1, 0.1, 0.1, 5e3, 5e3, 5e3, 5e-4, 5e-4, 5e-4)
    diag = dict(zip(PARAM_NAMES, np.diag(Gains.paper().Gamma_inv), strict=True))
    expected = {}
    for body, (m, rg, inertia, product) in (
        ("base", (5e2, 0.1, 50.0, 5e-4)),
        ("target", (1e3, 0.1, 5e3, 5e-4)),
    ):
        expected[f"{body}.m"] = m
        expected.update({f"{body}.mc{a}": rg for a in "xyz"})
        expected.update({f"{body}.I{a}{a}": inertia for a in "xyz"})
        expected.update({f"{body}.{p}": product for p in ("Ixy", "Iyz", "Ixz")})
    assert diag == expected


def test_gamma_inv_bad_shape() -> None:
    with pytest.raises(StateError) as info:
        gamma_inv_from_paper(np.ones(9), np.ones(10))
    assert info.value.name == "gamma_inv"


# --------------------------------------------------------------------------- planned model


def test_planned_parameters(paper_chaser) -> None:
    """§IV: the shipped URDF is the real system (base 0.8 x Table III, target Table IV, CoM
    offsets of Tables V and VI); the planned model has the target zero and the base of
    Table III with its CoM at the geometric centre."""
    from ffadapt.dynamics import Regressor

    a_true = Regressor(paper_chaser).parameters_from_urdf()
    truth = describe(a_true)
    assert truth["base"]["mass"] == 134.4 and truth["target"]["mass"] == 140.0
    # the URDF's numbers are the paper's, up to the round-off of the CoM shift (~1e-14)
    np.testing.assert_allclose(truth["base"]["com"], [0.05, 0.0, 0.05], atol=1e-14)
    np.testing.assert_allclose(truth["target"]["com"], [0.05, 0.0, -0.05], atol=1e-14)
    np.testing.assert_allclose(
        truth["base"]["inertia"], 0.8 * np.diag([21.6, 24.0, 26.4]), atol=1e-13
    )
    np.testing.assert_allclose(truth["target"]["inertia"], np.diag([18.0, 20.0, 22.0]), atol=1e-13)

    a_nom = planned_parameters(a_true)
    np.testing.assert_array_equal(a_nom[10:], 0.0)
    m, c, Ic = dynamic_to_physical(a_nom[:10])
    assert m == pytest.approx(168.0, rel=1e-15)  # Table III
    np.testing.assert_array_equal(a_nom[1:4], 0.0)
    np.testing.assert_array_equal(c, 0.0)
    np.testing.assert_allclose(Ic, np.diag([21.6, 24.0, 26.4]), rtol=0, atol=1e-13)
    assert is_physical(a_nom[:10])
    # another ratio of true to planned base
    assert planned_parameters(a_true, true_base_ratio=0.5)[0] == pytest.approx(268.8, rel=1e-15)
