"""What a run's data determine, and how fast the paper's gains move each direction.

For a recorded run (the true recorded motion, not the measurements: this is a property of
the motion), in the scaled coordinates ``theta = D^-1 a`` of
:func:`ffadapt.analysis.excitation.parameter_scales` (kilograms, kilogram metres and kilogram square
metres made comparable):

* **singular spectra** of the stacked, scaled regressors, separately for the dynamics rows
  ``[Y; Z](q, v, vdot) D`` (eqs. 2-3 with ``a_r = vdot`` from central differences of the
  recorded velocities, ``v_r = v``; (6+n) rows per sample, forces [N] and torques [N m]
  unweighted) and for the momentum rows ``A(q, v) D`` (eq. M1, 6 rows per sample); each
  normalised by sqrt(rows) so that ``sigma^2`` is the Gram's mean over the samples;
* **the estimate's error** ``D^-1 (a_hat - a)`` projected on each set of right singular
  vectors: which determined or undetermined directions it lies in;
* **convergence rates of the paper's law** (13): with ``K = blockdiag(Λ, Λ_q)`` the exact
  reading's closed loop is ``H s_full' + (C + K) s_full = Phi ã`` and ``ã' = -Γ⁻¹ Phi^T
  s_full``. Where ``s_full`` settles faster than ``ã`` moves (quasi-static), ``s_full ≈ K^-1
  Phi ã`` and ``ã' ≈ -Γ⁻¹ G_K ã`` with the run's mean ``G_K = mean(Phi^T K^-1 Phi)``: the
  eigenvalues ``lambda_i`` of ``Γ⁻¹ G_K`` are the directions' rates [1/s] and ``1/lambda_i``
  their time constants. (Faster than the settling of ``s_full``, about ``K / 2 H`` per
  direction, the loop is an under-damped oscillation and its decay is capped by that
  rate instead; :attr:`IdentifiabilityReport.settling_rate` gives ``min eig(K) / (2 max eig(H))``
  as the lower bound of that cap over the run.)
* **the excitation measure** of :mod:`ffadapt.analysis.excitation` (``lambda_min /
  lambda_max`` of the scaled dynamics Gram), here over the whole run, normalised by its value on a
  reference: ``reference_states`` random zero-momentum states of the same robot (random joint angles
  within the limits, joint rates ``N(0, 0.3^2)`` rad/s, the end-effector twist from zero momentum,
  accelerations from the forward dynamics under random torques ``N(0, 20^2)`` N m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..control.gains import Gains
from ..dynamics.momentum import MomentumRegressor
from ..dynamics.parameters import PARAM_NAMES
from ..dynamics.regressor import Regressor
from ..robot.model import FreeFloatingRobot
from .excitation import motion_regressors, parameter_scales
from .identification import measured_states
from .runfile import Run


class Setting(Protocol):
    """What a report needs of a run's setting (a :class:`ffadapt.scenarios.Scenario` has it)."""

    robot: FreeFloatingRobot
    regressor: Regressor
    a_true: np.ndarray
    gains: Gains

    def plant_model(self) -> pin.Model:
        """The inverted model with the true parameters."""
        ...


@dataclass
class IdentifiabilityReport:
    """The figures of the module docstring for one run.

    Attributes:
        singular_values_dynamics: (p,) of the scaled dynamics rows, descending.
        directions_dynamics: (p, p) right singular vectors (columns), scaled coordinates.
        singular_values_momentum: (p,) of the scaled momentum rows, descending.
        directions_momentum: (p, p) their right singular vectors.
        error_dynamics: (p,) the estimate's scaled error on ``directions_dynamics`` (or None).
        error_momentum: (p,) the same on ``directions_momentum`` (or None).
        rates: (p,) eigenvalues of ``Γ⁻¹ G_K`` [1/s], descending.
        rate_directions: (p, p) their eigenvectors in scaled coordinates (unit columns).
        settling_rate: ``min eig(K) / (2 max eig(H))`` over the run [1/s].
        scaled_gain: (p,) the diagonal of ``D^-1 Γ⁻¹ D^-1`` [1/s per unit Gram].
        excitation: ``lambda_min / lambda_max`` of the run's scaled dynamics Gram.
        excitation_reference: the same on the random zero-momentum reference states.
    """

    singular_values_dynamics: np.ndarray
    directions_dynamics: np.ndarray
    singular_values_momentum: np.ndarray
    directions_momentum: np.ndarray
    error_dynamics: np.ndarray | None
    error_momentum: np.ndarray | None
    rates: np.ndarray
    rate_directions: np.ndarray
    settling_rate: float
    scaled_gain: np.ndarray
    excitation: float
    excitation_reference: float

    @property
    def excitation_ratio(self) -> float:
        """The run's excitation over the reference's."""
        return self.excitation / self.excitation_reference


def describe_direction(v: np.ndarray, names: tuple[str, ...] = PARAM_NAMES, k: int = 3) -> str:
    """The ``k`` largest components of a unit direction, e.g. ``"+0.98 target.m -0.15 base.m"``."""
    order = np.argsort(-np.abs(v))[:k]
    sign = 1.0 if v[order[0]] >= 0 else -1.0
    return " ".join(f"{sign * v[i]:+.2f} {names[i]}" for i in order)


