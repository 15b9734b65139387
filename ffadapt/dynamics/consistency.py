"""Physically consistent parameters: the pseudo-inertia condition and projections onto it.

A body's ten linear parameters ``pi = (m, h = m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)``
(inertia about the body frame's origin, :mod:`ffadapt.dynamics.parameters`) are those of a real
mass distribution exactly when its *pseudo-inertia* (Wensing, Kim and Slotine, "Linear
matrix inequalities for physically consistent inertial parameter identification", IEEE
RA-L 2017) is positive semi-definite::

    J(pi) = [[Sigma, h], [h^T, m]] >= 0,    Sigma = 1/2 tr(I) 1_3 - I               (P1)

(``Sigma`` the second moment of the mass distribution; ``J`` is ``pin.PseudoInertia``'s
matrix). (P1) implies m >= 0, the triangle inequalities and a positive definite inertia about
the centre of mass; it is linear in ``pi``, so the consistent set ``C`` is a closed convex cone.

Projection. :func:`project_consistent` returns the point of ``C`` (every body) nearest to a
given ``x`` in a metric ``G`` (``||y||_G^2 = y^T G y``)::

    Pi_G(x) = argmin_{y in C} 1/2 (y - x)^T G (y - x)                               (P2)

For a convex ``C`` and any ``a`` in ``C`` it is non-expansive in ``G``:
``||Pi_G(x) - a||_G <= ||x - a||_G``. That is what a Lyapunov argument with the term
``1/2 ã^T Γ ã`` needs: projecting in the metric ``G = Γ`` never raises it. A projection in
another metric does not have that property in general.

Algorithms:

* ``metric=None``: the Frobenius metric of ``J`` itself, ``||J(y) - J(x)||_F``, for which
  (P2) is the eigenvalue clipping of ``J(x)`` (closed form, exact);
* any symmetric positive definite ``G`` (coupling bodies and extra coordinates too):

  - ``"interior-point"`` (the default): a primal-dual path-following method with
    Nesterov-Todd scaling and Mehrotra's predictor-corrector (Todd, Toh and Tütüncü, "On the
    Nesterov-Todd direction in semidefinite programming", SIAM J. Optim. 1998; Vandenberghe,
    "The CVXOPT linear and quadratic cone program solvers", 2010): the optimality conditions
    ``G (y - x) = sum_b A_b^*(Z_b)``, ``S_b = J_b(y)``, ``S_b, Z_b >= 0``, ``S_b Z_b = 0``
    (``Z_b`` the multiplier of body ``b``'s cone, ``A_b^*(Z) = (<E_i, Z>)_i``) followed
    from a strictly feasible ``y`` and a positive definite ``Z`` until the duality gap
    ``sum_b <S_b, Z_b>`` and the dual residual's ``G^-1``-norm squared are both below
    ``tol`` times ``1/2 |x|_G^2``; then ``|y - Pi_G(x)|_G <= sqrt(r) + sqrt(r + 2 gap)``
    (``r`` the residual; :class:`Projection`), ~``2 sqrt(tol)`` of ``|x|_G``. About 10-20
    Newton steps whatever the metric's conditioning, each one ``d x d`` solve. The compiled
    core runs the same iteration (:func:`ffadapt._core.project_consistent`) when it is
    installed; this module's is its specification.
  - ``"barrier"``: a log-det barrier method (Boyd and Vandenberghe, *Convex Optimization*,
    §11.3): Newton steps on ``1/2 |y - x|_G^2 - mu sum_b log det J_b(y)`` for decreasing
    ``mu``, stopped when the duality gap bound ``4 n_bodies mu`` is below ``tol`` times
    ``1/2 |x|_G^2`` (hundreds of steps).
  - ``"cuts"``: cutting planes on the violated eigenvectors (an outer approximation; fast
    when one or two cuts suffice, slow near a face where ``J`` loses two ranks).

  The first two return a strictly consistent point, so projecting it again returns it
  unchanged (idempotent).

A point that is already consistent is returned unchanged by both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize
from scipy.linalg import lapack

from .. import _native
from ..exceptions import ConfigError

#: parameters per body (Pinocchio's dynamic-parameter order)
BODY_SIZE = 10
#: the barrier weight's reduction per outer iteration (Boyd and Vandenberghe suggest 10-100)
MU_FACTOR = 0.02
#: relative feasibility tolerance of the cutting-plane method and of the "already consistent"
#: test: smallest eigenvalue of J >= -FEASIBILITY_RTOL x its largest (round-off of eigh is
#: ~1e-16 of it)
FEASIBILITY_RTOL = 1e-10
#: projection algorithms for a general metric (module docstring)
METHODS = ("interior-point", "cuts", "barrier")
#: who runs the interior-point method (:func:`project_consistent`)
BACKENDS = ("auto", "compiled", "python")
#: the interior-point method's error where round-off leaves a cone (the core's is the same)
LOST_CONE = "projection: a cone lost positive definiteness to round-off"
#: the interior-point method's step: this fraction of the longest step that stays in the cones
STEP_FRACTION = 0.95


def _basis() -> np.ndarray:
    """``E`` (10, 4, 4): ``J(pi) = sum_i pi_i E[i]`` (P1)."""
    E = np.zeros((BODY_SIZE, 4, 4))
    E[0, 3, 3] = 1.0
    for k in range(3):  # h
        E[1 + k, k, 3] = E[1 + k, 3, k] = 1.0
    # inertia entries (xx, xy, yy, xz, yz, zz) -> Sigma = 1/2 tr(I) 1 - I
    pairs = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
    for k, (i, j) in enumerate(pairs):
        I = np.zeros((3, 3))
        I[i, j] = I[j, i] = 1.0
        E[4 + k, :3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    return E


#: the basis of (P1), read-only
PSEUDO_INERTIA_BASIS = _basis()
PSEUDO_INERTIA_BASIS.setflags(write=False)
#: its flattened form (10, 16) and the inverse map (16, 10): pi = vec(J) @ _FROM_J
_E_FLAT = PSEUDO_INERTIA_BASIS.reshape(BODY_SIZE, 16)
_FROM_J = np.linalg.pinv(_E_FLAT)
#: Gram of the basis: ||J(pi)||_F^2 = pi^T FROBENIUS_METRIC pi
FROBENIUS_METRIC = _E_FLAT @ _E_FLAT.T


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """``J(pi)`` (4, 4) of (P1) for one body's ten parameters (any value) [kg, kg m, kg m^2]."""
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (BODY_SIZE,):
        raise ConfigError(f"pi: shape {pi.shape} but expected ({BODY_SIZE},)")
    return np.tensordot(pi, PSEUDO_INERTIA_BASIS, axes=1)


