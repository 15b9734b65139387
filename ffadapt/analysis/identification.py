"""Least squares on the momentum equation over a recorded run (offline, no torque, no acceleration).

Per row ``k`` of a run, with the inverted-chain state ``(q_k, v_k)`` from the *measured*
signals (the ``*_measured`` keys of a run with a sensor model; the recorded state when the
run had none, i.e. exact measurements)::

    W0(q_k, v_k) + A(q_k, v_k) a = L_k                                              (O1)

(:mod:`ffadapt.dynamics.momentum`), with ``L_k = 0`` (root frame) when the momentum is zero
and ``L_k = h0`` (world frame, six more unknowns) when it is not known. ``W0`` and ``A`` are
evaluated on the raw measurements and then both filtered with the same zero-phase
Butterworth low-pass (:func:`ffadapt.control.filters.zero_phase`); the stacked filtered
rows are solved in the least-squares sense with scaled columns (``a = D theta``)::

    theta = argmin sum_k | w * (A_f,k D theta - y_k) |^2,   y_k = -W0_f,k (+ h0 column)   (O2)

``L_k`` (6, 6) whitens the six components of row ``k`` (generalised least squares;
``sum_k |L_k (A_f,k D theta - y_k)|^2``). The noise of a row is the momentum of the
velocity noise, ``H6(q) n_v`` with ``H6 = H[:6]`` (``W0 + A a`` is linear in ``v``;
the joint-angle noise of 18-bit encoders is negligible), so with measured velocities of
covariance ``Sigma_v`` the rows' covariance is, up to the filter's constant factor,::

    S_k = H6(q_k; a) Sigma_v H6(q_k; a)^T                                           (O3)

and ``L_k = chol(S_k)^-1``. ``H6`` needs the parameters: a first, unweighted solve gives
them, the second solve is weighted (feasible GLS; a third changed the weighted error of a
``paper-noisy`` run by 3e-5). The linear and the angular rows share the linear-velocity
noise through the lever arm between the end-effector and the centre of mass
(correlations up to 0.9 in the filtered residual), which is why a diagonal weighting is
not enough. Without a noise model (``velocity_std=None``) a constant ``L`` from the first
solve's residual covariance is used instead.

Position-level linear rows (``linear="first-moment"``). The linear rows multiply the
end-effector's linear velocity by the whole system's mass, and a velocity estimated from
20 Hz vision carries low-frequency noise that the row filter keeps: the errors in variables
then shrink the masses (docs/studies.md). With zero linear momentum the first moment of
mass is constant (M3 of :mod:`ffadapt.dynamics.momentum`), a relation in the poses alone; the
linear rows are replaced by it and the angular rows are taken about a point ``O`` near the
system's centre of mass, ``L_O = L - O x l``, where the linear-velocity noise, which moves
every body alike, adds no momentum (``sum_i m_i (c_i - c) x n = 0``)::

    G0(q_k) + G(q_k) a = g0,       W0_O(q_k, v_k) + A_O(q_k, v_k) a = L_O             (O4)

``g0`` (3) and ``L_O`` (3) are unknowns; ``O`` is the centre of mass of the previous solve
(three solves, from the world origin). Both row sets are filtered alike and weighted by the
residual covariance.

The column scales ``D`` only condition the solve (the solution of a full-rank problem does
not depend on them); by default the columns' own norms (no knowledge of the truth is used).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..control.filters import DEFAULT_CUTOFF, DEFAULT_ORDER, zero_phase
from ..dynamics.momentum import MomentumRegressor, root_to_world_momentum_map
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from .runfile import Run

#: how the six components are weighted in (O2): the sensor noise model (O3), the first
#: solve's residual covariance, or not at all
ROW_WEIGHTINGS = ("model", "residual", "none")
#: what the linear rows are: the linear momentum (O1), or the first moment of mass (O4)
LINEAR_ROWS = ("momentum", "first-moment")
#: rows between two evaluations of (O3) (it varies with the configuration only) [rows]
COVARIANCE_STRIDE = 50


@dataclass
class MomentumFit:
    """The solution of (O2).

    Attributes:
        a_hat: (p,) estimated parameters (linear form, :mod:`ffadapt.dynamics.parameters`).
        h0: (6,) estimated world momentum [kg m/s, kg m^2/s], or None if it was not estimated.
        residual_std: (6,) standard deviation of the filtered residual per component.
        weighting: how the rows were weighted (:data:`ROW_WEIGHTINGS`).
        column_scales: (p [+6],) ``D`` of (O2).
        singular_values: singular values of the weighted, scaled stacked regressor.
        rows: number of time rows used.
        cutoff: [Hz]; order: filter order; frame: ``"root"`` or ``"world"``.
        linear: what the linear rows were (:data:`LINEAR_ROWS`).
        first_moment: (3,) the estimated first moment of mass ``g0`` of (O4) [kg m]
            (``linear="first-moment"``; None otherwise).
    """

    a_hat: np.ndarray
    h0: np.ndarray | None
    residual_std: np.ndarray
    weighting: str
    column_scales: np.ndarray
    singular_values: np.ndarray
    rows: int
    cutoff: float
    order: int
    frame: str
    linear: str = "momentum"
    first_moment: np.ndarray | None = None

    @property
    def condition_number(self) -> float:
        """``sigma_max / sigma_min`` of the weighted, scaled regressor."""
        return float(self.singular_values[0] / self.singular_values[-1])


def measured_states(
    run: Run, robot: FreeFloatingRobot, *, measured: bool = True, pose_delay: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverted-chain states of a run's rows, from what the controller measured.

    Args:
        run: a run (:class:`ffadapt.analysis.Run`).
        robot: its robot.
        measured: use the ``*_measured`` keys when the run has them (a sensor model); False,
            or a run without them, uses the recorded (true) state.
        pose_delay: rows by which the end-effector pose is delayed (the first row's held at
            the start), to align it with joint readings that are that many rows old (a
            sensor latency): the pose estimate is of the instant of use, the encoders'
            of the instant of sampling.

    Returns:
        ``t`` (N,) [s], ``q`` (N, 7+n), ``v`` (N, 6+n) (twist LOCAL, as the controller sees it).
    """
    keys = ("ee_pose", "ee_twist", "phi", "dphi")
    use = measured and run.ee_pose_measured is not None
    pose, twist, phi, dphi = (
        np.asarray(getattr(run, f"{k}_measured" if use else k), dtype=float) for k in keys
    )
    if isinstance(pose_delay, bool) or not isinstance(pose_delay, (int, np.integer)):
        raise ConfigError(f"pose_delay: {pose_delay!r} must be a whole number of rows")
    if pose_delay < 0:
        raise ConfigError(f"pose_delay: {pose_delay} rows must be >= 0")
    if pose_delay:
        d = int(min(pose_delay, pose.shape[0]))
        pose = np.concatenate([np.repeat(pose[:1], d, axis=0), pose[: pose.shape[0] - d]])
    N = run.num_samples
    q = np.empty((N, 7 + robot.n))
    v = np.empty((N, 6 + robot.n))
    for k in range(N):
        R = pin.XYZQUATToSE3(pose[k]).rotation
        local = np.concatenate([R.T @ twist[k, :3], R.T @ twist[k, 3:]])
        q[k], v[k] = robot.inverted_state_from_ee(pose[k], phi[k], local, dphi[k])
    return np.asarray(run.t, dtype=float), q, v


