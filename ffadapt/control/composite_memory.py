"""A composite law with memory: (13) plus the least squares of every first-moment row so far.

The composite law of :mod:`ffadapt.control.composite` adds to (13) the prediction error of
the momentum rows *of the current instant*, which on a servicer's sensors carry the vision's
linear-velocity noise (docs/studies.md). This law takes instead the first-moment rows of
:mod:`ffadapt.control.first_moment`, all of them:
:class:`~ffadapt.control.first_moment.FirstMomentLS` keeps their Gram, from which the normal
equations ``[N, b]`` of all the rows so far (about the centre of mass of the identifier's
estimate, weighted by its residual, the pose's errors in variables removed) are a
contraction. With the nuisance ``n = [g0; L]`` eliminated (the rows' least squares over
them, for the current ``a``)::

    N_s = N_aa - N_an N_nn^-1 N_na,    b_s = b_a - N_an N_nn^-1 b_n                    (K1)
    a_hat_dot = Γ⁻¹ (Y^T s + Z^T s_q) - K (N_s a_hat - b_s),
    K = ν Γ^-1/2 (Ñ + ε I)^-1 Γ^-1/2,    Ñ = Γ^-1/2 N_s Γ^-1/2                          (K2)

In the coordinates ``z = Γ^1/2 ã`` the memory term is ``-ν Ñ (Ñ + ε I)^-1 z``: every direction
the rows determine (an eigenvalue of ``Ñ`` well above ``ε``) is pulled towards their
least-squares solution at the rate ``ν`` [1/s] (``rate``) whatever its gain in ``Γ⁻¹`` — a
plain gradient ``Γ⁻¹ N_s`` would leave the directions of small gain, which span seven
decades (docs/studies.md), where they start — and the others hardly
(``ε = epsilon lambda_max(Ñ)``). ``M = K N_s`` and ``m = K b_s`` are refreshed every
``update_period`` (the Gram's own period) and held in between; ``a_hat`` moves every sample.

Lyapunov argument. With exact measurements every row holds at the truth ``x = [a; n]``, about
any point and under any weight, so ``N [x; -1] = 0``, hence ``N_s a = b_s``: the memory term
is ``-K N_s (a_hat - a) = K N_s ã``. With the paper's ``V = 1/2 s_full^T H s_full +
1/2 ã^T Γ ã`` the exact reading gives::

    V_dot = -s^T Λ s - s_q^T Λ_q s_q - ν z^T Ñ (Ñ + ε I)^-1 z <= 0                     (K3)

since ``Ñ (Ñ + ε I)^-1`` is positive semi-definite (``Ñ`` and ``N_s`` are: a Schur complement
of the rows' normal matrix, which the errors-in-variables term keeps positive semi-definite
— it subtracts the least ratio, see
:meth:`~ffadapt.control.first_moment.FirstMomentLS.translation_noise`). Holding
``(M, m)`` between refreshes keeps ``M a = m`` for the held pair, so (K3) holds at
every instant; the rows' weights, the centre of mass about which they are taken and their
refresh do not enter (``M`` is formed from ``Ñ``'s eigenvalues, clipped at zero, so that
``Γ M`` stays positive semi-definite whatever the round-off). ``V`` is the paper's, which
the simulator records (``lyapunov``).
With noisy measurements neither identity is exact. Physical consistency
(``projection=True``): each sample's step is projected onto the consistent set in the metric
``Γ``, which never raises ``1/2 ã^T Γ ã`` (as for :mod:`ffadapt.control.composite`).

Sampled mode only, at the identifier's control period.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..dynamics.consistency import project_consistent
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import check_flag
from .adaptive import AdaptiveController
from .compiled import CompiledTorqueLaw, torque_law_for
from .controller import ControlOutput
from .estimation import RLSSettings
from .first_moment import FirstMomentLS
from .gains import Gains
from .signals import Measurement, Reference

#: default rate of the memory term in the directions the rows determine [1/s]
DEFAULT_MEMORY_RATE = 1.0
#: default ``epsilon`` of (K2): directions determined less than this fraction of the best
DEFAULT_EPSILON = 1e-10


class MemoryCompositeController(AdaptiveController):
    """The paper's exact reading with the memory term (K2) of the first-moment rows.

    Args:
        robot, gains, a_hat0: as :class:`~ffadapt.control.AdaptiveController`.
        settings: the rows' :class:`~ffadapt.control.estimation.RLSSettings`
            (``linear_rows="first-moment"``; :class:`~ffadapt.control.first_moment.FirstMomentLS`).
        rate: ``ν`` [1/s] of (K2), positive and below ``1 / control_period``.
        epsilon: ``epsilon`` of (K2), in (0, 1).
        projection: project each step onto the consistent set in the metric ``Γ``.
        torque_law_backend: who evaluates the exact reading's torque and update (13) each
            sample: ``"python"`` (this class's parent, the specification), ``"compiled"``
            (the core's copy, :class:`~ffadapt.control.compiled.CompiledTorqueLaw`: the same
            numbers to round-off at about a tenth of the cost) or ``"auto"`` (compiled where
            the core is built).
        **kwargs: the other options of :class:`~ffadapt.control.AdaptiveController`
            (``reading`` must be ``"exact"``).

    State: ``[a_hat (p), phidot_r (n), identifier state, M (p*p), m (p)]``
    (:meth:`memory_terms`).
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        settings: RLSSettings,
        rate: float = DEFAULT_MEMORY_RATE,
        epsilon: float = DEFAULT_EPSILON,
        projection: bool = True,
        torque_law_backend: str = "auto",
        **kwargs: Any,
    ) -> None:
        """Build the law, the identifier on its regressor, and lay out the state."""
        if kwargs.get("reading", "exact") != "exact":
            raise ConfigError("reading: the composite law extends the exact reading only")
        super().__init__(robot, gains, a_hat0, **kwargs)
        period = settings.control_period
        if not (isinstance(rate, (int, float)) and np.isfinite(rate) and 0 < rate * period < 1):
            raise ConfigError(f"rate: {rate!r} 1/s must be positive and below 1 / control_period")
        if not (isinstance(epsilon, (int, float)) and 0 < epsilon < 1):
            raise ConfigError(f"epsilon: {epsilon!r} must be in (0, 1)")
        self.rate, self.epsilon = float(rate), float(epsilon)
        self.projection = check_flag(projection, "projection")
        self.identifier = FirstMomentLS(self.regressor, settings, self.a_hat0)
        self.settings = settings
        self.control_period = settings.control_period
        p = self.p
        law = self.law_state_size
        self._est = slice(law, law + self.identifier.state_size)
        self._M = slice(self._est.stop, self._est.stop + p * p)
        self._m = slice(self._M.stop, self._M.stop + p)
        self._size = self._m.stop
        self._Gamma_inv = np.asarray(self.gains.Gamma_inv, dtype=float)
        # Γ^-1/2 for the rate: Γ⁻¹ is symmetric positive definite
        w, U = np.linalg.eigh(0.5 * (self._Gamma_inv + self._Gamma_inv.T))
        self._Gamma_inv_half = (U * np.sqrt(w)) @ U.T
        self._Gamma_half = (U / np.sqrt(w)) @ U.T
        law_backend = torque_law_for(self, torque_law_backend)
        self._compiled_law = law_backend if isinstance(law_backend, CompiledTorqueLaw) else None

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        """The exact reading's ``p + n``, the identifier's state, ``N_s``, ``b_s``, ``ρ``."""
        return self._size

    def identified_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the rows' own least-squares estimate (the identifier's, with its prior)."""
        return self.identifier.estimate(state[self._est])[: self.p]

    def momentum_estimate(self, state: np.ndarray) -> np.ndarray:
        """(6,) the identifier's world momentum ``[0; L]``."""
        return self.identifier.momentum(state[self._est])

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The exact reading's initial state, the identifier's prior, no memory term yet."""
        x = np.zeros(self._size)
        x[: self.law_state_size] = super().initial_state(measurement, reference)
        x[self._est] = self.identifier.initial_state()
        return x

    def memory_terms(self, est: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``(M, m) = (K N_s, K b_s)`` of (K1)-(K2) from the identifier's state, or None.

        The memory term is ``M a_hat - m``. ``M`` is formed from the eigenvalues of ``Ñ``
        (``Γ^-1/2 U diag(ν λ / (λ + ε)) U^T Γ^1/2``, rates in ``[0, ν]`` whatever the rows'
        scale), so that an ill-conditioned ``N_s`` cannot make the step unstable. The rows
        are taken about the identifier's centre of mass and weighted by its residual (any
        point and weight keep (K3); the law's own estimate would let a small total mass put
        the point far away). None while the rows give nothing to solve (no rows yet, a
        nuisance block that cannot be inverted, a result that is not finite): the held term
        stays.
        """
        ident, p = self.identifier, self.p
        N = ident.normal_equations(est, ident.estimate(est))
        d = ident.d
        A, b = 0.5 * (N[:d, :d] + N[:d, :d].T), N[:d, d]
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))) or not np.any(A):
            return None
        # equilibrated (unit diagonal) before the elimination: the nuisance's information
        # exceeds the parameters' by up to ~1e13, and unscaled the cancellation in the Schur
        # complement left inconsistencies between N_s and b_s that the memory term amplified
        D = np.sqrt(np.where(np.diag(A) > 0, np.diag(A), 1.0))
        As, bs = A / np.outer(D, D), b / D
        try:
            L = np.linalg.cholesky(As[p:, p:])
        except np.linalg.LinAlgError:
            return None
        W = np.linalg.solve(L, np.column_stack([As[p:, :p], bs[p:]]))
        Ns = As[:p, :p] - W[:, :p].T @ W[:, :p]
        N_s = Ns * np.outer(D[:p], D[:p])
        b_s = (bs[:p] - W[:, :p].T @ W[:, p]) * D[:p]
        G, G_inv = self._Gamma_inv_half, self._Gamma_half
        lam, U = np.linalg.eigh(G @ (0.5 * (N_s + N_s.T)) @ G)
        lam = np.maximum(lam, 0.0)
        if not (np.all(np.isfinite(lam)) and lam[-1] > 0):
            return None
        denom = lam + self.epsilon * lam[-1]
        M = G @ (U * (self.rate * lam / denom)) @ U.T @ G_inv
        m = G @ (U * (self.rate / denom)) @ (U.T @ (G @ b_s))
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(m))):
            return None
        return M, m

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """The exact reading's torque; the rates of (K2), ``phidot_r``, the identifier's state.

        Raises:
            ConfigError: ``state`` has the wrong size.
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size,):
            raise ConfigError(f"state: shape {state.shape} but expected ({self._size},)")
        p, dt = self.p, self.control_period
        law = self.law_state_size
        if self._compiled_law is None:
            out = super().compute(measurement, reference, state[:law])
        else:
            out = self._compiled_law.compute(measurement, reference, state[:law])
        new = state.copy()
        new[:law] = state[:law] + dt * out.state_derivative
        ident = self.identifier
        # the Python law has updated the shared regressor at this (q, v); the core's has not
        update = self._compiled_law is not None
        est = ident.step(measurement.q, measurement.v, state[self._est], update=update)
        new[self._est] = est
        if ident.refreshed(est):  # the Gram moved: refresh the held memory term
            terms = self.memory_terms(est)
            if terms is not None:
                new[self._M], new[self._m] = terms[0].ravel(), terms[1]
        if self.adapt:
            a_hat = state[:p]
            memory = new[self._M].reshape(p, p) @ a_hat - new[self._m]
            step = new[:p] - dt * memory
            if self.projection:
                try:
                    proj = project_consistent(step, self._Gamma, n_bodies=p // 10)
                    step = proj.x
                except ConfigError:  # the projection failed: hold the (consistent) estimate
                    step = a_hat
            new[:p] = step
        else:
            new[:p] = state[:p]
        return ControlOutput(
            tau=out.tau,
            state_derivative=(new - state) / dt,
            reference_velocity=out.reference_velocity,
            a_hat=out.a_hat,
        )