def parameters_from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    """Parameters (10,) of a symmetric ``J`` (4, 4), the inverse of :func:`pseudo_inertia`."""
    J = np.asarray(J, dtype=float)
    if J.shape != (4, 4):
        raise ConfigError(f"J: shape {J.shape} but expected (4, 4)")
    return (0.5 * (J + J.T)).ravel() @ _FROM_J


def _bodies(x: np.ndarray, n_bodies: int | None) -> int:
    nb = x.size // BODY_SIZE if n_bodies is None else int(n_bodies)
    if nb < 1 or BODY_SIZE * nb > x.size:
        raise ConfigError(f"n_bodies: {n_bodies} bodies do not fit a vector of {x.size}")
    return nb


def pseudo_inertia_eigenvalues(a: np.ndarray, n_bodies: int | None = None) -> np.ndarray:
    """(n_bodies, 4) eigenvalues of each body's ``J`` (ascending).

    ``a`` holds ``n_bodies`` blocks of ten (default: all of it); entries after them (e.g.
    a momentum) are ignored.
    """
    a = np.asarray(a, dtype=float)
    nb = _bodies(a, n_bodies)
    return np.linalg.eigvalsh(_pseudo_inertias(a, nb))


def is_consistent(
    a: np.ndarray, n_bodies: int | None = None, tol: float = 0.0, rtol: float = 0.0
) -> bool:
    """Whether every body's ``J`` has its smallest eigenvalue ``>= -(tol + rtol |J|)``.

    ``|J|`` is the body's largest eigenvalue magnitude; ``tol`` is absolute [kg, kg m^2].
    """
    w = pseudo_inertia_eigenvalues(a, n_bodies)
    return bool(np.all(w[:, 0] >= -(tol + rtol * np.abs(w).max(axis=1))))