def sample_rate(t: np.ndarray) -> float:
    """The rows' sample rate [Hz]; refused when the rows are not evenly spaced (0.1 %)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 8:
        raise ConfigError(f"t: {t.size} rows, need at least 8 evenly spaced ones")
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0 or np.max(np.abs(dt - step)) > 1e-3 * step:
        raise ConfigError("t: rows are not evenly spaced; a filter needs a fixed sample rate")
    return 1.0 / step


def fit_rows(
    t: np.ndarray,
    W0: np.ndarray,
    A: np.ndarray,
    *,
    cutoff: float | None = DEFAULT_CUTOFF,
    order: int = DEFAULT_ORDER,
    estimate_momentum: bool = False,
    momentum: np.ndarray | None = None,
    weighting: str = "residual",
    row_covariance: Callable[[np.ndarray], np.ndarray] | None = None,
    column_scales: np.ndarray | None = None,
    frame: str = "root",
) -> MomentumFit:
    """(O2) on rows already evaluated (``W0`` (N, 6), ``A`` (N, 6, p)) at times ``t`` (N,).

    Args:
        t: row times [s] (evenly spaced).
        W0: (N, 6) the known links' momentum rows of (O1).
        A: (N, 6, p) the regressor rows of (O1).
        cutoff: low-pass cut-off [Hz]; None: no filtering.
        order: Butterworth order.
        estimate_momentum: add the six components of ``h0`` as unknowns (rows must then
            be in the frame where the momentum is constant, the world's).
        momentum: (6,) a known constant ``L`` (default zero) when not estimated.
        weighting: :data:`ROW_WEIGHTINGS`; ``"model"`` needs ``row_covariance``.
        row_covariance: ``a -> S`` (N, 6, 6), the rows' noise covariance (O3) for the
            parameters ``a`` (p,).
        column_scales: (p [+6],) ``D``; default the filtered columns' norms.
        frame: the rows' frame, recorded in the result.
    """
    W0 = np.asarray(W0, dtype=float)
    A = np.asarray(A, dtype=float)
    N = W0.shape[0]
    if W0.shape != (N, 6) or A.ndim != 3 or A.shape[:2] != (N, 6):
        raise ConfigError(f"W0, A: shapes {W0.shape}, {A.shape} but expected (N, 6), (N, 6, p)")
    if weighting not in ROW_WEIGHTINGS:
        raise ConfigError(f"weighting: {weighting!r} is not one of {ROW_WEIGHTINGS}")
    if weighting == "model" and row_covariance is None:
        raise ConfigError("row_covariance: the weighting 'model' needs the rows' covariance")
    p = A.shape[2]
    if cutoff is not None:
        fs = sample_rate(t)
        W0 = zero_phase(W0, cutoff, fs, order)
        A = zero_phase(A, cutoff, fs, order)
    L = np.zeros(6) if momentum is None else np.asarray(momentum, dtype=float)
    if L.shape != (6,):
        raise ConfigError(f"momentum: shape {L.shape} but expected (6,)")
    if estimate_momentum:
        Phi = np.concatenate([A, np.broadcast_to(-np.eye(6), (N, 6, 6))], axis=2)
    else:
        Phi = A
    y = L[None, :] - W0
    d = Phi.shape[2]
    if column_scales is None:
        D = np.sqrt(np.einsum("kij,kij->j", Phi, Phi))
        D = 1.0 / np.where(D > 0, D, 1.0)
    else:
        D = np.asarray(column_scales, dtype=float)
        if D.shape != (d,) or not np.all(D > 0):
            raise ConfigError(f"column_scales: expected {d} positive numbers")

    def solve(Lw: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if Lw is None:
            M, rhs = Phi, y
        elif Lw.ndim == 2:
            M, rhs = np.einsum("ij,kjp->kip", Lw, Phi), y @ Lw.T
        else:
            M, rhs = np.einsum("kij,kjp->kip", Lw, Phi), np.einsum("kij,kj->ki", Lw, y)
        theta, *_, sv = np.linalg.lstsq(M.reshape(6 * N, d) * D[None, :], rhs.ravel(), rcond=None)
        return D * theta, sv

    x, sv = solve(None)
    if weighting == "residual":
        residual = np.einsum("kij,j->ki", Phi, x) - y
        x, sv = solve(_whitener(np.cov(residual.T)))
    elif weighting == "model":
        S = np.asarray(row_covariance(x[:p]), dtype=float)  # type: ignore[misc]
        if S.shape != (N, 6, 6):
            raise ConfigError(f"row_covariance: returned shape {S.shape}, expected ({N}, 6, 6)")
        x, sv = solve(np.stack([_whitener(Sk) for Sk in S]))
    residual = np.einsum("kij,j->ki", Phi, x) - y
    return MomentumFit(
        a_hat=x[:p],
        h0=x[p:] if estimate_momentum else None,
        residual_std=residual.std(axis=0),
        weighting=weighting,
        column_scales=D,
        singular_values=sv,
        rows=N,
        cutoff=float("nan") if cutoff is None else float(cutoff),
        order=order,
        frame=frame,
    )


def _whitener(S: np.ndarray) -> np.ndarray:
    """``chol(S)^-1`` (6, 6), made safe by a relative floor on ``S``'s diagonal."""
    S = 0.5 * (S + S.T) + 1e-12 * np.trace(S) / 6.0 * np.eye(6)
    return np.linalg.inv(np.linalg.cholesky(S))


def row_covariances(
    regressor: Regressor,
    q: np.ndarray,
    a: np.ndarray,
    velocity_std: np.ndarray,
    *,
    frame: str = "root",
    stride: int = COVARIANCE_STRIDE,
) -> np.ndarray:
    """(N, 6, 6) covariance (O3) of the momentum rows at the configurations ``q`` (N, 7+n).

    Evaluated every ``stride`` rows and held in between (``H`` varies with the
    configuration, slowly at these speeds). In the world frame ``X^-1 S X^-T`` (M2).

    Args:
        regressor: the robot's regressor.
        q: (N, 7+n) inverted-chain configurations.
        a: (p,) parameters for ``H`` (any value).
        velocity_std: (6+n,) standard deviations of the measured velocity
            (:meth:`~ffadapt.sim.sensors.Sensors.velocity_noise_std`).
        frame: ``"root"`` or ``"world"``.
        stride: rows between evaluations.
    """
    velocity_std = np.asarray(velocity_std, dtype=float)
    if velocity_std.shape != (regressor.nv,) or not np.all(velocity_std >= 0):
        raise ConfigError(f"velocity_std: expected {regressor.nv} numbers >= 0")
    Sv = velocity_std**2
    zero_v = np.zeros(regressor.nv)
    N = q.shape[0]
    out = np.empty((N, 6, 6))
    for k0 in range(0, N, max(1, int(stride))):
        regressor.update(q[k0], zero_v)
        H6 = regressor.inertia(a)[:6]
        S = (H6 * Sv[None, :]) @ H6.T
        if frame == "world":
            X_inv = root_to_world_momentum_map(q[k0, :7])
            S = X_inv @ S @ X_inv.T
        out[k0 : k0 + stride] = S
    return out


def first_moment_rows(
    rows: MomentumRegressor, q: np.ndarray, v: np.ndarray, origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The rows of (O4) at every row of a state history: ``W0`` (N, 6), ``A`` (N, 6, p).

    Rows 0-2: the first moment of mass ``G0 + G a`` (M3); rows 3-5: the angular momentum about
    ``origin`` (3,) [m, world], ``L - origin x l`` of the world-frame rows (M2).
    """
    W, A = rows.run_rows(q, v, frame="world")
    S = pin.skew(np.asarray(origin, dtype=float))
    N = q.shape[0]
    W_out, A_out = np.empty_like(W), np.empty_like(A)
    W_out[:, 3:] = W[:, 3:] - W[:, :3] @ S.T
    A_out[:, 3:] = A[:, 3:] - np.einsum("ij,kjp->kip", S, A[:, :3])
    for k in range(N):
        W_out[k, :3], A_out[k, :3] = rows.first_moment_rows(q[k])
    return W_out, A_out


def identify_run(
    run: Run,
    robot: FreeFloatingRobot,
    regressor: Regressor,
    *,
    cutoff: float | None = DEFAULT_CUTOFF,
    order: int = DEFAULT_ORDER,
    estimate_momentum: bool = False,
    measured: bool = True,
    velocity_std: np.ndarray | None = None,
    weighting: str | None = None,
    t_max: float | None = None,
    linear: str = "momentum",
    pose_delay: float = 0.0,
) -> MomentumFit:
    """(O2) on a run: rows from the measured states, filtered, solved.

    Args:
        run: the run (its ``*_measured`` keys are used when present).
        robot: the run's robot.
        regressor: its :class:`~ffadapt.dynamics.Regressor`.
        cutoff: the row filter's cut-off [Hz] (None: no filter), as :func:`fit_rows`.
        order: the row filter's order.
        estimate_momentum: also estimate the world momentum ``h0`` (rows in the world
            frame); otherwise the momentum is taken as zero (rows in the root frame, which
            need no pose measurement).
        measured: as :func:`measured_states`.
        velocity_std: (6+n,) the measured velocity's noise
            (:meth:`~ffadapt.sim.sensors.Sensors.velocity_noise_std`)
            for the weighting (O3).
        weighting: :data:`ROW_WEIGHTINGS`; default ``"model"`` when ``velocity_std`` is
            given, else ``"residual"``.
        t_max: use only the rows up to this time [s] (default: all).
        linear: :data:`LINEAR_ROWS`. ``"first-moment"``: (O4), which assumes zero linear
            momentum and estimates the angular momentum whatever ``estimate_momentum``
            (``h0 = [0; L]``), weighted by the residual covariance.
        pose_delay: delay of the end-effector pose [s], rounded to rows, as
            :func:`measured_states` (e.g. the sensors' latency).
    """
    if linear not in LINEAR_ROWS:
        raise ConfigError(f"linear: {linear!r} is not one of {LINEAR_ROWS}")
    if not (isinstance(pose_delay, (int, float, np.number)) and not isinstance(pose_delay, bool)
            and np.isfinite(pose_delay) and pose_delay >= 0):  # fmt: skip
        raise ConfigError(f"pose_delay: {pose_delay!r} s must be a finite number >= 0")
    t_all = np.asarray(run.t, dtype=float)
    delay_rows = round(float(pose_delay) * sample_rate(t_all)) if pose_delay else 0
    t, q, v = measured_states(run, robot, measured=measured, pose_delay=delay_rows)
    if t_max is not None:
        keep = t <= t_max + 1e-9
        t, q, v = t[keep], q[keep], v[keep]
    rows = MomentumRegressor(regressor)
    if linear == "first-moment":
        if weighting not in (None, "residual", "none"):
            raise ConfigError(f"weighting: {weighting!r} is not available for first-moment rows")
        origin = np.zeros(3)
        known_mass = rows.known_mass
        for _ in range(3):  # O from the previous solve's centre of mass
            W0, A = first_moment_rows(rows, q, v, origin)
            fit = fit_rows(t, W0, A, cutoff=cutoff, order=order, estimate_momentum=True,
                           weighting=weighting or "residual", frame="world")  # fmt: skip
            assert fit.h0 is not None
            mass = known_mass + sum(fit.a_hat[10 * b] for b in range(regressor.n_params // 10))
            if not (np.isfinite(mass) and mass > 0):
                break
            origin = fit.h0[:3] / mass
        assert fit.h0 is not None
        fit.linear, fit.first_moment = linear, fit.h0[:3].copy()
        fit.h0 = np.concatenate([np.zeros(3), fit.h0[3:]])
        return fit
    frame = "world" if estimate_momentum else "root"
    W0, A = rows.run_rows(q, v, frame=frame)
    covariance = None
    if velocity_std is not None:
        std = np.asarray(velocity_std, dtype=float)

        def covariance(a: np.ndarray) -> np.ndarray:
            return row_covariances(regressor, q, a, std, frame=frame)

    return fit_rows(
        t,
        W0,
        A,
        cutoff=cutoff,
        order=order,
        estimate_momentum=estimate_momentum,
        weighting=weighting or ("residual" if covariance is None else "model"),
        row_covariance=covariance,
        frame=frame,
    )
