"""Pseudo-inertia (P1) and the projections (P2): consistency, idempotence, optimality."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics.consistency import (
    FEASIBILITY_RTOL,
    FROBENIUS_METRIC,
    is_consistent,
    parameters_from_pseudo_inertia,
    project_consistent,
    pseudo_inertia,
    pseudo_inertia_eigenvalues,
)
from ffadapt.exceptions import ConfigError


def _random_metric(rng, d, decades=6):
    Q = np.linalg.qr(rng.normal(size=(d, d)))[0]
    return Q @ np.diag(10.0 ** rng.uniform(-decades / 2, decades / 2, d)) @ Q.T


def test_pseudo_inertia_is_pinocchios(rng):
    for _ in range(10):
        pi = pin.Inertia.Random().toDynamicParameters()
        J = pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()
        assert np.allclose(pseudo_inertia(pi), J, atol=1e-15)  # the same sums of the entries
        assert np.allclose(parameters_from_pseudo_inertia(J), pi, atol=1e-14)


def test_true_parameters_are_consistent_and_the_planned_target_is_on_the_boundary(practical):
    assert is_consistent(practical.a_true)
    assert pseudo_inertia_eigenvalues(practical.a_true)[:, 0].min() > 7.0  # kg m^2, a box
    w = pseudo_inertia_eigenvalues(practical.a_nominal)
    assert np.all(w[1] == 0.0)  # the planned target is massless: J = 0, the cone's apex


@pytest.mark.parametrize("method", ["cuts", "barrier"])
def test_projection_is_consistent_idempotent_and_non_expansive(rng, method):
    """Output J >= 0; projecting it again returns it unchanged; |Pi(x) - a|_G <= |x - a|_G."""
    for _ in range(5):
        G = _random_metric(rng, 26)
        x = np.concatenate([rng.normal(scale=50.0, size=20), rng.normal(size=6)])
        out = project_consistent(x, G, n_bodies=2, method=method)
        assert out.moved
        # the cutting planes stop at FEASIBILITY_RTOL, the barrier is strictly inside
        assert is_consistent(out.x, 2, rtol=FEASIBILITY_RTOL)
        again = project_consistent(out.x, G, n_bodies=2, method=method)
        assert not again.moved and np.array_equal(again.x, out.x)
        a = np.concatenate([pin.Inertia.Random().toDynamicParameters() for _ in range(2)])
        a = np.concatenate([a, rng.normal(size=6)])
        assert (out.x - a) @ G @ (out.x - a) <= (x - a) @ G @ (x - a)


def test_consistent_input_is_returned_unchanged(practical, rng):
    G = _random_metric(rng, 20)
    out = project_consistent(practical.a_true, G)
    assert not out.moved and np.array_equal(out.x, practical.a_true)


def test_general_metric_methods_agree_with_the_closed_form(rng):
    """In the Frobenius metric of J, the projection is the eigenvalue clipping of J."""
    G = np.kron(np.eye(2), FROBENIUS_METRIC)
    for _ in range(5):
        x = rng.normal(size=20)
        exact = project_consistent(x).x
        for method in ("cuts", "barrier"):
            out = project_consistent(x, G, method=method).x
            # cuts: to the feasibility tolerance; barrier: its duality gap 1e-13 (relative)
            assert np.allclose(out, exact, atol=1e-9), method


def test_cuts_and_barrier_reach_the_same_objective(rng):
    for _ in range(3):
        G = _random_metric(rng, 20, decades=8)
        x = rng.normal(scale=30.0, size=20)
        f = [
            (y - x) @ G @ (y - x)
            for y in (project_consistent(x, G, method=m).x for m in ("cuts", "barrier"))
        ]
        # the barrier stops at a relative duality gap of 1e-13, the cuts at a feasibility of
        # 1e-10 of |J|: both objectives agree to ~1e-8 relative
        assert f[0] == pytest.approx(f[1], rel=1e-6)


def test_bad_arguments_are_refused(rng):
    with pytest.raises(ConfigError, match="metric"):
        project_consistent(rng.normal(size=20), -np.eye(20))
    with pytest.raises(ConfigError, match="method"):
        project_consistent(rng.normal(size=20), np.eye(20), method="newton")
    with pytest.raises(ConfigError, match="n_bodies"):
        project_consistent(rng.normal(size=20), n_bodies=3)


def test_schur_complement_projection_equals_the_joint_one(rng):
    """The composite law's projection of [a; h]: a in the Schur complement, h shifted.

    Projecting x = [a; h] onto C x R^6 in a coupled metric G is projecting a in
    G_aa - G_ah G_hh^-1 G_ha and moving h by -G_hh^-1 G_ha (a* - a).
    """
    G = _random_metric(rng, 26, decades=4)
    x = np.concatenate([rng.normal(scale=50.0, size=20), rng.normal(size=6)])
    joint = project_consistent(x, G, n_bodies=2, method="barrier").x
    shift = np.linalg.solve(G[20:, 20:], G[20:, :20])
    a = project_consistent(x[:20], G[:20, :20] - G[:20, 20:] @ shift, method="barrier").x
    h = x[20:] - shift @ (a - x[:20])
    # both barrier solutions stop at a relative duality gap of 1e-13
    assert np.allclose(np.concatenate([a, h]), joint, atol=1e-5 * np.abs(x).max())
