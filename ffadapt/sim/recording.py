"""The rows of a run and its result: what is recorded at each sample.

:class:`Recorder` holds the preallocated run-file arrays; :class:`SimulationResult` is what a
closed loop returns (either backend); :func:`lyapunov_functions` gives the two Lyapunov
functions of a row; :func:`world_aligned` and :func:`world_momentum` express twists and
momentum in the world frame, as run files hold them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .schema import row_shapes


@dataclass
class SimulationResult:
    """Recorded samples of one run (arrays with time on axis 0), see :mod:`ffadapt.sim.schema`.

    Attributes:
        arrays: run-file arrays (``t``, ``base_pose``, ..., ``momentum``); ``a_true`` and
            ``param_names`` and ``metadata`` are added by the caller that knows them.
        complete: False if the run stopped early (diverged, interrupted).
        message: why it stopped early ("" if complete).
        stop_reason: the category of ``message`` (:data:`ffadapt.analysis.runfile.STOP_REASONS`; ""
            if complete).
        steps: integration steps taken.
        wall_time: [s].
        saturated_samples, saturated_per_joint: control samples (steps in continuous mode)
            whose command the actuators clipped, in all and per joint (None without an
            actuator model).
        controller_state: (N, state size) the controller's state at every row, when the
            loop was asked to keep it (Python loop; not part of the run file), else None.
    """

    arrays: dict[str, np.ndarray]
    complete: bool = True
    message: str = ""
    stop_reason: str = ""
    saturated_samples: int | None = None  # control samples with a clipped command
    saturated_per_joint: list[int] | None = None  # the same per joint, URDF order
    steps: int = 0
    wall_time: float = 0.0
    metadata: dict[str, object] = field(default_factory=dict)
    controller_state: np.ndarray | None = None  # (N, state size) when asked of the loop
    run: Any = None  # the validated ffadapt.analysis.runfile.Run (set by simulate())
    metrics: dict[str, float] = field(default_factory=dict)


class Recorder:
    """Preallocated rows of the keys the loop records (:func:`ffadapt.sim.schema.row_shapes`).

    Args:
        rows: capacity (the rows the run records when it completes).
        n: arm joints.
        p: entries of the controller's parameter estimate (0 if it has none).
        groups: the run's optional key groups (``"sensors"``, ``"actuators"``).

    Attributes:
        data: ``{key: (rows, *shape)}`` arrays, NaN until filled.
        k: rows filled.
    """

    def __init__(  # noqa: D107
        self, rows: int, n: int, p: int, groups: tuple[str, ...] = ()
    ) -> None:
        self.data = {
            key: np.full((rows, *shape), np.nan) for key, shape in row_shapes(n, groups, p).items()
        }
        self.k = 0

    def trimmed(self) -> dict[str, np.ndarray]:
        """Copies of the rows filled so far, by key."""
        return {key: val[: self.k].copy() for key, val in self.data.items()}


def lyapunov_functions(
    H: np.ndarray, s_full: np.ndarray, a_err: np.ndarray, Gamma: np.ndarray
) -> tuple[float, float]:
    """The two Lyapunov functions of a run, from the true inertia and the errors.

    Args:
        H: (6+n, 6+n) true inertia matrix of the inverted chain at the state.
        s_full: (6+n,) ``v_r - v = [s; s_q]`` (eqs. 10, 14), LOCAL.
        a_err: (p,) parameter error ``ã = a - â``.
        Gamma: (p, p) Γ, the inverse of the adaptation gain of (13).

    Returns:
        ``V = 1/2 s_full^T H s_full + 1/2 ã^T Γ ã`` — the function the exact reading
        certifies (``Vdot = -s^T Λ s - s_q^T Λ_q s_q``, DLS damping aside) — and the paper's
        eq. (15), ``V_15 = 1/2 s_q^T H* s_q + 1/2 ã^T Γ ã`` with the reduced inertia
        ``H* = H_m - H_em^T H_e^-1 H_em`` (eq. 6). The two agree while
        ``H_e s + H_em s_q = 0`` (then ``s_full^T H s_full = s_q^T H* s_q``), which the exact
        reading does not keep.
    """
    H_e, H_em, H_m = H[:6, :6], H[:6, 6:], H[6:, 6:]
    s_q = s_full[6:]
    H_star = H_m - H_em.T @ np.linalg.solve(H_e, H_em)
    parameter_term = 0.5 * a_err @ Gamma @ a_err
    return (
        float(0.5 * s_full @ H @ s_full + parameter_term),
        float(0.5 * s_q @ H_star @ s_q + parameter_term),
    )


def world_aligned(pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """A LOCAL twist (6,) of a frame at ``pose`` (x y z qx qy qz qw), world-aligned.

    Both 3-vectors are rotated by the frame's orientation.
    """
    R = pin.XYZQUATToSE3(pose).rotation
    return twist.reshape(2, 3).dot(R.T).ravel()


def world_momentum(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World linear momentum and angular momentum about the world origin."""
    pin.computeCentroidalMomentum(model, data, q, v)  # also computes the centre of mass
    h = data.hg  # about the centre of mass, world-aligned
    lx, ly, lz = h.linear.tolist()
    ax, ay, az = h.angular.tolist()
    cx, cy, cz = data.com[0].tolist()
    # angular momentum about the origin: h_ang + c x h_lin (np.cross costs tens of us)
    return np.array(
        [lx, ly, lz, ax + (cy * lz - cz * ly), ay + (cz * lx - cx * lz), az + (cx * ly - cy * lx)]
    )
