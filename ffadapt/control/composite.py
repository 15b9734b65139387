"""A composite adaptive law: the paper's update (13) plus the momentum prediction error.

Slotine and Li's composite adaptation ("Composite adaptive control of robot manipulators",
Automatica 25(4), 1989) drives the estimate with the tracking errors *and* the prediction
error of a linear-in-parameters equation; here that equation is the momentum's
(:mod:`ffadapt.dynamics.momentum`), filtered: with the rows ``W0``, ``A`` evaluated on the
measured state and low-pass filtered (a continuous-time Butterworth whose state the
controller integrates with the plant, :func:`ffadapt.control.filters.continuous_state_space`),
and ``s_k`` the filter's response to a constant 1 (its state starts at zero),::

    e_p = W0_f + A_f a_hat - s_k L_hat                                              (C1)

with ``L_hat`` the momentum: zero, a known constant, or estimated (``h_hat``, world frame,
six more unknowns). The update (the paper's exact reading, eqs. 9-14, for the rest)::

    a_hat_dot = Γ⁻¹ (Y^T s + Z^T s_q) - Γ⁻¹ A_f^T R e_p                             (C2)
    h_hat_dot = Γ_h⁻¹ s_k R e_p                         (momentum estimated)

Lyapunov argument. With ``ã = a - a_hat``, ``h̃ = h - h_hat`` and exact measurements, the
filtered rows satisfy ``W0_f + A_f a - s_k h = 0`` exactly (a linear filter from rest applied
to a relation that holds at every instant), so ``e_p = -A_f ã + s_k h̃``. Take::

    V = 1/2 s_full^T H s_full + 1/2 ã^T Γ ã (+ 1/2 h̃^T Γ_h h̃)                       (C3)

The exact reading gives ``d/dt (1/2 s_full^T H s_full) = -s^T Λ s - s_q^T Λ_q s_q +
s_full^T [Y; Z] ã`` (DLS damping aside); that step uses only ``H vdot + C v = [0; τ]``
(no external wrench), not the value of the momentum. The parameter terms give
``-ã^T (Y^T s + Z^T s_q) + (A_f ã - s_k h̃)^T R e_p``, so::

    V_dot = -s^T Λ s - s_q^T Λ_q s_q - e_p^T R e_p <= 0                              (C4)

for any ``R(t) >= 0`` (its variation does not enter). What changes:

* momentum **known** (zero or a constant): (C3) without the ``h̃`` term, which is the ``V``
  the simulator records (``lyapunov``); (C4) holds as written;
* momentum **unknown and estimated**: (C4) holds for the extended ``V`` (C3), which the
  simulator records (with the true momentum of the start in ``h̃``); a momentum that is wrongly
  taken as zero gives ``e_p = -A_f ã + s_k h`` and the term ``-(A_f ã)^T R s_k h`` of unknown sign:
  the law then has no guarantee, and it biases ``a_hat`` towards explaining ``h`` by parameters;
* rows **filtered**: nothing, as long as ``A`` and ``W0`` are filtered alike and the filter
  starts from rest: (C1) is then exactly linear in ``ã``. With noisy measurements neither
  identity is exact (the paper's law's own bias, and the errors-in-variables of ``A_f``);
* **physical consistency** (``projection=True``, sampled mode): each sample's step is
  projected onto the consistent set in the metric ``Γ``,
  ``a_hat+ = Pi_Γ(a_hat + Δ a_hat_dot)`` (:func:`ffadapt.dynamics.consistency.project_consistent`).
  Since the truth is consistent and ``Pi_Γ`` is non-expansive in ``Γ``, the projection never
  raises ``1/2 ã^T Γ ã``; the argument is that of the discrete step, whose own ``O(Δ)``
  terms (and the zero-order hold of the torque) already make the sampled ``V`` only
  approximately monotone.

Least-squares gain (``gain="least-squares"``; Slotine and Li 1989, the composite law with
a time-varying gain). The paper's ``Γ⁻¹`` spans seven decades in scaled coordinates, so
a constant gain leaves the slow directions where they start whatever ``R``; replacing
``Γ⁻¹`` by ``P(t) = Omega(t)^-1`` with::

    Omega_dot = Φ^T R Φ - λ_f (Omega - Omega_0),   Omega(0) = Omega_0 = Γ_x       (C5)

(``Φ = [A_f, -s_k I]``, ``x = [a; h]``, ``λ_f >= 0`` a forgetting rate towards the initial
gain) and ``x_hat_dot = P ([Y; Z]^T s_full; 0) - P Φ^T R e_p`` gives, with
``V = 1/2 s_full^T H s_full + 1/2 x̃^T Omega x̃``::

    V_dot = -s^T Λ s - s_q^T Λ_q s_q - 1/2 e_p^T R e_p - 1/2 λ_f x̃^T (Omega - Omega_0) x̃ <= 0

(the ``1/2 x̃^T Omega_dot x̃ = 1/2 e_p^T R e_p`` term eats half of the momentum term;
``Omega >= Omega_0`` keeps the last term negative). The simulator records this ``V`` as
``lyapunov`` (:meth:`CompositeAdaptiveController.lyapunov_weight` gives it ``Omega``).
With the noise model, ``R0 = S_k^-1 / Δ`` (``S_k`` the rows' noise covariance, R2 of
:mod:`ffadapt.control.estimation`): ``Omega`` then accumulates the information of the
recursive estimator, one sample per control period, and ``P`` is its posterior
covariance with ``Γ⁻¹`` as the prior's (while the normalisation below is inactive).

``R``: ``R_k = R0 / (1 + lambda_max(Γ_x⁻¹ Φ^T R0 Φ) / ν)``, ``Φ = [A_f, -s_k I]``, ``Γ_x`` the
extended gain: a normalised gradient whose fastest rate ``Γ_x⁻¹ Φ^T R_k Φ`` stays below
``ν`` [1/s] (``rate_limit``), so that the explicit step of a sampled controller stays stable
whatever ``R0`` (for ``ν`` below ~ 0.5 / Δ); in the least-squares mode ``Γ_x⁻¹`` is ``P``.
``R0`` weighs the six components: a constant (default ``I``, the composite term then set by
``ν`` alone) or the noise model's ``S_k^-1 / Δ`` (``velocity_std``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ..dynamics.consistency import project_consistent
from ..dynamics.momentum import MomentumRegressor
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import check_flag
from .adaptive import AdaptiveController
from .controller import ControlOutput
from .estimation import momentum_noise_covariance
from .filters import DEFAULT_CUTOFF, DEFAULT_ORDER, check_filter, continuous_state_space
from .gains import Gains
from .signals import Measurement, Reference

#: how the momentum enters (C1)
MOMENTUM_MODES = ("zero", "known", "estimate")
#: the adaptation gains: the constant Γ⁻¹ of (C2), or the least-squares P(t) of (C5)
GAIN_MODES = ("constant", "least-squares")
#: default largest rate of the composite term [1/s]
DEFAULT_RATE_LIMIT = 100.0


class CompositeAdaptiveController(AdaptiveController):
    """The paper's exact reading with the composite update (C2), or (C5) with a least-squares gain.

    Args:
        robot, gains, a_hat0: as :class:`~ffadapt.control.AdaptiveController`
            (``gains.Gamma_inv`` is the constant gain, or the initial ``P`` of (C5)).
        gain: :data:`GAIN_MODES`.
        R0: (6, 6) symmetric positive semi-definite weight, or a scalar (times I); ignored
            when ``velocity_std`` is given.
        velocity_std: (6+n,) the measured velocity's noise for ``R0 = S_k^-1 / Δ`` (needs
            ``control_period``), or None.
        rate_limit: ``ν`` [1/s] of the normalisation (module docstring); None: ``R = R0``.
        rate_norm: ``"max"`` (the largest eigenvalue of ``Γ_x⁻¹ Φ^T R0 Φ``) or ``"trace"``
            (its trace, up to six times larger: a slower law).
        forgetting_rate: ``λ_f`` [1/s] of (C5), >= 0.
        cutoff, order: the row filter [Hz].
        momentum: ``"zero"``, ``"known"`` (then ``h0`` is the world momentum) or
            ``"estimate"``.
        h0: (6,) the known world momentum, or the initial estimate when estimated.
        Gamma_h_inv: (6, 6) or scalar, ``Γ_h⁻¹`` of the momentum estimate.
        projection: project each step onto the consistent set in the metric of the
            parameter term of ``V`` (Γ, or ``Omega``); needs ``control_period`` and sampled mode.
        control_period: Δ [s] of sampled mode.
        **kwargs: the other options of :class:`~ffadapt.control.AdaptiveController`
            (``reading`` must be ``"exact"``).

    State: ``[a_hat (p), phidot_r (n), filter (order x channels), h_hat (6) if estimated,
    Omega (d x d) in the least-squares mode]``, ``d = p (+ 6)``.
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        gain: str = "constant",
        R0: float | np.ndarray = 1.0,
        velocity_std: np.ndarray | None = None,
        rate_limit: float | None = DEFAULT_RATE_LIMIT,
        rate_norm: str = "max",
        forgetting_rate: float = 0.0,
        cutoff: float = DEFAULT_CUTOFF,
        order: int = DEFAULT_ORDER,
        momentum: str = "zero",
        h0: np.ndarray | None = None,
        Gamma_h_inv: float | np.ndarray = 10.0,
        projection: bool = False,
        control_period: float | None = None,
        **kwargs: Any,
    ) -> None:
        """Check the composite settings, build the filter and lay out the state."""
        if kwargs.get("reading", "exact") != "exact":
            raise ConfigError("reading: the composite law extends the exact reading only")
        super().__init__(robot, gains, a_hat0, **kwargs)
        if gain not in GAIN_MODES:
            raise ConfigError(f"gain: {gain!r} is not one of {GAIN_MODES}")
        if momentum not in MOMENTUM_MODES:
            raise ConfigError(f"momentum: {momentum!r} is not one of {MOMENTUM_MODES}")
        self.gain = gain
        self.momentum = momentum
        self.R0 = self._weight(R0, "R0", allow_zero=True)
        if rate_limit is not None and not (np.isfinite(rate_limit) and rate_limit > 0):
            raise ConfigError(f"rate_limit: {rate_limit!r} must be positive or None")
        self.rate_limit = None if rate_limit is None else float(rate_limit)
        if rate_norm not in ("max", "trace"):
            raise ConfigError(f"rate_norm: {rate_norm!r} is not 'max' or 'trace'")
        self.rate_norm = rate_norm
        if not (np.isfinite(forgetting_rate) and forgetting_rate >= 0):
            raise ConfigError(f"forgetting_rate: {forgetting_rate!r} must be >= 0")
        self.forgetting_rate = float(forgetting_rate)
        check_filter(cutoff, None, order)
        self.cutoff, self.order = float(cutoff), int(order)
        self.Gamma_h_inv = self._weight(Gamma_h_inv, "Gamma_h_inv", allow_zero=False)
        h = np.zeros(6) if h0 is None else np.asarray(h0, dtype=float)
        if h.shape != (6,) or not np.all(np.isfinite(h)):
            raise ConfigError(f"h0: shape {h.shape} but expected 6 finite numbers")
        self.h0 = h
        if control_period is not None and not (np.isfinite(control_period) and control_period > 0):
            raise ConfigError(f"control_period: {control_period!r} s must be positive")
        self.control_period = None if control_period is None else float(control_period)
        self.projection = check_flag(projection, "projection")
        if self.projection and self.control_period is None:
            raise ConfigError("control_period: the projection needs the sampled period")
        self.velocity_var: np.ndarray | None = None
        if velocity_std is not None:
            std = np.asarray(velocity_std, dtype=float)
            if std.shape != (6 + self.n,) or not np.all(np.isfinite(std) & (std >= 0)):
                raise ConfigError(f"velocity_std: expected {6 + self.n} numbers >= 0")
            if self.control_period is None:
                raise ConfigError("control_period: the noise model R0 = S^-1 / Δ needs it")
            self.velocity_var = std**2
        self.rows = MomentumRegressor(self.regressor)
        self.frame = "root" if momentum == "zero" else "world"
        self._Af, self._Bf, self._Cf, _ = continuous_state_space(cutoff, order)
        self.channels = 6 * (1 + self.p) + 1  # W0, A, and the constant 1
        self.d = self.p + (6 if momentum == "estimate" else 0)
        self._law = self.law_state_size
        self._z = slice(self._law, self._law + self.order * self.channels)
        self._h = slice(self._z.stop, self._z.stop + (6 if momentum == "estimate" else 0))
        n_omega = self.d * self.d if gain == "least-squares" else 0
        self._Om = slice(self._h.stop, self._h.stop + n_omega)
        self._size = self._Om.stop
        # the extended constant gain Γ_x⁻¹ = blockdiag(Γ⁻¹, Γ_h⁻¹) and its inverse Omega_0
        self._Gx_inv = np.zeros((self.d, self.d))
        self._Gx_inv[: self.p, : self.p] = self.gains.Gamma_inv
        if momentum == "estimate":
            self._Gx_inv[self.p :, self.p :] = self.Gamma_h_inv
        self._Omega0 = np.linalg.inv(self._Gx_inv)

    @staticmethod
    def _weight(W: float | np.ndarray, name: str, *, allow_zero: bool) -> np.ndarray:
        W = np.asarray(W, dtype=float)
        if W.ndim == 0:
            W = float(W) * np.eye(6)
        if W.shape != (6, 6) or not np.all(np.isfinite(W)) or not np.allclose(W, W.T):
            raise ConfigError(f"{name}: expected a scalar or a symmetric (6, 6) matrix")
        low = np.linalg.eigvalsh(W)[0]
        if low < 0 or (not allow_zero and low <= 0):
            raise ConfigError(f"{name}: not positive {'semi-' if allow_zero else ''}definite")
        return W

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        """The exact reading's ``p + n``, then the filter, ``h_hat`` and ``Omega`` (class doc)."""
        return self._size

    def momentum_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """(6,) ``h_hat`` when the momentum is estimated, else None."""
        return state[self._h] if self.momentum == "estimate" else None

    def lyapunov_weight(self, state: np.ndarray) -> np.ndarray:
        """(d, d) :meth:`gain_matrix`: the certified V of (C3) or (C5), ``h̃`` included."""
        return self.gain_matrix(state)

    def gain_matrix(self, state: np.ndarray) -> np.ndarray:
        """(d, d) the weight of the parameter term of ``V``: ``Γ_x`` (constant) or ``Omega``."""
        if self.gain == "least-squares":
            return state[self._Om].reshape(self.d, self.d)
        return self._Omega0

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The exact reading's initial state, the filter at zero, ``h_hat = h0``, ``Omega_0``."""
        x = np.zeros(self._size)
        x[: self._law] = super().initial_state(measurement, reference)
        if self.momentum == "estimate":
            x[self._h] = self.h0
        if self.gain == "least-squares":
            x[self._Om] = self._Omega0.ravel()
        return x

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """The exact reading's torque; the rates of (C2) or (C5), of ``phidot_r`` and of the filter.

        Raises:
            ConfigError: ``state`` has the wrong size.
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size,):
            raise ConfigError(f"state: shape {state.shape} but expected ({self._size},)")
        out = self._base_compute(measurement, reference, state[: self._law])
        p, d = self.p, self.d
        terms = self._composite_terms(measurement, state)
        dstate = np.zeros(self._size)
        dstate[: self._law] = out.state_derivative
        dstate[self._z] = terms["z_dot"]
        if self.adapt:
            grad = terms["Phi"].T @ terms["Re_p"]  # Φ^T R e_p (d,)
            if self.gain == "constant":
                dstate[:p] -= self.gains.Gamma_inv @ grad[:p]
                if self.momentum == "estimate":
                    dstate[self._h] = -self.Gamma_h_inv @ grad[p:]
            else:
                # x_hat_dot = P ([Y; Z]^T s_full; 0) - P Φ^T R e_p; the base class's rate of
                # a_hat is Γ⁻¹ [Y; Z]^T s_full, so [Y; Z]^T s_full = Γ a_hat_dot_base
                Omega = terms["Omega"]
                tracking = np.zeros(d)
                tracking[:p] = np.linalg.solve(self.gains.Gamma_inv, out.state_derivative[:p])
                x_dot = np.linalg.solve(Omega, tracking - grad)
                dstate[:p] = x_dot[:p]
                dstate[self._h] = x_dot[p:]
                Phi = terms["Phi"]
                Om_dot = Phi.T @ terms["R"] @ Phi
                if self.forgetting_rate > 0:
                    Om_dot -= self.forgetting_rate * (Omega - self._Omega0)
                dstate[self._Om] = Om_dot.ravel()
        if self.projection and self.adapt:
            a_hat = state[:p]
            dt = self.control_period
            step = a_hat + dt * dstate[:p]  # type: ignore[operator]
            G = self.gain_matrix(state)
            # the projection of x = [a; h] onto C x R^6 in the metric G: for a given a the best
            # h is h_step - G_hh^-1 G_ha (a - a_step), and what is left is the projection of a
            # in the Schur complement G_aa - G_ah G_hh^-1 G_ha
            if d > p:
                shift = np.linalg.solve(G[p:, p:], G[p:, :p])  # G_hh^-1 G_ha (6, p)
                G_aa = G[:p, :p] - G[:p, p:] @ shift
            else:
                G_aa = G
            try:
                proj = project_consistent(step, G_aa, n_bodies=p // 10)
                if proj.moved:
                    dstate[:p] = (proj.x - a_hat) / dt  # type: ignore[operator]
                    if d > p:
                        dstate[self._h] -= shift @ (proj.x - step) / dt  # type: ignore[operator]
            except ConfigError:  # the projection failed: hold the (consistent) estimate
                dstate[:p] = 0.0
                if d > p:
                    dstate[self._h] = 0.0
        return ControlOutput(
            tau=out.tau,
            state_derivative=dstate,
            reference_velocity=out.reference_velocity,
            a_hat=out.a_hat,
        )

    # ------------------------------------------------------------------ pieces
    def _base_compute(
        self, measurement: Measurement, reference: Reference, law_state: np.ndarray
    ) -> ControlOutput:
        """:meth:`AdaptiveController.compute` on the exact reading's part of the state."""
        return super().compute(measurement, reference, law_state)

    def _composite_terms(self, measurement: Measurement, state: np.ndarray) -> dict[str, Any]:
        """Filtered rows, ``e_p`` (C1), ``Φ``, the normalised ``R``, ``R e_p``, the filter's rate.

        The regressor was updated at the measured ``(q, v)`` by the torque law just before.
        """
        p, d = self.p, self.d
        q, v = measurement.q, measurement.v
        W0, A = self.rows.rows(q, v, frame=self.frame, update=False)
        u = np.concatenate([W0, A.ravel(), [1.0]])
        z = state[self._z].reshape(self.order, self.channels)
        z_dot = self._Af @ z + self._Bf @ u[None, :]
        y = (self._Cf @ z)[0]
        W0_f, A_f, s_k = y[:6], y[6:-1].reshape(6, p), y[-1]
        a_hat = state[:p]
        if self.momentum == "zero":
            L_hat = np.zeros(6)
        elif self.momentum == "known":
            L_hat = self.h0
        else:
            L_hat = state[self._h]
        e_p = W0_f + A_f @ a_hat - s_k * L_hat
        Phi = np.hstack([A_f, -s_k * np.eye(6)]) if d > p else A_f
        Omega = self.gain_matrix(state)
        if self.velocity_var is not None:
            P = np.linalg.inv(Omega)[:p, :p] if self.gain == "least-squares" else None
            S = momentum_noise_covariance(
                self.regressor, q, a_hat, self.velocity_var, P=P, frame=self.frame
            )
            R0 = np.linalg.inv(S) / self.control_period  # type: ignore[operator]
        else:
            R0 = self.R0
        R = R0
        if self.rate_limit is not None:
            # the fastest rate of the composite term, lambda_max(P Φ^T R0 Φ) (P = Γ_x⁻¹ or
            # Omega^-1), as the largest eigenvalue of the 6x6 L0^T Φ P Φ^T L0 (R0 = L0 L0^T);
            # "trace" bounds it by tr(P Φ^T R0 Φ) (up to 6 times larger)
            gain_inv = self._Gx_inv if self.gain == "constant" else np.linalg.inv(Omega)
            if self.rate_norm == "trace":
                rate = float(np.einsum("ij,ji->", gain_inv, Phi.T @ R0 @ Phi))
            else:
                w, U = np.linalg.eigh(R0)
                L0 = U * np.sqrt(np.maximum(w, 0.0))
                PhiL = Phi.T @ L0
                rate = float(np.linalg.eigvalsh(PhiL.T @ gain_inv @ PhiL)[-1])
            R = R0 / (1.0 + rate / self.rate_limit)
        return {
            "Phi": Phi,
            "e_p": e_p,
            "R": R,
            "Re_p": R @ e_p,
            "s_k": s_k,
            "Omega": Omega,
            "z_dot": z_dot.ravel(),
        }

    def lyapunov_rate(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> dict[str, float]:
        """The terms of ``V_dot`` at a state: ``-s^T Λ s``, ``-s_q^T Λ_q s_q`` and the momentum's.

        The momentum term is ``-e_p^T R e_p`` (constant gain, C4) or ``-1/2 e_p^T R e_p``
        (least squares; the forgetting term, which needs the truth, is left out). With exact
        measurements their sum is ``dV/dt`` (DLS damping aside).
        """
        state = np.asarray(state, dtype=float)
        out = self._base_compute(measurement, reference, state[: self._law])
        terms = self._composite_terms(measurement, state)
        s_full = out.reference_velocity - measurement.v  # type: ignore[operator]
        q = measurement.q
        Rw = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        T = np.zeros((6, 6))
        T[:3, :3] = T[3:, 3:] = Rw
        Lam = T.T @ self.gains.Lambda @ T  # Λ in the LOCAL frame
        s, s_q = s_full[:6], s_full[6:]
        half = 0.5 if self.gain == "least-squares" else 1.0
        return {
            "tracking": -float(s @ Lam @ s),
            "joint": -float(s_q @ self._Lambda_q_inverted() @ s_q),
            "momentum": -half * float(terms["e_p"] @ terms["R"] @ terms["e_p"]),
        }
