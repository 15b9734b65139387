"""Pseudo-inertia (P1) and the projections (P2): consistency, idempotence, optimality."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt import _native
from ffadapt.dynamics.consistency import (
    FEASIBILITY_RTOL,
    FROBENIUS_METRIC,
    METHODS,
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


needs_core = pytest.mark.skipif(_native._core is None, reason="the compiled core is not built")
#: every algorithm for a general metric, the interior-point method on both backends
ALGORITHMS = [
    ("interior-point", "python"),
    pytest.param("interior-point", "compiled", marks=needs_core),
    ("cuts", "python"),
    ("barrier", "python"),
]


@pytest.mark.parametrize(("method", "backend"), ALGORITHMS)
def test_projection_is_consistent_idempotent_and_non_expansive(rng, method, backend):
    """Output J >= 0; projecting it again returns it unchanged; |Pi(x) - a|_G <= |x - a|_G."""
    for _ in range(5):
        G = _random_metric(rng, 26)
        x = np.concatenate([rng.normal(scale=50.0, size=20), rng.normal(size=6)])
        out = project_consistent(x, G, n_bodies=2, method=method, backend=backend)
        assert out.moved
        # the cutting planes stop at FEASIBILITY_RTOL, the interior methods are strictly inside
        assert is_consistent(out.x, 2, rtol=FEASIBILITY_RTOL)
        again = project_consistent(out.x, G, n_bodies=2, method=method, backend=backend)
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
        for method in METHODS:
            out = project_consistent(x, G, method=method).x
            # cuts: to the feasibility tolerance; interior methods: a duality gap of 1e-13
            # (relative), i.e. ~3e-7 of |x| at most, ~1e-10 here
            assert np.allclose(out, exact, atol=1e-9), method


def test_all_methods_reach_the_same_objective(rng):
    for _ in range(3):
        G = _random_metric(rng, 20, decades=8)
        x = rng.normal(scale=30.0, size=20)
        f = [(y - x) @ G @ (y - x) for y in (project_consistent(x, G, method=m).x for m in METHODS)]
        # the interior methods stop at a relative duality gap of 1e-13, the cuts at a
        # feasibility of 1e-10 of |J|: the objectives agree to ~1e-8 relative
        assert f[1] == pytest.approx(f[0], rel=1e-6)
        assert f[2] == pytest.approx(f[0], rel=1e-6)


def _hard_problems(rng, count):
    """Metrics over 8 decades; points whose J has up to three negative eigenvalues per body."""
    for _ in range(count):
        G = _random_metric(rng, 20, decades=8)
        x = np.concatenate(
            [
                parameters_from_pseudo_inertia(Q @ np.diag(w) @ Q.T)
                for Q, w in (
                    (np.linalg.qr(rng.normal(size=(4, 4)))[0], rng.uniform(-60.0, 80.0, 4))
                    for _ in range(2)
                )
            ]
        )
        yield x, G


def test_interior_point_certificate_bounds_its_distance_to_the_exact_projection(rng):
    """|y - Pi_G(x)|_G <= sqrt(r) + sqrt(r + 2 gap) (Projection.residual): checked against the
    barrier method's point, itself within sqrt(2 gap_barrier) of Pi_G(x) (its objective is
    within its gap bound of the optimum, and the objective is 1-strongly convex in |.|_G)."""
    for x, G in _hard_problems(rng, 10):
        ip = project_consistent(x, G, backend="python")
        bar = project_consistent(x, G, method="barrier")
        bound = np.sqrt(ip.residual) + np.sqrt(ip.residual + 2 * ip.gap) + np.sqrt(2 * bar.gap)
        dist = np.sqrt((ip.x - bar.x) @ G @ (ip.x - bar.x))
        assert dist <= bound
        assert ip.newton_steps <= 40  # 10-20 typically: it does not crawl like the cuts


@needs_core
def test_compiled_interior_point_is_its_python_specification(rng):
    """The core runs the same iteration: the same number of steps, the same point to round-off.

    The iteration's round-off is amplified by the Newton system's conditioning near the
    solution (W^-1 grows as J loses rank): 1e-13 of |x| on well-conditioned problems,
    1.2e-9 measured on the momentum identifier's own metrics (condition 1e7); the bound 1e-8 is
    far below what the method resolves at all (its certificate, ~1e-7 of |x|).
    """
    problems = list(_hard_problems(rng, 10))
    G = _random_metric(rng, 26)  # unconstrained entries coupled to the bodies
    problems.append((np.concatenate([rng.normal(scale=50.0, size=20), rng.normal(size=6)]), G))
    for x, G in problems:
        py = project_consistent(x, G, n_bodies=2, backend="python")
        cc = project_consistent(x, G, n_bodies=2, backend="compiled")
        assert cc.newton_steps == py.newton_steps
        assert np.abs(cc.x - py.x).max() <= 1e-8 * np.abs(x).max()
        assert cc.gap == pytest.approx(py.gap, rel=1e-4, abs=1e-12 * (x @ G @ x))


@needs_core
def test_compiled_projection_refuses_bad_input_with_a_config_error(rng):
    core = _native._core
    with pytest.raises(ConfigError, match="n_bodies"):
        core.project_consistent(rng.normal(size=20), np.eye(20), 3, 1e-13, 100)
    with pytest.raises(ConfigError, match="metric"):
        core.project_consistent(rng.normal(size=20), np.eye(19), 2, 1e-13, 100)
    with pytest.raises(ConfigError, match="metric"):
        core.project_consistent(rng.normal(size=20), -np.eye(20), 2, 1e-13, 100)
    with pytest.raises(ConfigError, match="max_newton_steps"):
        core.project_consistent(rng.normal(scale=50.0, size=20), np.eye(20), 2, 1e-13, 1)


def test_bad_arguments_are_refused(rng):
    with pytest.raises(ConfigError, match="metric"):
        project_consistent(rng.normal(size=20), -np.eye(20))
    with pytest.raises(ConfigError, match="method"):
        project_consistent(rng.normal(size=20), np.eye(20), method="newton")
    with pytest.raises(ConfigError, match="n_bodies"):
        project_consistent(rng.normal(size=20), n_bodies=3)
    with pytest.raises(ConfigError, match="backend"):
        project_consistent(rng.normal(size=20), np.eye(20), backend="fortran")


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
