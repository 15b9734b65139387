"""A recursive estimator on the causally filtered momentum rows (one call per control sample).

Per control sample ``k`` (period Δ), from the measured inverted-chain state ``(q_k, v_k)``:

1. the rows ``W0_k``, ``A_k`` of the momentum equation (:mod:`ffadapt.dynamics.momentum`;
   root frame when the momentum is known, world frame when it is estimated);
2. both filtered by the same causal Butterworth low-pass, ``sosfilt`` with its ``zi``
   state (:class:`ffadapt.control.filters.CausalFilter`), started from zero; when the
   momentum is estimated its regressor ``-I`` is filtered too (a channel of ones, whose
   filtered value is the filter's step response ``s_k``), so that the filtered relation
   ``W0_f + A_f a - s_k h0 = 0`` holds exactly from the first sample. (Starting the filter
   at rest under the first, noisy sample instead left a transient of the raw noise's size,
   0.36 kg m/s at x1, for a second, which the estimator took for information: masses
   -100 % after 1 s in a ``paper-noisy`` run.)
3. a Bayesian linear-regression step (recursive least squares; a square-root information
   filter in prior-scaled coordinates, see below) on
   ``y_k = -W0_f,k = Phi_k x + e_k`` with ``x = a`` (or ``[a; h0]``,
   ``Phi_k = [A_f,k, -s_k I]`` in the world frame)::

       Omega <- lam Omega + (1 - lam) Omega_0 + Phi^T S_k^-1 Phi
       b     <- lam b     + (1 - lam) Omega_0 x_0 + Phi^T S_k^-1 y                    (R1)
       x_hat  = Omega^-1 b,    P = Omega^-1

   ``Omega_0 = P_0^-1 = diag(prior_std)^-2`` is the prior (centred on the planned model
   ``x_0``). ``lam`` in (0, 1] is a forgetting factor; forgetting *towards the prior*
   (the ``(1 - lam)`` terms) keeps ``P <= P_0`` at every sample, so the covariance is
   bounded without switching logic (``lam = 1``: exact Bayesian posterior).

Numerics. In physical units ``Omega`` spans many decades (1e-8 for a direction under a
prior of 1e4, 1e10 for a mass after a few seconds), so the state keeps the upper
triangular ``R`` with ``R^T R = D Omega D`` (``D = diag(prior_std)``, so the prior is ``I``)
and ``r = R z_hat`` (``z = D^-1 (x - x0)``), updated by one QR factorisation per sample of
``[[sqrt(lam) R, sqrt(lam) r], [sqrt(1 - lam) I, 0], [S^-1/2 Phi D, S^-1/2 (y - Phi x0)]]``
(Bierman, *Factorization Methods for Discrete Sequential Estimation*, 1977): the estimate
then costs a triangular solve with the condition number of ``R``, the square root of
``Omega``'s.

Noise model (stated). The filtered rows are treated as white with the covariance of the
*unfiltered* rows. A row's noise is the momentum of the velocity noise, ``H6(q; a) n_v``
(eq. O3 of :mod:`ffadapt.analysis.identification`; ``Sigma_v = diag(velocity_std^2)``), and
``H6`` is linear in ``a``: ``H6(a) = H6_known + sum_i a_i B_i``. Its expectation over the
posterior ``a ~ N(a_hat, P)`` is::

    S_k = H6(a_hat) Sigma_v H6(a_hat)^T + sum_ij P_ij B_i Sigma_v B_j^T                (R2)

(``noise_model="posterior"``, the default), or the plug-in ``H6(a_hat) Sigma_v H6^T``
alone (``"plug-in"``). It is refreshed every ``noise_update_period``. The second term matters
at the start: with the plug-in form, an early estimate with small masses gives a small
``S``, hence large weights and a collapsing ``P`` (normalised estimation error squared
``e^T P^-1 e`` of 600-1500 for 20 parameters over the first 8 s of a ``paper-noisy`` x1 run,
where a calibrated estimator gives about 20); with (R2) it stays near 20.

Why the unfiltered covariance: a low-pass filter keeps the information in its pass band.
``N`` filtered samples, correlated over about ``f_s / 2B`` samples and of variance
``sigma^2 2B / f_s`` each, carry the information of ``N`` raw samples of variance
``sigma^2`` about a regressor that varies inside the band. So with ``S_k`` (not the filtered
variance) the posterior ``P`` is an honest covariance: not overconfident by the correlation
length, as a white-noise model with the filtered variance would be (by ``f_s / 2B``, ~450 at
1 kHz and 1 Hz).

First-moment rows (``linear_rows="first-moment"``). A servicer's end-effector linear
velocity is estimated from 20 Hz vision positions; its low-frequency noise survives the row
filter, and the linear rows multiply it by the whole system's mass, so that the errors in
variables shrink the masses (docs/studies.md). With zero linear momentum the first moment
of mass ``G0(q) + G(q) a = g0`` is constant (M3 of :mod:`ffadapt.dynamics.momentum`), a
relation in the poses alone, and the angular momentum is the same about every point; about
the estimated centre of mass ``O = g0_hat / M_hat`` the velocity noise, which moves every
body alike, adds none. The rows are then::

    [G0; W0_O] + [G; A_O] a - s_k [g0; L] = 0,     W0_O = W0_ang - O x W0_lin          (F1)

(world frame), with ``x = [a; g0; L]`` and the noise covariance
``blockdiag((M_hat position_std)^2 I, T S_world T^T)``, ``T = [-[O]x, I]``. The pose is
delayed by ``pose_delay`` samples so that it refers to the instant of the joint readings.

The estimator's whole memory is one flat vector (:meth:`MomentumRLS.initial_state`,
:meth:`MomentumRLS.step`), so that it can live in a controller's continuous state under
the simulator's sampled mode (the state's rate is the one-sample change over Δ, which the
zero-order hold integrates back exactly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import solve_triangular

from ..dynamics.momentum import MomentumRegressor, root_to_world_momentum_map
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from .filters import DEFAULT_CUTOFF, DEFAULT_ORDER, CausalFilter, check_filter

#: default prior standard deviation of one body's ten parameters (Pinocchio order): 100 kg,
#: 30 kg m (m c: 100 kg at 0.3 m), 30 kg m^2 (a 1 m box of 100 kg has ~17 kg m^2)
DEFAULT_PRIOR_STD = (100.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0)
#: the noise models of (R2)
NOISE_MODELS = ("posterior", "plug-in")
#: default prior standard deviation of the world momentum [kg m/s x3, kg m^2/s x3]
DEFAULT_MOMENTUM_PRIOR_STD = (10.0, 10.0, 10.0, 10.0, 10.0, 10.0)
#: what the linear rows are: the linear momentum, or the first moment of mass (F1)
LINEAR_ROWS = ("momentum", "first-moment")
#: prior standard deviation of the first moment of mass ``g0`` [kg m] (F1): a few hundred
#: kilograms a few metres from the world origin
FIRST_MOMENT_PRIOR_STD = 1e4


@dataclass(frozen=True)
class RLSSettings:
    """Settings of :class:`MomentumRLS` (all checked where they enter).

    Attributes:
        control_period: Δ [s], the sample period.
        velocity_std: (6+n,) noise standard deviation of the measured inverted-chain velocity
            (end-effector linear [m/s] x3, angular [rad/s] x3, joint rates [rad/s] x n), the
            noise model of the module docstring.
        cutoff: row filter cut-off [Hz] (positive, below Nyquist).
        order: row filter order.
        forgetting: ``lam`` of (R1) in (0, 1].
        prior_std: (p,) prior standard deviation of ``a`` (default per body
            :data:`DEFAULT_PRIOR_STD`).
        estimate_momentum: also estimate the world momentum ``h0`` (six more unknowns).
        momentum_prior_std: (6,) its prior standard deviation.
        noise_model: ``"posterior"`` or ``"plug-in"`` (module docstring, R2).
        noise_update_period: period of the refresh of ``S_k`` [s] (a whole number of
            control periods).
        update_period: period of the estimate's update [s] (a whole number of control
            periods, default one): the rows are filtered at every sample and enter every
            ``update_period`` with ``S_k`` divided by the number of samples it spans (the
            filtered rows are correlated over ~``1 / (2 cutoff)`` seconds, so a sparser update
            keeps their information at a tenth of the work).
        noise_floor: relative floor added to ``S_k`` (fraction of its mean diagonal), so that
            a velocity noise of zero (exact measurements) still gives a usable weight.
        linear_rows: :data:`LINEAR_ROWS`. ``"first-moment"`` (module docstring, F1): the
            linear rows are the first moment of mass, a relation in the poses alone, and the
            angular rows are taken about the estimated centre of mass; the unknowns are
            ``[a; g0; L]`` (the linear momentum is taken as zero, the angular one is estimated
            whatever ``estimate_momentum``).
        position_std: the end-effector position's noise [m] (>= 0), as white noise per sample
            of the same power in the rows' band (first-moment rows' weight,
            ``(M position_std)^2`` per axis, ``M`` the estimated total mass).
        pose_delay: control periods by which the measured end-effector pose is delayed so
            that it refers to the instant of the joint readings (the sensors' latency).
        angular_std: white noise per sample [kg m^2/s] added to the angular rows' covariance
            of (F1), for what the velocity noise model leaves out (the filters' lags under
            motion); 0: the model alone.
        angular_information: in (0, 1], the factor on the first-moment estimator's angular
            rows' weight (:class:`~ffadapt.control.first_moment.FirstMomentLS`): their
            residual stays correlated for longer than the row filter's own correlation time
            (1.9 s against 0.45 s on a ``paper-noisy`` x1 run), so the white-residual weight
            overstates their information by that ratio; 0.24 corrects it. 1: the white-residual
            model (docs/studies.md measures both).
    """

    control_period: float
    velocity_std: tuple[float, ...]
    cutoff: float = DEFAULT_CUTOFF
    order: int = DEFAULT_ORDER
    forgetting: float = 1.0
    prior_std: tuple[float, ...] | None = None
    estimate_momentum: bool = False
    momentum_prior_std: tuple[float, ...] = DEFAULT_MOMENTUM_PRIOR_STD
    noise_model: str = "posterior"
    noise_update_period: float = 0.05
    update_period: float | None = None
    noise_floor: float = 1e-6
    linear_rows: str = "momentum"
    position_std: float = 1e-3
    pose_delay: int = 0
    angular_std: float = 0.0
    angular_information: float = 1.0

    def __post_init__(self) -> None:
        """Refuse settings out of range (one-line :class:`ConfigError` naming the setting)."""
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            raise ConfigError(f"control_period: {self.control_period!r} s must be positive")
        check_filter(self.cutoff, 1.0 / self.control_period, self.order)
        if not (math.isfinite(self.forgetting) and 0.0 < self.forgetting <= 1.0):
            raise ConfigError(f"forgetting: {self.forgetting!r} must be in (0, 1]")
        std = np.asarray(self.velocity_std, dtype=float)
        if std.ndim != 1 or not np.all(np.isfinite(std) & (std >= 0)):
            raise ConfigError("velocity_std: expected finite numbers >= 0")
        if self.prior_std is not None:
            ps = np.asarray(self.prior_std, dtype=float)
            if ps.ndim != 1 or not np.all(np.isfinite(ps) & (ps > 0)):
                raise ConfigError("prior_std: expected positive numbers")
        ms = np.asarray(self.momentum_prior_std, dtype=float)
        if ms.shape != (6,) or not np.all(np.isfinite(ms) & (ms > 0)):
            raise ConfigError("momentum_prior_std: expected 6 positive numbers")
        if self.noise_model not in NOISE_MODELS:
            raise ConfigError(f"noise_model: {self.noise_model!r} is not one of {NOISE_MODELS}")
        ratio = self.noise_update_period / self.control_period
        if not (math.isfinite(ratio) and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio):
            raise ConfigError(
                f"noise_update_period: {self.noise_update_period!r} s is not a multiple of "
                "the control period"
            )
        if self.update_period is not None:
            every = self.update_period / self.control_period
            if not (
                math.isfinite(every) and every >= 1 and abs(every - round(every)) < 1e-9 * every
            ):
                raise ConfigError(
                    f"update_period: {self.update_period!r} s is not a multiple of the control "
                    "period"
                )
        if not (math.isfinite(self.noise_floor) and self.noise_floor > 0):
            raise ConfigError(f"noise_floor: {self.noise_floor!r} must be positive")
        if self.linear_rows not in LINEAR_ROWS:
            raise ConfigError(f"linear_rows: {self.linear_rows!r} is not one of {LINEAR_ROWS}")
        if not (math.isfinite(self.position_std) and self.position_std >= 0):
            raise ConfigError(f"position_std: {self.position_std!r} m must be >= 0")
        if (isinstance(self.pose_delay, bool) or not isinstance(self.pose_delay, (int, np.integer))
                or not 0 <= self.pose_delay <= 1000):  # fmt: skip
            raise ConfigError(f"pose_delay: {self.pose_delay!r} must be 0 to 1000 control periods")
        if not (math.isfinite(self.angular_std) and self.angular_std >= 0):
            raise ConfigError(f"angular_std: {self.angular_std!r} kg m^2/s must be >= 0")
        a = self.angular_information
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 < a <= 1.0:
            raise ConfigError(f"angular_information: {a!r} must be in (0, 1]")


class MomentumRLS:
    """The estimator of the module docstring, its memory a flat vector owned by the caller.

    Args:
        regressor: the robot's :class:`~ffadapt.dynamics.Regressor` (shared with a
            controller, :meth:`step` reuses its last ``update`` when told so).
        settings: :class:`RLSSettings`.
        x0: (d,) the prior mean: the planned parameters ``a_hat0`` (p,), followed by the
            momentum's prior mean (6,) when it is estimated (default zero).

    Layout of the state: ``[x_hat (d), R (d*d), r (d), filter memory, S (36), samples,
    failures]``, ``d = p`` or ``p + 6``; ``failures`` counts the samples whose update was
    skipped because a factorisation failed (the estimate is then held, never NaN).

    Attributes:
        noise_parameters: None (the noise model of the settings), or a fixed (p,) parameter
            vector for ``H6`` in the noise model (for studies: the true parameters give the
            oracle noise model).
    """

    def __init__(self, regressor: Regressor, settings: RLSSettings, x0: np.ndarray) -> None:
        """Check sizes, build the prior, the row filter and the state layout."""
        if not isinstance(settings, RLSSettings):
            raise ConfigError(f"settings: expected RLSSettings, got {type(settings).__name__}")
        self.regressor = regressor
        self.rows = MomentumRegressor(regressor)
        self.settings = settings
        self.control_period = settings.control_period
        #: the momentum equation needs no torque
        self.uses_torque = False
        self.p = regressor.n_params
        #: the rows: momentum (root or world frame) or first moment (F1, world frame)
        self.first_moment = settings.linear_rows == "first-moment"
        extra = settings.estimate_momentum or self.first_moment
        self.d = self.p + (6 if extra else 0)
        self.frame = "world" if extra else "root"
        x0 = np.asarray(x0, dtype=float)
        if x0.shape == (self.p,) and extra:
            x0 = np.concatenate([x0, np.zeros(6)])
        if x0.shape != (self.d,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0: shape {x0.shape} but expected ({self.d},), finite")
        self.x0 = x0
        velocity_std = np.asarray(settings.velocity_std, dtype=float)
        if velocity_std.shape != (regressor.nv,):
            raise ConfigError(f"velocity_std: {velocity_std.size} entries, expected {regressor.nv}")
        self._Sv = velocity_std**2
        #: the parameters of the noise model's H6 (None: the current estimate)
        self.noise_parameters: np.ndarray | None = None
        if settings.prior_std is None:
            prior = np.tile(DEFAULT_PRIOR_STD, self.p // len(DEFAULT_PRIOR_STD))
        else:
            prior = np.asarray(settings.prior_std, dtype=float)
            if prior.shape != (self.p,):
                raise ConfigError(f"prior_std: {prior.size} entries, expected {self.p}")
        if self.first_moment:
            momentum_std = np.asarray(settings.momentum_prior_std, dtype=float)
            prior = np.concatenate([prior, np.full(3, FIRST_MOMENT_PRIOR_STD), momentum_std[3:]])
        elif settings.estimate_momentum:
            prior = np.concatenate([prior, np.asarray(settings.momentum_prior_std, dtype=float)])
        #: (d,) prior standard deviations; the prior information is diag(prior_std^-2)
        self.prior_std = prior
        # channels: W0 (6), A (6 p), and one of ones for the momentum's regressor
        self.filter = CausalFilter(
            6 * (1 + self.p) + 1, settings.cutoff, 1.0 / settings.control_period, settings.order
        )
        d = self.d
        self._delay = settings.pose_delay
        poses = 7 * self._delay + (1 if self._delay else 0)
        edges = np.cumsum([d, d * d, d, self.filter.state_size, 36, 1, 1, poses])
        self._x = slice(0, edges[0])
        self._R = slice(edges[0], edges[1])
        self._r = slice(edges[1], edges[2])
        self._zi = slice(edges[2], edges[3])
        self._S = slice(edges[3], edges[4])
        self._samples = int(edges[4])
        self._failures = int(edges[5])
        #: the last ``pose_delay`` poses (oldest first), then a flag: the buffer is filled
        self._poses = slice(int(edges[6]), int(edges[7]))
        self.state_size = int(edges[7])
        self._noise_every = round(settings.noise_update_period / settings.control_period)
        period = settings.update_period or settings.control_period
        self._update_every = round(period / settings.control_period)
        self._minus_I = -np.eye(6)

    # ------------------------------------------------------------------ state
    def initial_state(self) -> np.ndarray:
        """The state before the first sample: the prior, the filter's memory zero."""
        s = np.zeros(self.state_size)
        s[self._x] = self.x0
        s[self._R] = np.eye(self.d).ravel()  # the prior, in scaled coordinates
        return s

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """(d,) the current estimate ``x_hat`` (``a``, then ``h0`` when estimated)."""
        return state[self._x]

    def momentum(self, state: np.ndarray) -> np.ndarray | None:
        """(6,) the estimated world momentum ``[l; L]`` (``l = 0`` with first-moment rows).

        None when the momentum is not estimated (taken as zero).
        """
        x = self.estimate(state)
        if self.first_moment:
            return np.concatenate([np.zeros(3), x[self.p + 3 :]])
        return x[self.p :].copy() if self.d > self.p else None

    def centre_of_mass(self, state: np.ndarray) -> np.ndarray:
        """(3,) the point ``O`` of (F1): the estimated centre of mass (the origin if unknown)."""
        x = self.estimate(state)
        mass = self.rows.known_mass + float(np.sum(x[: self.p : 10]))
        if not (math.isfinite(mass) and mass > 0):
            return np.zeros(3)
        return x[self.p : self.p + 3] / mass

    def noise_covariance(self, q: np.ndarray, state: np.ndarray) -> np.ndarray:
        """``S`` (6, 6) of (R2) at the configuration ``q`` (the regressor updated there).

        With first-moment rows, (F1)'s block-diagonal covariance.
        """
        p = self.p
        if self.noise_parameters is not None:
            a, P = self.noise_parameters, None
        else:
            a = self.estimate(state)[:p]
            P = self.covariance(state)[:p, :p] if self.settings.noise_model == "posterior" else None
        S = momentum_noise_covariance(
            self.regressor,
            q,
            a,
            self._Sv,
            P=P,
            frame=self.frame,
            noise_floor=self.settings.noise_floor,
        )
        if not self.first_moment:
            return S
        T = np.hstack([-pin.skew(self.centre_of_mass(state)), np.eye(3)])
        mass = max(self.rows.known_mass + float(np.sum(a[::10])), self.rows.known_mass)
        out = np.zeros((6, 6))
        out[:3, :3] = (mass * self.settings.position_std) ** 2 * np.eye(3)
        out[3:, 3:] = T @ S @ T.T + self.settings.angular_std**2 * np.eye(3)
        # the relative floor of (R2), so that exact positions (0) still give a usable weight
        scale = float(np.trace(out)) / 6.0
        out[np.diag_indices(6)] += self.settings.noise_floor * scale if scale > 0 else 1.0
        return 0.5 * (out + out.T)

    def _rows(
        self, q: np.ndarray, v: np.ndarray, state: np.ndarray, new: np.ndarray, update: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(W0, A, q)`` of this sample: (M1)/(M2), or (F1) at the delayed pose ``q``."""
        if not self.first_moment:
            return (*self.rows.rows(q, v, frame=self.frame, update=update), q)
        if self._delay:
            q, new[self._poses] = delayed_pose(q, state[self._poses], self._delay)
            update = True
        W, A = self.rows.rows(q, v, frame="world", update=update)
        S = pin.skew(self.centre_of_mass(state))
        G0, G = self.rows.first_moment_rows(q)
        return np.concatenate([G0, W[3:] - S @ W[:3]]), np.vstack([G, A[3:] - S @ A[:3]]), q

    def failures(self, state: np.ndarray) -> int:
        """Samples whose update was skipped (a failed factorisation)."""
        return int(state[self._failures])

    def information(self, state: np.ndarray) -> np.ndarray:
        """(d, d) the information matrix ``Omega = P^-1`` (physical units)."""
        R = state[self._R].reshape(self.d, self.d)
        RD = R / self.prior_std[None, :]
        return RD.T @ RD

    def covariance(self, state: np.ndarray) -> np.ndarray:
        """(d, d) the posterior covariance ``P = Omega^-1`` (physical units)."""
        return root_covariance(state[self._R].reshape(self.d, self.d), self.prior_std)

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
            tau: not used (the momentum equation needs no torque).
            update: evaluate the regressor at ``(q, v)``; False reuses the last update (at
                this ``q``), e.g. the torque law's.

        Returns:
            The new state (a new array).
        """
        st = self.settings
        new = np.array(state, dtype=float, copy=True)
        W0, A, q = self._rows(q, v, state, new, update)
        u = np.concatenate([W0, A.ravel(), [1.0]])
        u_f, new[self._zi] = self.filter.step(u, state[self._zi])
        W0_f, A_f, s_k = u_f[:6], u_f[6:-1].reshape(6, self.p), u_f[-1]
        k = int(state[self._samples])
        new[self._samples] = k + 1
        if k % self._noise_every == 0:
            new[self._S] = self.noise_covariance(q, state).ravel()
        if k % self._update_every:  # filtered; the estimate moves at the update period
            return new
        S = new[self._S].reshape(6, 6) / self._update_every
        Phi = np.hstack([A_f, s_k * self._minus_I]) if self.frame == "world" else A_f
        d = self.d
        updated = information_update(
            state[self._R].reshape(d, d), state[self._r], Phi, -W0_f, S, self.x0,
            self.prior_std, st.forgetting,
        )  # fmt: skip
        if updated is None:  # a failed factorisation: the estimate is held, the failure counted
            new[self._failures] += 1.0
            return new
        R_new, r_new, x_new = updated
        new[self._R] = R_new.ravel()
        new[self._r] = r_new
        new[self._x] = x_new
        return new


def delayed_pose(q: np.ndarray, buffer: np.ndarray, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """The pose of ``delay`` samples ago with the joints of now, and the buffer's next value.

    Args:
        q: (7+n,) this sample's configuration.
        buffer: (7 delay + 1,) the last ``delay`` poses (oldest first), then a flag: filled.
        delay: samples (>= 1).

    Returns:
        ``(q_delayed, new_buffer)``; before the first sample, as if at rest at ``q``'s pose.
    """
    poses = buffer[:-1].reshape(delay, 7)
    if not buffer[-1]:
        poses = np.repeat(q[None, :7], delay, axis=0)
    return np.concatenate([poses[0], q[7:]]), np.concatenate([poses[1:].ravel(), q[:7], [1.0]])


def root_covariance(R: np.ndarray, prior_std: np.ndarray) -> np.ndarray:
    """``P`` (physical units) from the square root ``R`` (``R^T R = D Omega D``, (R1))."""
    Rinv = solve_triangular(R, np.eye(R.shape[0])) * prior_std[:, None]
    return Rinv @ Rinv.T


def information_update(
    R: np.ndarray,
    r: np.ndarray,
    Phi: np.ndarray,
    y: np.ndarray,
    S: np.ndarray,
    x0: np.ndarray,
    prior_std: np.ndarray,
    forgetting: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """One step (R1) of the square-root information filter in prior-scaled coordinates.

    With ``D = diag(prior_std)``, ``z = D^-1 (x - x0)`` and ``R^T R = D Omega D``, ``r = R z``,
    the rows ``y = Phi x + e`` (``e ~ N(0, S)``) are whitened by ``chol(S)`` and stacked under
    ``[R, r]`` (scaled by ``sqrt(forgetting)``, with ``sqrt(1 - forgetting) [I, 0]`` pulling
    towards the prior), and one QR factorisation gives the new ``(R, r)`` (Bierman, 1977).

    Args:
        R: (d, d) upper triangular square root of the scaled information.
        r: (d,) its right-hand side.
        Phi: (m, d) the rows' regressor.
        y: (m,) the rows' values.
        S: (m, m) the rows' noise covariance.
        x0: (d,) the prior mean.
        prior_std: (d,) the prior's standard deviations.
        forgetting: ``lam`` of (R1) in (0, 1].

    Returns:
        ``(R_new, r_new, x_new)``, or None when a factorisation failed or the result is not
        finite (the caller then holds its estimate).
    """
    d = R.shape[0]
    try:
        Lw = np.linalg.cholesky(S)
        Wphi = np.linalg.solve(Lw, Phi * prior_std[None, :])  # S^-1/2 Phi D
        Wy = np.linalg.solve(Lw, y - Phi @ x0)
        blocks = [np.column_stack([R, r]), np.column_stack([Wphi, Wy])]
        if forgetting < 1.0:
            blocks[0] = math.sqrt(forgetting) * blocks[0]
            blocks.insert(
                1, np.column_stack([math.sqrt(1.0 - forgetting) * np.eye(d), np.zeros(d)])
            )
        T = np.asarray(np.linalg.qr(np.vstack(blocks), mode="r"))[:d]
        R_new, r_new = T[:, :d], T[:, d]
        z = solve_triangular(R_new, r_new)
    except (np.linalg.LinAlgError, ValueError):  # not positive definite, or non-finite
        return None
    x_new = x0 + prior_std * z
    if not (np.all(np.isfinite(x_new)) and np.all(np.abs(np.diag(R_new)) > 0)):
        return None
    return R_new, r_new, x_new


def momentum_noise_covariance(
    regressor: Regressor,
    q: np.ndarray,
    a: np.ndarray,
    velocity_var: np.ndarray,
    *,
    P: np.ndarray | None = None,
    frame: str = "root",
    noise_floor: float = 1e-6,
) -> np.ndarray:
    """``S`` (6, 6) of (R2): the momentum rows' noise covariance at ``q``.

    Args:
        regressor: the robot's regressor, updated at ``q`` (any velocity).
        q: (7+n,) the configuration (its pose for the world frame).
        a: (p,) parameters of ``H6`` (any value).
        velocity_var: (6+n,) variances of the measured velocity ``Sigma_v``.
        P: (p, p) covariance of ``a`` to average over (R2), or None for the plug-in form.
        frame: ``"root"`` or ``"world"`` (``X^-1 S X^-T``, eq. M2).
        noise_floor: relative floor on the diagonal (fraction of its mean; 1 if it is zero).
    """
    H6 = regressor.inertia(a)[:6]
    S = (H6 * velocity_var[None, :]) @ H6.T
    if P is not None:
        B = regressor.inertia_derivatives(6)  # B_i = dH6/da_i (p, 6, nv)
        p, nv = B.shape[0], B.shape[2]
        # sum_ij P_ij B_i Sigma_v B_j^T = sum_i (B_i Sigma_v) K_i^T with K_i = sum_j P_ij B_j:
        # one (6, p nv) x (p nv, 6) product
        BS = (B * velocity_var).transpose(1, 0, 2).reshape(6, p * nv)
        K = (0.5 * (P + P.T)) @ B.reshape(p, 6 * nv)
        S += BS @ K.reshape(p, 6, nv).transpose(1, 0, 2).reshape(6, p * nv).T
    if frame == "world":
        X_inv = root_to_world_momentum_map(q[:7])
        S = X_inv @ S @ X_inv.T
    scale = float(np.trace(S)) / 6.0
    S[np.diag_indices(6)] += noise_floor * scale if scale > 0 else 1.0
    return 0.5 * (S + S.T)


def gate(
    x_hat: np.ndarray, x0: np.ndarray, P: np.ndarray, prior_std: np.ndarray, threshold: float
) -> tuple[np.ndarray, int]:
    """Certainty equivalence gated by the posterior: the estimate only where it is informed.

    In prior-scaled coordinates ``z = (x - x0) / prior_std`` (prior covariance ``I``), with
    ``P_z = U diag(l) U^T``, the directions whose posterior spread ``sqrt(l_i)`` is below
    ``threshold`` (a fraction of the prior's) take the estimate, the others keep ``x0``::

        x_gated = x0 + prior_std * U_g U_g^T ((x_hat - x0) / prior_std)

    Args:
        x_hat: (d,) the estimate.
        x0: (d,) the prior mean.
        P: (d, d) posterior covariance.
        prior_std: (d,) prior standard deviations.
        threshold: in (0, 1).

    Returns:
        ``x_gated`` (d,) and the number of informed directions.
    """
    if not (math.isfinite(threshold) and 0.0 < threshold < 1.0):
        raise ConfigError(f"threshold: {threshold!r} must be in (0, 1)")
    Pz = P / np.outer(prior_std, prior_std)
    l, U = np.linalg.eigh(0.5 * (Pz + Pz.T))
    informed = np.sqrt(np.maximum(l, 0.0)) < threshold
    Ug = U[:, informed]
    z = (x_hat - x0) / prior_std
    return x0 + prior_std * (Ug @ (Ug.T @ z)), int(informed.sum())
