"""Least squares on the first-moment rows, re-solved online from sufficient statistics.

The first-moment rows (F1 of :mod:`ffadapt.control.estimation`, O4 of
:mod:`ffadapt.analysis.identification`) identify a grasped target from a servicer's sensors
where the momentum rows cannot (docs/studies.md, "From noisy data"): with zero linear
momentum the first moment of mass is constant, a relation in the poses alone, and about the
system's centre of mass ``c`` the angular momentum is blind to a velocity error that moves
every body alike::

    G0(q) + G(q) a = g0,        (W0_ang - [c]x W0_lin) + (A_ang - [c]x A_lin) a = L       (S1)

(world frame; unknowns ``x = [a; g0; L]``, ``c = g0 / M(a)``). A recursive estimator that
takes each sample's angular rows about the running estimate of ``c`` keeps, for the whole
run, the rows it took while that estimate was wrong, and it needs a noise model, which for
these rows underestimates the residual tenfold (docs/studies.md). Both go away when the
estimate is the least-squares solution of *all* the rows so far, about the current ``c``,
weighted by the current residual — which a fixed-size memory gives exactly:

1. Per sample ``k`` the nine raw rows ``F`` (first moment), ``U`` (angular momentum about
   the world origin) and ``V`` (linear momentum), each with its right-hand side as a last
   column, are filtered by the row filter (:class:`~ffadapt.control.filters.CausalFilter`,
   started from zero; the unknown constants' columns are its step response ``s_k``), and
   the (9 (d+1))-square Gram ``G = sum_k lam^(K-k) z_k z_k^T`` of the stacked filtered rows
   ``z_k`` is accumulated (every ``update_period``, with that many samples' weight).
2. The rows about any point ``c`` are ``K(c) z`` with ``K = blockdiag(I3, [I3, -[c]x])``, so
   for any ``c`` and any (6, 6) weight ``W`` the normal equations of all the rows so far are
   contractions of ``G`` (``N = sum_mn (K^T W K)_mn G_mn``), and so is the residual
   covariance at an estimate ``x``: ``Sigma = K Q K^T / n`` with ``Q_mn = [x; -1]^T G_mn
   [x; -1]`` (``n`` the samples' count, forgotten alike).
3. Every ``update_period`` the estimate is re-solved (feasible GLS, up to three
   reweightings while it moves), with ``c = g0 / M`` of the last estimate, the prior
   ``N(x0, diag(prior_std)^2)`` and the rows' weights from their residual at the last
   estimate: ``w_F = g / (tr Sigma_F / 3)`` for the first-moment rows, ``W_A = g Sigma_A^-1``
   for the angular ones, where ``g = sum h_k^2`` is the row filter's noise gain (a white raw
   residual of variance ``sigma^2`` leaves the filter with ``g sigma^2``; as in
   :mod:`ffadapt.control.estimation` the filtered rows are weighted as raw samples, so that
   the posterior is not overconfident by the filter's correlation length — measured on a
   ``paper-noisy`` x1 run: the first-moment residual's correlation time is 0.4 s, the
   filter's own 0.45 s; the angular residual's 1.9 s, so their information is overstated
   about four times; ``angular_information`` of the settings scales ``W_A`` by a factor in
   (0, 1] — 0.24 for that ratio — and is 1 by default, docs/studies.md measuring both)::

       (Omega_0 + N) x = Omega_0 x0 + b,      P = (Omega_0 + N)^-1,
       [N, b] from  w_F (N_F - lambda m m^T) + sum_mn (K_A^T W_A K_A)_mn G_mn            (S2)

   The term ``lambda m m^T`` removes the errors in variables of the pose: a measured
   end-effector position off by ``n`` moves every body by ``n``, hence the first moment by
   ``M(a) n`` (``m . [x; -1] = M(a)``), so plain least squares prefers a total mass near zero,
   where the error vanishes — with a servicer's vision the estimate sat at ``M ~ 0`` with a
   posterior of +-1 kg for the first ten seconds of a run. The remedy is to ask that the
   system's centre of mass ``(G0 + G a) / M(a)`` keep still, which the position error moves
   alike for every ``a``: its stationarity condition is ``(N_F - lambda m m^T) [x; -1] = 0``
   with ``lambda`` the least of ``[x; -1]^T N_F [x; -1] / M(a)^2``,
   ``lambda = 1 / (m^T N_F^-1 m)`` (:meth:`FirstMomentLS.translation_noise`; the subtraction
   keeps ``N_F`` positive semi-definite). The six nuisance unknowns ``[g0; L]`` are
   determined to ~1e-3 of their prior within a second (condition 1e13 in prior-scaled
   coordinates), so they are eliminated first by their Schur complement, whose block is well
   conditioned; the parameters' system is then solved in prior-scaled coordinates by
   Cholesky. The residual's variance is floored at 1e-12 of the rows' mean square, so that
   exact data (round-off residuals) still give a well-conditioned system, and corrected for
   its degrees of freedom (:meth:`FirstMomentLS.residual_dof`): until the rows hold more
   independent rows than unknowns they get no weight, and the estimate is the prior's.
4. An estimate that gives an uncertain body a mass that is not positive is the errors in
   variables of little motion, not information: :meth:`FirstMomentLS.plausible` says so,
   and the identifying controller then keeps the estimate it applies
   (:class:`~ffadapt.control.identifying.IdentifyingController`).

With exact measurements the residual is round-off and the solution is the rows' exact
least-squares solution (4 s of the practical circle: masses to 4e-9, weighted error 3e-9,
``tests/test_first_moment.py``). The memory is ~13 800 numbers (the Gram, packed), the work per
sample one filter step and, every ``update_period``, one rank-one update and one solve.
The estimator's memory is one flat vector, as :class:`~ffadapt.control.estimation.MomentumRLS`'s.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..dynamics.momentum import MomentumRegressor
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from .estimation import DEFAULT_PRIOR_STD, FIRST_MOMENT_PRIOR_STD, RLSSettings, delayed_pose
from .filters import CausalFilter

#: reweightings per update while the estimate still moves (relative change in scaled units)
MAX_REWEIGHTINGS = 3
REWEIGHT_TOLERANCE = 1e-3
#: floor of the residual variance, a fraction of the rows' mean square (exact data)
RESIDUAL_FLOOR = 1e-12


def filter_noise_gain(filt: CausalFilter, samples: int = 20000) -> float:
    """``sum_k h_k^2``: the variance of the filter's output under white noise of unit variance."""
    from scipy import signal

    impulse = np.zeros(samples)
    impulse[0] = 1.0
    h = signal.sosfilt(filt.sos, impulse)
    return float(np.sum(h**2))