@dataclass
class Projection:
    """The result of :func:`project_consistent`.

    Attributes:
        x: the projected vector (same shape as the input).
        moved: False if the input was already consistent (then ``x`` is a copy of it).
        newton_steps: Newton steps of the interior-point or barrier method (cuts of the
            cutting-plane method; 0 for the closed form).
        gap: the duality gap at the end: ``sum_b <S_b, Z_b>`` (interior point), the bound
            ``4 n_bodies mu`` (barrier); 0 for the others.
        residual: the interior-point method's dual residual at the end, its squared
            ``G^-1``-norm (0 for the others). With ``gap`` it bounds the distance to the exact
            projection: ``|x - Pi_G(x_in)|_G <= sqrt(residual) + sqrt(residual + 2 gap)``.
    """

    x: np.ndarray
    moved: bool
    newton_steps: int = 0
    gap: float = 0.0
    residual: float = 0.0


def project_consistent(
    x: np.ndarray,
    metric: np.ndarray | None = None,
    *,
    n_bodies: int | None = None,
    method: str = "interior-point",
    tol: float = 1e-13,
    max_newton_steps: int = 500,
    max_cuts: int = 200,
    backend: str = "auto",
) -> Projection:
    """(P2): the nearest physically consistent vector in the metric ``metric``.

    Args:
        x: (d,) ``n_bodies`` blocks of ten body parameters, then any unconstrained entries
            (e.g. a momentum estimate), which the metric may couple to the bodies.
        metric: (d, d) symmetric positive definite ``G``; None: the Frobenius metric of
            each body's ``J`` (then the unconstrained entries are left as they are).
        n_bodies: bodies at the front of ``x`` (default: ``len(x) // 10``).
        method: one of :data:`METHODS` for a general metric (module docstring).
        tol: relative duality gap (and squared dual residual) at which the interior-point and
            barrier methods stop.
        max_newton_steps: bound on the interior-point and barrier methods' work.
        max_cuts: bound on the cutting-plane method's cuts (it then falls back to the
            barrier method).
        backend: who runs the interior-point method: ``"python"`` (this module, the
            specification), ``"compiled"`` (the core's copy of it, ~100x faster; an error
            where the core is not built) or ``"auto"`` (compiled where it is built).

    Returns:
        A :class:`Projection`.

    Raises:
        ConfigError: bad shapes, a metric that is not symmetric positive definite, or a
            method that did not converge within ``max_newton_steps``.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise ConfigError(f"x: expected a finite vector, got shape {x.shape}")
    nb = _bodies(x, n_bodies)
    if method not in METHODS:
        raise ConfigError(f"method: {method!r} is not one of {METHODS}")
    if backend not in BACKENDS:
        raise ConfigError(f"backend: {backend!r} is not one of {BACKENDS}")
    if backend == "compiled" and _native._core is None:
        raise ConfigError(f"backend: {_native.BUILD_HINT}")
    if is_consistent(x, nb, rtol=FEASIBILITY_RTOL):
        return Projection(x.copy(), moved=False)
    if metric is None:
        out = x.copy()
        for b in range(nb):
            sl = slice(BODY_SIZE * b, BODY_SIZE * (b + 1))
            w, U = np.linalg.eigh(pseudo_inertia(x[sl]))
            out[sl] = parameters_from_pseudo_inertia((U * np.maximum(w, 0.0)) @ U.T)
        return Projection(out, moved=True)
    G = np.asarray(metric, dtype=float)
    if G.shape != (x.size, x.size) or not np.all(np.isfinite(G)):
        raise ConfigError(f"metric: shape {G.shape} but expected ({x.size}, {x.size})")
    G = 0.5 * (G + G.T)
    try:
        np.linalg.cholesky(G)
    except np.linalg.LinAlgError as e:
        raise ConfigError("metric: not positive definite") from e
    if method == "interior-point":
        if backend == "python" or _native._core is None:
            return _interior_point_projection(x, G, nb, tol, max_newton_steps)
        y, steps, gap, res = _native._core.project_consistent(x, G, nb, tol, max_newton_steps)
        return Projection(
            np.asarray(y), moved=True, newton_steps=int(steps), gap=float(gap), residual=float(res)
        )
    if method == "cuts":
        out = _cutting_plane_projection(x, G, nb, max_cuts)
        if out is not None:
            return out
    return _barrier_projection(x, G, nb, tol, max_newton_steps)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def _longest_step(lam: np.ndarray, D: np.ndarray) -> float:
    """Largest ``alpha`` with ``diag(lam_b) + alpha D_b >= 0`` for all bodies (inf: no bound)."""
    r = 1.0 / np.sqrt(lam)
    w = np.linalg.eigvalsh(_sym(r[:, :, None] * D * r[:, None, :]))[:, 0]
    neg = w < 0.0
    return float(np.min(-1.0 / w[neg])) if neg.any() else math.inf


def _pseudo_inertias(v: np.ndarray, nb: int) -> np.ndarray:
    """``J_b`` (nb, 4, 4) of the body blocks at the front of ``v``."""
    return (v[: BODY_SIZE * nb].reshape(nb, BODY_SIZE) @ _E_FLAT).reshape(nb, 4, 4)


def _adjoint(M: np.ndarray, d: int) -> np.ndarray:
    """``A^*`` (d,): ``<E_i, M_b>`` in body ``b``'s block, zero in the unconstrained entries."""
    nb = M.shape[0]
    out = np.zeros(d)
    out[: BODY_SIZE * nb] = (M.reshape(nb, 16) @ _E_FLAT.T).ravel()
    return out