def _svd(Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values (normalised by sqrt(samples)) and right singular vectors of (N, m, p)."""
    N = Phi.shape[0]
    M = Phi.reshape(-1, Phi.shape[2]) / np.sqrt(N)
    _, sv, Vt = np.linalg.svd(M, full_matrices=False)
    return sv, Vt.T


def reference_excitation(scenario: Setting, states: int = 200, seed: int = 0) -> float:
    """The excitation measure on random zero-momentum states (module docstring)."""
    rng = np.random.default_rng(seed)
    robot, reg = scenario.robot, scenario.regressor
    model = scenario.plant_model()
    data = model.createData()
    D = parameter_scales(scenario.a_true)
    G = np.zeros((D.size, D.size))
    for _ in range(states):
        qb, _ = robot.random_state(rng)
        q, _ = robot.to_inverted(qb)
        v = np.zeros(model.nv)
        v[6:] = rng.normal(scale=0.3, size=robot.n)
        H = pin.crba(model, data, q)
        v[:6] = -np.linalg.solve(H[:6, :6], H[:6, 6:] @ v[6:])
        tau = np.zeros(model.nv)
        tau[6:] = rng.normal(scale=20.0, size=robot.n)
        vdot = pin.aba(model, data, q, v, tau)
        reg.update(q, v)
        Phi = reg.regressor(v, vdot)[1] * D[None, :]
        G += Phi.T @ Phi
    w = np.linalg.eigvalsh(G)
    return float(max(w[0], 0.0) / w[-1])


def identifiability_report(
    run: Run,
    scenario: Setting,
    *,
    a_hat: np.ndarray | None = None,
    gains: Gains | None = None,
    stride: int = 1,
    reference_states: int = 200,
) -> IdentifiabilityReport:
    """The report of the module docstring.

    Args:
        run: the run (its recorded, true motion).
        scenario: its scenario (robot, regressor, true parameters, gains).
        a_hat: (p,) the estimate whose error is projected (default: the run's last
            ``a_hat``, if finite).
        gains: the adaptation gains of the rates (default: the scenario's).
        stride: use every ``stride``-th row.
        reference_states: random states of the excitation reference.
    """
    robot, reg = scenario.robot, scenario.regressor
    a_true = scenario.a_true
    D = parameter_scales(a_true)
    arrays = {k: getattr(run, k) for k in ("t", "ee_pose", "ee_twist", "phi", "dphi")}
    arrays = {k: v[::stride] for k, v in arrays.items()}
    Phi_dyn = motion_regressors(robot, reg, arrays)  # (N, 6+n, p), vdot by differences
    _, q, v = measured_states(run, robot, measured=False)
    q, v = q[::stride], v[::stride]
    _, A = MomentumRegressor(reg).run_rows(q, v)
    sv_d, V_d = _svd(Phi_dyn * D[None, None, :])
    sv_m, V_m = _svd(A * D[None, None, :])
    if a_hat is None:
        last = run.a_hat[-1]
        a_hat = last if np.all(np.isfinite(last)) else None
    err = None if a_hat is None else (np.asarray(a_hat, dtype=float) - a_true) / D
    gains = scenario.gains if gains is None else gains
    K_inv = np.zeros(6 + robot.n)
    K_inv[:6] = 1.0 / np.diag(gains.Lambda)  # Λ isotropic per block: its LOCAL form is the same
    K_inv[6:] = 1.0 / np.diag(gains.Lambda_q)[::-1]
    G_K = np.einsum("kip,i,kiq->pq", Phi_dyn, K_inv, Phi_dyn) / Phi_dyn.shape[0]
    # Γ⁻¹ G_K in scaled coordinates is D^-1 Γ⁻¹ G_K D; symmetric form Γ^-1/2 G_K Γ^-1/2
    g = np.sqrt(np.diag(gains.Gamma_inv))
    rates, U = np.linalg.eigh(g[:, None] * G_K * g[None, :])
    rates = np.maximum(rates[::-1], 0.0)
    U = U[:, ::-1]
    dirs = (g[:, None] * U) / D[:, None]  # eigenvectors of Γ⁻¹ G_K, to scaled coordinates
    dirs /= np.linalg.norm(dirs, axis=0, keepdims=True)
    model = scenario.plant_model()
    data = model.createData()
    H_max = max(
        np.linalg.eigvalsh(pin.crba(model, data, qk))[-1] for qk in q[:: max(1, len(q) // 50)]
    )
    K_min = min(np.diag(gains.Lambda).min(), np.diag(gains.Lambda_q).min())
    Gs = np.einsum("kip,kiq->pq", Phi_dyn * D, Phi_dyn * D)
    w = np.linalg.eigvalsh(Gs)
    return IdentifiabilityReport(
        singular_values_dynamics=sv_d,
        directions_dynamics=V_d,
        singular_values_momentum=sv_m,
        directions_momentum=V_m,
        error_dynamics=None if err is None else V_d.T @ err,
        error_momentum=None if err is None else V_m.T @ err,
        rates=rates,
        rate_directions=dirs,
        settling_rate=float(K_min / (2.0 * H_max)),
        scaled_gain=np.diag(gains.Gamma_inv) / D**2,
        excitation=float(max(w[0], 0.0) / w[-1]),
        excitation_reference=reference_excitation(scenario, reference_states),
    )