class FirstMomentLS:
    """The estimator of the module docstring; an :class:`~ffadapt.control.identifying.Identifier`.

    Args:
        regressor: the robot's :class:`~ffadapt.dynamics.Regressor`.
        settings: :class:`~ffadapt.control.estimation.RLSSettings` with
            ``linear_rows="first-moment"``; used: ``control_period``, ``cutoff``, ``order``,
            ``forgetting``, ``prior_std``, ``momentum_prior_std`` (its angular half, for
            ``L``), ``update_period``, ``pose_delay``, ``noise_floor`` (relative floor of the
            residual covariance). The noise-model settings are not used: the weights are the
            residual's.
        x0: (p,) or (p+6,) the prior mean (the planned parameters; ``g0``, ``L`` default 0).

    Layout of the state: ``[x_hat (d), P (d*d), Gram (packed, :meth:`gram`), n, filter
    memory, poses, samples, failures, reweightings]``, ``d = p + 6``.
    """

    def __init__(self, regressor: Regressor, settings: RLSSettings, x0: np.ndarray) -> None:
        """Check sizes, build the prior, the row filter and the state layout."""
        if not isinstance(settings, RLSSettings):
            raise ConfigError(f"settings: expected RLSSettings, got {type(settings).__name__}")
        if settings.linear_rows != "first-moment":
            raise ConfigError(
                f"settings.linear_rows: {settings.linear_rows!r}, FirstMomentLS needs "
                "'first-moment'"
            )
        self.regressor = regressor
        self.rows = MomentumRegressor(regressor)
        self.settings = settings
        self.control_period = settings.control_period
        #: the first-moment rows need no torque
        self.uses_torque = False
        self.p = p = regressor.n_params
        self.d = d = p + 6
        x0 = np.asarray(x0, dtype=float)
        if x0.shape == (p,):
            x0 = np.concatenate([x0, np.zeros(6)])
        if x0.shape != (d,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0: shape {x0.shape} but expected ({p},) or ({d},), finite")
        self.x0 = x0
        if settings.prior_std is None:
            prior = np.tile(DEFAULT_PRIOR_STD, p // len(DEFAULT_PRIOR_STD))
        else:
            prior = np.asarray(settings.prior_std, dtype=float)
            if prior.shape != (p,):
                raise ConfigError(f"prior_std: {prior.size} entries, expected {p}")
        momentum_std = np.asarray(settings.momentum_prior_std, dtype=float)
        #: (d,) prior standard deviations of ``[a; g0; L]``
        self.prior_std = np.concatenate(
            [prior, np.full(3, FIRST_MOMENT_PRIOR_STD), momentum_std[3:]]
        )
        # channels: F (G0 3, G 3p), U (W0_ang 3, A_ang 3p), V (W0_lin 3, A_lin 3p), ones
        self.filter = CausalFilter(
            9 * (1 + p) + 1, settings.cutoff, 1.0 / settings.control_period, settings.order
        )
        #: the row filter's noise gain ``g`` of step 3
        self.noise_gain = filter_noise_gain(self.filter)
        self._m = m = d + 1  # columns of a row: x, then the right-hand side
        self._z = 9 * m
        # the Gram is stored packed: the upper triangle of the entries of z that are not
        # structurally zero (the first-moment rows have no inertia and no L columns, the
        # angular rows no g0 columns, the linear rows neither): 159 of 243, 12 720 numbers
        # instead of 59 049, which the controller's state carries and copies every sample
        cols: list[list[int]] = []
        fm = [10 * b + i for b in range(p // 10) for i in range(4)]
        for r in range(3):
            cols.append([*fm, p + r, m - 1])
        for r in range(3):
            cols.append([*range(p), p + 3 + r, m - 1])
        for _ in range(3):
            cols.append([*range(p), m - 1])
        self._nz = np.array([r * m + c for r, row in enumerate(cols) for c in row])
        self._iu = np.triu_indices(self._nz.size)
        self._gram_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._delay = settings.pose_delay
        poses = 7 * self._delay + (1 if self._delay else 0)
        packed = self._iu[0].size
        edges = np.cumsum([d, d * d, packed, 1, self.filter.state_size, poses, 1, 1, 1])
        self._x = slice(0, edges[0])
        self._P = slice(edges[0], edges[1])
        self._G = slice(edges[1], edges[2])
        self._n = int(edges[2])
        self._zi = slice(edges[3], edges[4])
        self._poses = slice(int(edges[4]), int(edges[5]))
        self._samples = int(edges[5])
        self._failures = int(edges[6])
        self._reweightings = int(edges[7])
        self.state_size = int(edges[8])
        period = settings.update_period or settings.control_period
        self._update_every = round(period / settings.control_period)
        self._lam = float(settings.forgetting)
        #: the columns the first-moment rows have: each body's m and m c, g0, the right side
        self._first_moment_columns = np.r_[
            [10 * b + i for b in range(p // 10) for i in range(4)], p : p + 3, self._m - 1
        ]
        self._omega0 = self.prior_std**-2

    # ------------------------------------------------------------------ state
    def initial_state(self) -> np.ndarray:
        """The state before the first sample: the prior, an empty Gram, the filter at zero."""
        s = np.zeros(self.state_size)
        s[self._x] = self.x0
        s[self._P] = np.diag(self.prior_std**2).ravel()
        return s

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """(d,) the current estimate ``[a; g0; L]``."""
        return state[self._x]

    def covariance(self, state: np.ndarray) -> np.ndarray:
        """(d, d) the posterior covariance ``P`` of (S2) at the last update."""
        return state[self._P].reshape(self.d, self.d)

    def plausible(self, state: np.ndarray) -> bool:
        """Whether every uncertain body of the estimate has a positive mass (step 4)."""
        return bool(np.all(self.estimate(state)[: self.p : 10] > 0))

    def momentum(self, state: np.ndarray) -> np.ndarray:
        """(6,) the estimated world momentum ``[0; L]`` (the linear momentum taken as zero)."""
        return np.concatenate([np.zeros(3), self.estimate(state)[self.p + 3 :]])

    def refreshed(self, state: np.ndarray) -> bool:
        """Whether the sample that made ``state`` added to the Gram (and re-solved)."""
        return bool((int(state[self._samples]) - 1) % self._update_every == 0)

    def failures(self, state: np.ndarray) -> int:
        """Updates skipped because a factorisation failed (the estimate then held)."""
        return int(state[self._failures])

    def centre_of_mass(self, x: np.ndarray) -> np.ndarray:
        """(3,) ``c = g0 / M(a)`` of the estimate ``x`` (the world origin while ``M <= 0``)."""
        mass = self.rows.known_mass + float(np.sum(x[: self.p : 10]))
        if not (math.isfinite(mass) and mass > 0):
            return np.zeros(3)
        return x[self.p : self.p + 3] / mass

    def gram(self, state: np.ndarray) -> np.ndarray:
        """(9, d+1, 9, d+1) the Gram of step 1: ``[m, :, n, :]`` is ``sum z_m z_n^T``.

        Unpacked from the state (the last unpacking is kept while the packed entries are the
        same: a solve reads it several times).
        """
        packed = state[self._G]
        cache = self._gram_cache
        if cache is not None and np.array_equal(cache[0], packed):
            return cache[1]
        flat = np.zeros((self._z, self._z))
        i, j = self._nz[self._iu[0]], self._nz[self._iu[1]]
        flat[i, j] = packed
        flat[j, i] = packed
        full = flat.reshape(9, self._m, 9, self._m)
        self._gram_cache = (packed.copy(), full)
        return full

    # ------------------------------------------------------------------ the rows
    def raw_rows(self, q: np.ndarray, v: np.ndarray, update: bool = True) -> np.ndarray:
        """The unfiltered channels of step 1 at the (pose-delayed) state ``(q, v)``."""
        W, A = self.rows.rows(q, v, frame="world", update=update)
        G0, G = self.rows.first_moment_rows(q)
        return np.concatenate([G0, G.ravel(), W[3:], A[3:].ravel(), W[:3], A[:3].ravel(), [1.0]])

    def stacked(self, u_f: np.ndarray) -> np.ndarray:
        """(9, d+1) the filtered rows ``[F; U; V]`` with their right-hand sides (step 1)."""
        p, m = self.p, self._m
        s = u_f[-1]
        Z = np.zeros((9, m))
        for g in range(3):  # F, U, V: (W0 3, A 3p) each
            block = u_f[g * 3 * (1 + p) : (g + 1) * 3 * (1 + p)]
            Z[3 * g : 3 * g + 3, :p] = block[3:].reshape(3, p)
            Z[3 * g : 3 * g + 3, -1] = -block[:3]
        Z[0:3, p : p + 3] = -s * np.eye(3)  # g0 in the first-moment rows
        Z[3:6, p + 3 : p + 6] = -s * np.eye(3)  # L in the angular rows
        return Z

    # ------------------------------------------------------------------ one sample
    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        state: np.ndarray,
        *,
        tau: np.ndarray | None = None,
        update: bool = True,
    ) -> np.ndarray:
        """The state after the sample ``(q, v)`` (steps 1-3 of the module docstring).

        Args:
            q: (7+n,) the measured inverted-chain configuration.
            v: (6+n,) the measured inverted-chain velocity.
            state: the state before the sample (not modified).
            tau: not used.
            update: evaluate the regressor at ``(q, v)``; False reuses the last update at this
                ``q`` (ignored when the pose is delayed: the rows are then at another pose).
        """
        new = np.array(state, dtype=float, copy=True)
        if self._delay:
            q, new[self._poses] = delayed_pose(q, state[self._poses], self._delay)
            update = True
        u_f, new[self._zi] = self.filter.step(self.raw_rows(q, v, update), state[self._zi])
        k = int(state[self._samples])
        new[self._samples] = k + 1
        if k % self._update_every:
            return new
        z = self.stacked(u_f).ravel()[self._nz]
        G = new[self._G]
        if self._lam < 1.0:
            G *= self._lam
            new[self._n] *= self._lam
        G += self._update_every * (z[self._iu[0]] * z[self._iu[1]])
        new[self._n] += self._update_every
        solved = self.solve(new)
        if solved is None:
            new[self._failures] += 1.0
            return new
        new[self._x], P, reweightings = solved
        new[self._P] = P.ravel()
        new[self._reweightings] += reweightings
        return new

    # ------------------------------------------------------------------ the solve
    def mass_functional(self) -> np.ndarray:
        """(d+1,) ``m`` with ``m . [x; -1] = M(a)``, the system's total mass."""
        m = np.zeros(self._m)
        m[: self.p : 10] = 1.0
        m[-1] = -self.rows.known_mass
        return m

    def moments(self, state: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(9, 9) ``Q_mn = [x; -1]^T G_mn [x; -1]``: the rows' residual moments at ``x``."""
        xt = np.append(x, -1.0)
        return np.einsum("a,manb,b->mn", xt, self.gram(state), xt)

    def residual_covariances(
        self, Q: np.ndarray, c: np.ndarray, n: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(3, 3) twice: the filtered first-moment and angular rows' mean residual covariance.

        From the moments ``Q`` at an estimate, the angular rows about ``c``, ``n`` samples.
        """
        K = np.hstack([np.eye(3), -pin.skew(c)])
        n = max(n, 1.0)
        return Q[:3, :3] / n, (K @ Q[3:, 3:] @ K.T) / n

    def translation_noise(self, state: np.ndarray) -> float:
        """``lambda`` of step 3: the least sum of squares of the first-moment rows over ``M^2``.

        ``min over [x; -1] of [x; -1]^T N_F [x; -1] / M(a)^2`` is ``1 / (m^T N_F^-1 m)`` on the
        rows' own columns (each body's ``m`` and ``m c``, ``g0``, the right-hand side); 0 while
        ``N_F`` is singular there.
        """
        G = self.gram(state)
        N_F = G[0, :, 0, :] + G[1, :, 1, :] + G[2, :, 2, :]
        cols = self._first_moment_columns
        m = self.mass_functional()[cols]
        try:
            L = np.linalg.cholesky(N_F[np.ix_(cols, cols)])
        except np.linalg.LinAlgError:
            return 0.0
        u = np.linalg.solve(L, m)
        value = float(u @ u)
        return 1.0 / value if value > 0 and math.isfinite(value) else 0.0

    def normal_equations(self, state: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(d+1, d+1) step 3's weighted, compensated ``sum (K z)^T W (K z)`` at the estimate."""
        Q = self.moments(state, x)
        c = self.centre_of_mass(x)
        n = max(float(state[self._n]), 1.0)
        S_F, S_A = self.residual_covariances(Q, c, n)
        G = self.gram(state)
        # the floor: RESIDUAL_FLOOR of the rows' own mean square (exact data leave round-off)
        y2 = np.array([G[m, -1, m, -1] for m in range(6)]) / n
        floor_F = RESIDUAL_FLOOR * float(y2[:3].mean()) + 1e-300
        floor_A = RESIDUAL_FLOOR * float(y2[3:].mean()) + 1e-300
        w_F = self.noise_gain / (float(np.trace(S_F)) / 3.0 + floor_F)
        S_A = 0.5 * (S_A + S_A.T) + floor_A * np.eye(3)
        W_A = self.settings.angular_information * self.noise_gain * np.linalg.inv(S_A)
        N_F = G[0, :, 0, :] + G[1, :, 1, :] + G[2, :, 2, :]
        m = self.mass_functional()
        K = np.hstack([np.eye(3), -pin.skew(c)])
        N_A = np.einsum("mn,manb->ab", K.T @ W_A @ K, G[3:, :, 3:, :])
        N = w_F * (N_F - self.translation_noise(state) * np.outer(m, m)) + N_A
        return self.residual_dof(n) * N

    def residual_dof(self, n: float) -> float:
        """``1 - d / r``: the residual variance's degrees of freedom per row (0 until ``r > d``).

        ``r = 6 n g`` is the number of independent rows that ``n`` filtered samples hold under
        the white-residual model of step 3 (``g`` the filter's noise gain); a residual of
        ``r`` rows fitted by ``d`` unknowns has ``r - d`` degrees of freedom, so the mean
        square underestimates the variance by ``1 - d / r`` — and says nothing while ``r <=
        d`` (the first ~2 s at 1 Hz and 1 kHz), when the rows are given no weight.
        """
        r = 6.0 * n * self.noise_gain
        return max(0.0, 1.0 - self.d / r) if r > 0 else 0.0

    def solve(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, int] | None:
        """(S2) from the state's Gram: ``(x, P, reweightings)``, or None if it failed."""
        x = state[self._x].copy()
        out = None
        for it in range(1, MAX_REWEIGHTINGS + 1):
            try:
                x_new, P = self._posterior(self.normal_equations(state, x))
            except (np.linalg.LinAlgError, ValueError):
                return out
            if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(P))):
                return out
            change = float(np.max(np.abs(x_new - x) / self.prior_std))
            x, out = x_new, (x_new, P, it)
            if change < REWEIGHT_TOLERANCE:
                break
        return out

    def _posterior(self, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solve (S2) with the nuisance ``[g0; L]`` eliminated first (Schur complement)."""
        p, d = self.p, self.d
        o0, x0 = self._omega0, self.x0
        A = N[:d, :d] + np.diag(o0)
        b = N[:d, d] + o0 * x0
        A = 0.5 * (A + A.T)
        Aaa, Aan, Ann = A[:p, :p], A[:p, p:], A[p:, p:]
        Ann_inv = np.linalg.inv(Ann)
        S = Aaa - Aan @ Ann_inv @ Aan.T
        rhs = b[:p] - Aan @ (Ann_inv @ b[p:])
        D = self.prior_std[:p]
        L = np.linalg.cholesky(0.5 * (S + S.T) * np.outer(D, D))  # prior-scaled
        Linv = np.linalg.inv(L)
        S_inv = D[:, None] * (Linv.T @ Linv) * D[None, :]
        a = S_inv @ rhs
        n = Ann_inv @ (b[p:] - Aan.T @ a)
        C = -S_inv @ Aan @ Ann_inv  # cov(a, n)
        P = np.empty((d, d))
        P[:p, :p] = S_inv
        P[:p, p:] = C
        P[p:, :p] = C.T
        P[p:, p:] = Ann_inv + Ann_inv @ Aan.T @ S_inv @ Aan @ Ann_inv
        return np.concatenate([a, n]), 0.5 * (P + P.T)
