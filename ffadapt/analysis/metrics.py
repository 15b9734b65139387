"""Tracking and estimation figures of a run (from its run-file arrays)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..dynamics.parameters import dynamic_to_physical
from ..exceptions import ConfigError
from ..validation import brief, finite_real
from .excitation import weighted_parameter_error


def position_error(arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    """(N,) distance between desired and actual end-effector positions [m]."""
    return np.linalg.norm(arrays["ee_pose_des"][:, :3] - arrays["ee_pose"][:, :3], axis=1)


def orientation_error_angle(arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    """(N,) angle of the rotation from actual to desired end-effector orientation [rad]."""
    q, qd = arrays["ee_pose"][:, 3:], arrays["ee_pose_des"][:, 3:]
    # |w| of the quaternion qd * q^-1 is |<q, qd>|; angle = 2 acos(|<q, qd>|)
    dot = np.clip(np.abs(np.sum(q * qd, axis=1)), 0.0, 1.0)
    vec = np.linalg.norm(
        q[:, 3:4] * qd[:, :3] - qd[:, 3:4] * q[:, :3] - np.cross(qd[:, :3], q[:, :3]), axis=1
    )
    return 2.0 * np.arctan2(vec, dot)  # accurate for small angles, unlike acos


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


#: the run-file keys :func:`summarize` reads
_NEEDED = ("t", "ee_pose", "ee_pose_des", "a_hat", "a_true", "dphi", "momentum", "lyapunov")


def summarize(arrays: Mapping[str, np.ndarray], last: float = 1.0) -> dict[str, float]:
    """Errors of one run.

    Keys: ``rms_position_error``, ``final_position_error``, ``max_position_error``,
    ``final_second_rms_position_error`` (over the last ``last`` seconds) [m];
    the same for the orientation [rad]; ``final_weighted_parameter_error`` (RMS of the
    errors in units of each parameter's scale, :mod:`ffadapt.analysis.excitation`);
    ``excitation_mean`` and ``excitation_final`` (the run's excitation measure: mean over
    the rows where defined, and last); ``final_{base,target}_{mass,Ixx,Iyy,Izz}_error``
    (estimate minus truth at the end; inertias about the link frame origin, the geometric
    centre) [kg, kg m^2]; ``final_parameter_error`` (|a_hat - a| / |a|); ``max_joint_rate``
    [rad/s]; ``max_momentum`` (norm of the world momentum, linear and angular) and
    ``duration`` [s]. NaN where undefined.

    Raises:
        ConfigError: ``arrays`` is not a run (:class:`~ffadapt.analysis.Run`) or a mapping
            holding the keys these figures need.
    """
    if hasattr(arrays, "to_arrays"):  # a Run
        arrays = arrays.to_arrays()
    if not isinstance(arrays, Mapping):
        raise ConfigError(f"summarize: expected a run or its arrays, got {brief(arrays)}")
    missing = [k for k in _NEEDED if k not in arrays]
    if missing:
        raise ConfigError(f"summarize: the arrays lack the key(s) {missing}")
    last = finite_real(last, "last", positive=True)
    t = arrays["t"]
    out: dict[str, float] = {"duration": float(t[-1] - t[0]) if t.size else float("nan")}
    e_p = position_error(arrays)
    e_o = orientation_error_angle(arrays)
    window = t >= (t[-1] - last) if t.size else np.zeros(0, bool)
    for name, e in (("position", e_p), ("orientation", e_o)):
        out[f"rms_{name}_error"] = _rms(e)
        out[f"final_{name}_error"] = float(e[-1]) if e.size else float("nan")
        out[f"max_{name}_error"] = float(e.max()) if e.size else float("nan")
        out[f"final_second_rms_{name}_error"] = _rms(e[window])
    a_hat = arrays["a_hat"]
    a_true = np.asarray(arrays["a_true"])
    final = a_hat[-1] if a_hat.size else np.full(a_true.shape, np.nan)
    for b, body in enumerate(("base", "target")):
        est, tru = final[10 * b : 10 * b + 10], a_true[10 * b : 10 * b + 10]
        out[f"final_{body}_mass_error"] = float(est[0] - tru[0])
        for k, ax in ((4, "Ixx"), (6, "Iyy"), (9, "Izz")):
            out[f"final_{body}_{ax}_error"] = float(est[k] - tru[k])
        _, c_est, _ = dynamic_to_physical(est)
        _, c_tru, _ = dynamic_to_physical(tru)
        out[f"final_{body}_com_error"] = float(np.linalg.norm(c_est - c_tru))
    out["final_parameter_error"] = float(np.linalg.norm(final - a_true) / np.linalg.norm(a_true))
    # each parameter in units of its scale (kg, kg m, kg m^2 made comparable)
    out["final_weighted_parameter_error"] = weighted_parameter_error(final, a_true)
    ex = np.asarray(arrays.get("excitation", np.zeros(0)))
    defined = ex[np.isfinite(ex)] if ex.size else ex
    out["excitation_mean"] = float(defined.mean()) if defined.size else float("nan")
    out["excitation_final"] = float(ex[-1]) if ex.size else float("nan")
    out["max_joint_rate"] = (
        float(np.abs(arrays["dphi"]).max()) if arrays["dphi"].size else float("nan")
    )
    out["max_momentum"] = (
        float(np.linalg.norm(arrays["momentum"], axis=1).max()) if t.size else float("nan")
    )
    lyap = arrays["lyapunov"]
    if lyap.size and np.all(np.isfinite(lyap)):
        out["lyapunov_initial"] = float(lyap[0])
        out["lyapunov_final"] = float(lyap[-1])
        out["lyapunov_max_increase"] = (
            float(max(0.0, np.max(np.diff(lyap)))) if lyap.size > 1 else 0.0
        )
    return out
