"""Does a run excite the parameters, and how close did the estimates get?

Adaptation drives the estimate ``a_hat`` to the true ``a`` only under persistent
excitation (§IV: "if exact real parameters can be identified, the input command needs to be
persistently exciting"). Two figures say how a run stands:

* **excitation** over time: with ``Φ(t) = [Y; Z](q, v, vdot)`` the regressor of the
  motion (Property 1: ``H vdot + C v = W + Φ a``) and ``D = diag(s)`` the parameter scales
  below, the windowed Gram matrix ``G(t) = ∫_{t-T}^{t} (Φ D)^T (Φ D) dt`` and its normalised
  smallest eigenvalue ``λ_min(G) / λ_max(G)`` in [0, 1]: 0 when some combination of the
  (scaled) parameters leaves no trace in the dynamics over the window, 1 when every
  direction is excited alike. The motion is the recorded one (end-effector pose and twist,
  joint angles and rates of the run file; ``vdot`` by central differences over the rows),
  so the measure is the same whatever the controller and backend.
* **scaled parameter errors**: ``(a_hat_i - a_i) / s_i`` per parameter, their RMS the
  *weighted parameter error* — kilograms, kilogram metres and kilogram square metres made
  comparable so that the masses do not drown the inertias. Per body of true mass ``m`` and
  inertia ``I_c`` about its centre of mass, with the radius of gyration
  ``ρ = sqrt(tr I_c / (2 m))``: ``s = m`` for the mass, ``m ρ`` for the first moments
  ``m c``, ``m ρ²`` for the six inertia entries.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from ..dynamics.parameters import BODY_PARAMETER_NAMES, dynamic_to_physical
from ..dynamics.regressor import Regressor
from ..robot.model import FreeFloatingRobot

#: sliding window of the excitation measure [s]
DEFAULT_WINDOW = 5.0


def parameter_scales(a_true: np.ndarray) -> np.ndarray:
    """(p,) scales ``s`` of the parameters (module docstring) from the true ones."""
    a_true = np.asarray(a_true, dtype=float)
    nb = len(BODY_PARAMETER_NAMES)
    out = np.empty_like(a_true)
    for b in range(a_true.size // nb):
        m, _, Ic = dynamic_to_physical(a_true[nb * b : nb * b + nb])
        rho = np.sqrt(np.trace(Ic) / (2.0 * m))
        out[nb * b : nb * b + nb] = [m, m * rho, m * rho, m * rho, *([m * rho * rho] * 6)]
    return out


def scaled_parameter_errors(a_hat: np.ndarray, a_true: np.ndarray) -> np.ndarray:
    """``(a_hat - a) / s`` (p,), dimensionless."""
    return (np.asarray(a_hat, dtype=float) - a_true) / parameter_scales(a_true)


def weighted_parameter_error(a_hat: np.ndarray, a_true: np.ndarray) -> float:
    """RMS of :func:`scaled_parameter_errors` (0: the truth; 1: off by one scale each)."""
    return float(np.sqrt(np.mean(scaled_parameter_errors(a_hat, a_true) ** 2)))


def motion_regressors(
    robot: FreeFloatingRobot, regressor: Regressor, arrays: Mapping[str, np.ndarray]
) -> np.ndarray:
    """(N, 6+n, p) regressors ``Φ`` of the recorded motion at every row of a run.

    The rows are the run file's (world-aligned end-effector twist, joints in URDF order and
    sign), turned into inverted-chain states: the pose as it is, the twist rotated into the
    end-effector frame (LOCAL), φ' = -reversed(φ).
    """
    t = np.asarray(arrays["t"], dtype=float)
    N = t.size
    pose = np.asarray(arrays["ee_pose"], dtype=float)
    twist = np.asarray(arrays["ee_twist"], dtype=float).reshape(N, 2, 3)
    R = np.array([pin.Quaternion(x[6], x[3], x[4], x[5]).toRotationMatrix() for x in pose])
    twist_local = np.einsum("kji,kbj->kbi", R, twist).reshape(N, 6)  # R^T per 3-block
    q = np.concatenate([pose, robot.phi_to_inverted(arrays["phi"])], axis=1)
    v = np.concatenate([twist_local, robot.phi_to_inverted(arrays["dphi"])], axis=1)
    vdot = np.gradient(v, t, axis=0) if N > 2 else np.zeros_like(v)
    out = np.empty((N, 6 + robot.n, regressor.n_params))
    for k in range(N):
        regressor.update(q[k], v[k])
        out[k] = regressor.regressor(v[k], vdot[k])[1]
    return out


def excitation_measure(
    t: np.ndarray, Phi: np.ndarray, scales: np.ndarray, window: float = DEFAULT_WINDOW
) -> np.ndarray:
    """(N,) ``λ_min(G) / λ_max(G)`` of the Gram matrix over the trailing ``window``.

    The Gram matrix ``G`` is defined in the module docstring; NaN for the rows before a full
    window has passed.
    """
    t = np.asarray(t, dtype=float)
    N = t.size
    out = np.full(N, np.nan)
    if N < 2:
        return out
    dt = np.gradient(t)  # trapezoid-like weights of the rows
    PD = Phi * scales[None, None, :]
    grams = np.einsum("kij,kil->kjl", PD, PD) * dt[:, None, None]
    cumulative = np.concatenate([np.zeros((1, *grams.shape[1:])), np.cumsum(grams, axis=0)])
    rows = np.flatnonzero(t - t[0] >= window - 1e-9)  # a whole window behind them
    # each window's first row: the first with t[k] - t[start] <= window (+ round-off)
    starts = np.searchsorted(t, t - (window + 1e-9), side="left")
    for chunk in np.array_split(rows, max(1, rows.size // _CHUNK)):  # batched eigvalsh
        G = cumulative[chunk + 1] - cumulative[starts[chunk]]
        eig = np.linalg.eigvalsh(0.5 * (G + np.swapaxes(G, 1, 2)))
        low, high = np.maximum(eig[:, 0], 0.0), eig[:, -1]
        ratio = np.full(chunk.size, np.nan)
        np.divide(low, high, out=ratio, where=high > 0)
        out[chunk] = ratio
    return out


#: rows whose Gram matrices are formed and decomposed at once in :func:`excitation_measure`
_CHUNK = 4096
