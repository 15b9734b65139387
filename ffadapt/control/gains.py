"""Controller gains (§IV) with validation, and the named gain sets."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dynamics.parameters import gamma_inv_from_paper
from ..exceptions import GainError

#: §IV: Γ⁻¹ of the base and target in the paper's order (m, r_g, I, products)
PAPER_GAMMA_INV_BASE = (5e2, 0.1, 0.1, 0.1, 50.0, 50.0, 50.0, 5e-4, 5e-4, 5e-4)
PAPER_GAMMA_INV_TARGET = (1e3, 0.1, 0.1, 0.1, 5e3, 5e3, 5e3, 5e-4, 5e-4, 5e-4)


def _spd(name: str, M: np.ndarray, size: int, allow_zero: bool = False) -> np.ndarray:
    try:
        M = np.asarray(M, dtype=float)
    except (TypeError, ValueError, OverflowError) as e:  # OverflowError: 10**400
        raise GainError(name, f"not a matrix or diagonal of numbers ({e})") from e
    if M.ndim == 1:
        M = np.diag(M)
    if M.shape != (size, size):
        raise GainError(name, f"shape {M.shape} but expected ({size}, {size})")
    if not np.all(np.isfinite(M)):
        raise GainError(name, "non-finite entry")
    if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise GainError(name, "not symmetric")
    eig = np.linalg.eigvalsh(M)
    if (eig[0] < 0.0) if allow_zero else (eig[0] <= 0.0):
        kind = "positive semi-definite" if allow_zero else "positive definite"
        raise GainError(name, f"not {kind} (smallest eigenvalue {eig[0]:.3g})")
    M = 0.5 * (M + M.T)
    M.setflags(write=False)
    return M


@dataclass(frozen=True)
class Gains:
    """Gains of eqs. (9)-(13).

    Attributes:
        K_v: (6, 6) output error gain of eq. (9) [1/s] (position rows, then orientation).
        Lambda: (6, 6) Cartesian reference-error gain of eq. (11) [kg/s-like].
        Lambda_q: (n, n) joint reference-error gain of eq. (12) [N m s], in URDF joint
            order (rows and columns as ``phi`` in run files; the controller maps it to the
            inverted chain's reversed order itself).
        Gamma_inv: (p, p) adaptation gain Γ⁻¹ of eq. (13), in the order of ``a``
            (:data:`ffadapt.dynamics.parameters.PARAM_NAMES`); must be positive definite so that
            Γ exists for the Lyapunov function.
        name: a label for files and plots.

    All are given as matrices or diagonals and are checked for shape, symmetry and positive
    definiteness (:class:`~ffadapt.exceptions.GainError` naming the gain).
    """

    K_v: np.ndarray
    Lambda: np.ndarray
    Lambda_q: np.ndarray
    Gamma_inv: np.ndarray
    name: str = "custom"
    n: int = field(default=7)
    n_params: int = field(default=20)

    def __post_init__(self) -> None:
        """Replace each gain by its checked, symmetrised, read-only matrix.

        Raises:
            GainError: a gain has a wrong shape, a non-finite entry, or is not symmetric
                positive definite.
        """
        object.__setattr__(self, "K_v", _spd("K_v", self.K_v, 6))
        object.__setattr__(self, "Lambda", _spd("Lambda", self.Lambda, 6))
        object.__setattr__(self, "Lambda_q", _spd("Lambda_q", self.Lambda_q, self.n))
        object.__setattr__(self, "Gamma_inv", _spd("Gamma_inv", self.Gamma_inv, self.n_params))

    @property
    def Gamma(self) -> np.ndarray:
        """Γ = (Γ⁻¹)⁻¹, the weight of the parameter error in the Lyapunov function."""
        return np.linalg.inv(self.Gamma_inv)

    @classmethod
    def paper(cls, n: int = 7) -> Gains:
        """The gains of §IV as printed.

        K_v = diag(20, 20, 20, 3000, 3000, 3000), Λ = 0.3 I, Λ_q = 0.2 I, the paper's Γ⁻¹. The
        orientation entries of K_v (0.33 ms time constant) need an integration step of about
        0.1 ms (docs/controller.md, "Gains and step").
        """
        return cls(
            K_v=np.array([20.0, 20.0, 20.0, 3000.0, 3000.0, 3000.0]),
            Lambda=np.full(6, 0.3),
            Lambda_q=np.full(n, 0.2),
            Gamma_inv=gamma_inv_from_paper(PAPER_GAMMA_INV_BASE, PAPER_GAMMA_INV_TARGET),
            name="paper",
            n=n,
        )

    @classmethod
    def practical(cls, n: int = 7, K_o: float = 20.0, feedback_scale: float = 10.0) -> Gains:
        """The gains of the ``practical`` scenario: §IV's, made realisable at a 1 ms step.

        The paper's K_v with its orientation entries lowered to ``K_o`` [1/s] (default 20, as
        the position entries), so that a 1 ms step and a 1 kHz controller can realise them,
        and Λ, Λ_q ``feedback_scale`` (default 10) times the paper's 0.3 and 0.2; Γ⁻¹ as
        printed. docs/controller.md, "Gains and step", says why.
        """
        g = cls.paper(n)
        return cls(
            K_v=np.array([20.0, 20.0, 20.0, K_o, K_o, K_o]),
            Lambda=feedback_scale * g.Lambda,
            Lambda_q=feedback_scale * g.Lambda_q,
            Gamma_inv=g.Gamma_inv,
            name="practical",
            n=n,
        )

    @classmethod
    def servicer(cls, n: int = 7, K_p: float = 8.0) -> Gains:
        """The practical gains with the position entries of K_v lowered to ``K_p`` [1/s].

        For a servicer's sensors (:class:`ffadapt.sim.navigation.ServicerSensors`), whose
        end-effector linear velocity is tracked from 20 Hz vision positions with about 0.1 s
        of lag: at 20 1/s the position loop's bandwidth is above the velocity measurement's
        and the loop goes unstable (docs/studies.md measures it); 8 1/s runs the paper's
        scenario at every noise level of the study. Orientation (20 1/s, from the gyro), Λ,
        Λ_q and Γ⁻¹ as in :meth:`practical`.
        """
        g = cls.practical(n)
        return cls(
            K_v=np.array([K_p, K_p, K_p, 20.0, 20.0, 20.0]),
            Lambda=g.Lambda,
            Lambda_q=g.Lambda_q,
            Gamma_inv=g.Gamma_inv,
            name="servicer",
            n=n,
        )

    def to_dict(self) -> dict[str, object]:
        """Diagonals (or full matrices when not diagonal) for run-file metadata."""

        def enc(M: np.ndarray) -> object:
            return (
                np.diag(M).tolist()
                if np.count_nonzero(M - np.diag(np.diag(M))) == 0
                else M.tolist()
            )

        return {
            "name": self.name,
            "K_v": enc(self.K_v),
            "Lambda": enc(self.Lambda),
            "Lambda_q": enc(self.Lambda_q),
            "Gamma_inv": enc(self.Gamma_inv),
        }


GAIN_SETS = {"paper": Gains.paper, "practical": Gains.practical, "servicer": Gains.servicer}