class _ScaledNewtonSystem:
    """One interior-point iteration's Newton system in Nesterov-Todd scaled coordinates.

    ``L_Z^T L_S = U diag(lam) V^T`` per body; ``R^-1 = lam^1/2 V^T L_S^-1`` maps ``S`` and ``Z``
    to ``diag(lam)``; ``H = G + sum_b A_b^* (W_b^-1 (x) W_b^-1) A_b`` with ``W^-1 = R^-T R^-1``.
    """

    def __init__(self, G: np.ndarray, S: np.ndarray, Z: np.ndarray, rd: np.ndarray) -> None:
        nb = S.shape[0]
        try:
            Ls = np.linalg.cholesky(S)
            Lz = np.linalg.cholesky(Z)
        except np.linalg.LinAlgError:
            raise ConfigError(LOST_CONE) from None
        _, self.lam, Vt = np.linalg.svd(np.swapaxes(Lz, -1, -2) @ Ls)
        self.Rinv = (np.sqrt(self.lam)[:, :, None] * Vt) @ np.linalg.inv(Ls)
        self.RinvT = np.swapaxes(self.Rinv, -1, -2)
        Winv = _sym(self.RinvT @ self.Rinv)
        kron = (Winv[:, :, None, :, None] * Winv[:, None, :, None, :]).reshape(nb, 16, 16)
        H = G.copy()
        Hb = _E_FLAT @ kron @ _E_FLAT.T
        for b in range(nb):
            H[BODY_SIZE * b : BODY_SIZE * (b + 1), BODY_SIZE * b : BODY_SIZE * (b + 1)] += Hb[b]
        try:
            self.cH = linalg.cho_factor(H, lower=True)
        except np.linalg.LinAlgError:
            raise ConfigError("projection: the Newton system lost positive definiteness") from None
        self.pair = self.lam[:, :, None] + self.lam[:, None, :]
        self.rd = rd

    def direction(self, M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dy, dS~, dZ~)`` for the complementarity right-hand sides ``M`` (nb, 4, 4)."""
        X = 2.0 * M / self.pair  # Lambda o X = M
        rhs = -self.rd + _adjoint(self.RinvT @ X @ self.Rinv, self.rd.size)
        dy = linalg.cho_solve(self.cH, rhs)
        dSs = self.Rinv @ _pseudo_inertias(dy, M.shape[0]) @ self.RinvT  # R^-1 dS R^-T
        return dy, dSs, X - dSs  # dZ~ = X - dS~

    def longest(self, dSs: np.ndarray, dZs: np.ndarray) -> float:
        """The longest step keeping both ``diag(lam) + a dS~`` and ``diag(lam) + a dZ~`` >= 0."""
        return min(_longest_step(self.lam, dSs), _longest_step(self.lam, dZs))


def _interior_point_projection(
    x0: np.ndarray, G: np.ndarray, nb: int, tol: float, max_steps: int
) -> Projection:
    """The primal-dual interior-point method of the module docstring.

    Per body, the Nesterov-Todd scaling ``R`` (``R R^T = W``, ``W Z W = S``) maps both ``S``
    and ``Z`` to one diagonal ``Lambda = R^-1 S R^-T = R^T Z R``. In those coordinates the
    linearised complementarity ``Lambda o (dS~ + dZ~) = M`` (``A o B = (AB + BA)/2``) is
    solved entrywise, and eliminating ``dZ = R^-T X R^-1 - W^-1 dS W^-1`` leaves one system
    ``(G + sum_b A_b^* (W_b^-1 (x) W_b^-1) A_b) dy = -r_d + sum_b A_b^*(R_b^-T X_b R_b^-1)``.
    Mehrotra: an affine step (``M = -Lambda^2``) sets the centring ``sigma = (mu_aff/mu)^3``
    and the second-order term of the corrector (``M = sigma mu 1 - Lambda^2 - dS~_a o dZ~_a``).
    The step is :data:`STEP_FRACTION` of the longest one keeping both in their cones.
    """
    p = BODY_SIZE * nb
    n = 4 * nb  # the cones' order: mu = gap / n
    eye = np.eye(4)
    idx = np.arange(4)
    # start: y the body blocks of x0 shifted into the cone; Z the dual estimate of G (y - x0)
    # in the cone, shifted likewise (so the dual residual starts small)
    Jx = _pseudo_inertias(x0, nb)
    w = np.linalg.eigvalsh(Jx)
    size = np.maximum(np.abs(w).max(axis=1), 1e-300)
    shift = np.maximum(0.0, -w[:, 0]) + 1e-3 * size
    y = x0.copy()
    y[:p] = ((Jx + shift[:, None, None] * eye).reshape(nb, 16) @ _FROM_J).ravel()
    g = G @ (y - x0)
    Z = _sym((g[:p].reshape(nb, BODY_SIZE) @ _FROM_J.T).reshape(nb, 4, 4))
    wz = np.linalg.eigvalsh(Z)
    zsize = np.maximum(np.abs(wz).max(axis=1), 1e-300)
    Z = Z + (np.maximum(0.0, -wz[:, 0]) + 1e-3 * zsize)[:, None, None] * eye
    r = y - x0
    scale = 0.5 * float(x0 @ G @ x0) + 0.5 * float(r @ G @ r) + 1e-300
    cG = linalg.cho_factor(G, lower=True)
    S = _pseudo_inertias(y, nb)
    steps = 0
    while True:
        rd = G @ (y - x0) - _adjoint(Z, x0.size)
        gap = float(np.sum(S * Z))
        res = float(rd @ linalg.cho_solve(cG, rd))
        if gap <= tol * scale and res <= tol * scale:
            return Projection(y, moved=True, newton_steps=steps, gap=gap, residual=res)
        steps += 1
        if steps > max_steps:
            raise ConfigError(f"max_newton_steps: {max_steps} steps did not converge")
        mu = gap / n
        system = _ScaledNewtonSystem(G, S, Z, rd)
        lam = system.lam
        L2 = np.zeros((nb, 4, 4))
        L2[:, idx, idx] = lam * lam
        _, dSa, dZa = system.direction(-L2)  # the affine (predictor) direction
        a = min(1.0, system.longest(dSa, dZa))
        Lam = np.zeros((nb, 4, 4))
        Lam[:, idx, idx] = lam
        mu_aff = float(np.sum((Lam + a * dSa) * (Lam + a * dZa))) / n
        sigma = (mu_aff / mu) ** 3
        dy, dSs, dZs = system.direction(sigma * mu * eye - L2 - _sym(dSa @ dZa))
        a = min(1.0, STEP_FRACTION * system.longest(dSs, dZs))
        y = y + a * dy
        S = _pseudo_inertias(y, nb)
        Z = _sym(Z + a * (system.RinvT @ dZs @ system.Rinv))  # dZ = R^-T dZ~ R^-1


def _cutting_plane_projection(
    x0: np.ndarray, G: np.ndarray, nb: int, max_cuts: int
) -> Projection | None:
    """Outer approximation: project onto the half-spaces of the violated eigenvectors so far.

    ``J(y) >= 0`` is the intersection over unit ``u`` of the half-spaces
    ``u^T J(y) u = c(u)^T y >= 0`` (``c_i = u^T E_i u``, linear in ``y``). Each iteration
    projects ``x0`` onto the cuts collected so far (a small quadratic programme, solved in
    its dual as a non-negative least-squares problem: ``y = x0 + G^-1 C lam``,
    ``lam >= 0``), then adds the eigenvector of each body's most negative eigenvalue. The
    relaxed problem's solution is the projection once it is feasible (to
    :data:`FEASIBILITY_RTOL`). Returns None if ``max_cuts`` is reached.
    """
    L = np.linalg.cholesky(G)
    d = x0.size
    cuts: list[np.ndarray] = []
    y = x0
    while True:
        new = []
        for b in range(nb):
            sl = slice(BODY_SIZE * b, BODY_SIZE * (b + 1))
            w, U = np.linalg.eigh(pseudo_inertia(y[sl]))
            if w[0] < -FEASIBILITY_RTOL * np.abs(w).max():
                c = np.zeros(d)
                u = U[:, 0]
                c[sl] = _E_FLAT @ np.outer(u, u).ravel()
                new.append(c)
        if not new:
            return Projection(y, moved=True, newton_steps=len(cuts))
        cuts.extend(new)
        if len(cuts) > max_cuts:
            return None
        C = np.array(cuts).T  # (d, k)
        B = np.linalg.solve(L, C)  # L^-1 C: M = C^T G^-1 C = B^T B
        q = C.T @ x0
        # dual: min_{lam >= 0} 1/2 lam^T M lam + q^T lam  ==  NNLS  |B lam - t|^2 with B^T t = -q
        t = -np.linalg.lstsq(B.T, q, rcond=None)[0]
        try:
            lam, _ = optimize.nnls(B, t, maxiter=50 * B.shape[1])
        except RuntimeError:  # nnls did not converge (nearly parallel cuts): use the barrier
            return None
        y = x0 + np.linalg.solve(L.T, B @ lam)


def _barrier_projection(
    x0: np.ndarray, G: np.ndarray, nb: int, tol: float, max_steps: int
) -> Projection:
    """The log-det barrier method of the module docstring.

    For each ``mu``, damped Newton steps on the self-concordant ``F = f / mu``,
    ``f(y) = 1/2 |y - x0|_G^2 - mu sum_b log det J_b(y)``: the step ``1 / (1 + lambda)``
    (``lambda`` the Newton decrement of ``F``) keeps ``y`` strictly feasible and decreases
    ``F`` without a line search (Nesterov and Nemirovskii; Boyd and Vandenberghe §9.6.4),
    the full step once ``lambda < 1/4``.
    """
    E = _E_FLAT  # (10, 16)
    blocks = [slice(BODY_SIZE * b, BODY_SIZE * (b + 1)) for b in range(nb)]
    # strictly feasible start: each J shifted by (its most negative eigenvalue + a bit) I
    y = x0.copy()
    for sl in blocks:
        J = (x0[sl] @ E).reshape(4, 4)
        w = np.linalg.eigvalsh(J)
        scale = max(float(np.abs(w).max()), 1e-300)
        shift = max(0.0, -float(w[0])) + 1e-3 * scale
        y[sl] = parameters_from_pseudo_inertia(J + shift * np.eye(4))
    r = y - x0
    scale_f = 0.5 * float(x0 @ G @ x0) + 0.5 * float(r @ G @ r) + 1e-300
    mu = max(0.5 * float(r @ G @ r) / (4.0 * nb), 1e-300)
    steps = 0
    while True:
        for _ in range(60):
            grad = G @ (y - x0)
            hess = G.copy()
            for sl in blocks:
                J = (y[sl] @ E).reshape(4, 4)
                c, info = lapack.dpotrf(J, lower=1)
                if info != 0:  # round-off at the boundary: stop at the last feasible point
                    break
                Jinv, _ = lapack.dpotri(c, lower=1)
                Jinv = np.tril(Jinv) + np.tril(Jinv, -1).T
                # d logdet / d pi_i = tr(J^-1 E_i),
                # d^2 logdet / d pi_i d pi_j = -tr(J^-1 E_i J^-1 E_j)
                grad[sl] -= mu * (E @ Jinv.ravel())
                kron = (Jinv[:, None, :, None] * Jinv[None, :, None, :]).reshape(16, 16)
                hess[sl, sl] += mu * (E @ kron @ E.T)
            else:
                c_h, info = lapack.dpotrf(hess, lower=1)
                if info != 0:
                    raise ConfigError("metric: the barrier Newton system is not positive definite")
                step = -lapack.dpotrs(c_h, grad, lower=1)[0]
                steps += 1
                if steps > max_steps:
                    raise ConfigError(f"max_newton_steps: {max_steps} steps did not converge")
                lam2 = float(-grad @ step) / mu  # squared Newton decrement of F = f / mu
                if lam2 <= 1e-14:
                    break
                lam = math.sqrt(lam2)
                y = y + (step if lam < 0.25 else step / (1.0 + lam))
                continue
            break
        if 4.0 * nb * mu <= tol * scale_f:
            break
        mu *= MU_FACTOR
    return Projection(y, moved=True, newton_steps=steps, gap=4.0 * nb * mu)
