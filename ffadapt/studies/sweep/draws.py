"""The draws of a sweep: one sampled target and base error each, from its own seed.

Draw ``i`` is sampled from ``default_rng(SeedSequence(seed, spawn_key=(i,)))``, so it depends
on the configuration's seed and its index only (see :mod:`ffadapt.studies.sweep`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...exceptions import ConfigError
from .config import MAX_REDRAWS, SweepConfig, _triangle

#: the drawn parameters, one column each (physical form: mass [kg], principal moments
#: [kg m^2], principal-axes quaternion x y z w, CoM offsets [m]; base_true_ratio = true /
#: planned base mass and inertia)
DRAW_COLUMNS = (
    "target_mass",
    "target_Ixx",
    "target_Iyy",
    "target_Izz",
    "target_qx",
    "target_qy",
    "target_qz",
    "target_qw",
    "target_com_x",
    "target_com_y",
    "target_com_z",
    "base_true_ratio",
    "base_com_x",
    "base_com_y",
    "base_com_z",
)


@dataclass(frozen=True)
class Draw:
    """One sampled target and base error (physical form).

    Attributes:
        index: position in the sweep.
        target_mass: [kg].
        target_inertia: principal moments about the CoM [kg m^2] (3,).
        target_rotation: quaternion x y z w of the principal axes in the target link frame.
        target_com: CoM offset from the geometric centre, target link frame [m] (3,).
        base_true_ratio: true / planned base mass and inertia (§IV: 0.8).
        base_com: true base CoM offset from the geometric centre, base link frame [m] (3,).
    """

    index: int
    target_mass: float
    target_inertia: tuple[float, float, float]
    target_rotation: tuple[float, float, float, float]
    target_com: tuple[float, float, float]
    base_true_ratio: float
    base_com: tuple[float, float, float]

    def columns(self) -> dict[str, float]:
        """The values of :data:`DRAW_COLUMNS`."""
        values = (
            self.target_mass,
            *self.target_inertia,
            *self.target_rotation,
            *self.target_com,
            self.base_true_ratio,
            *self.base_com,
        )
        return dict(zip(DRAW_COLUMNS, values, strict=True))

    def target_inertia_matrix(self) -> np.ndarray:
        """Inertia about the CoM in the target link frame [kg m^2] (3, 3)."""
        R = _quaternion_matrix(np.asarray(self.target_rotation))
        return R @ np.diag(self.target_inertia) @ R.T


def draw_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of draw ``index``: ``SeedSequence(seed).spawn(n)[index]`` for any n."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def make_draw(config: SweepConfig, index: int) -> Draw:
    """Draw ``index`` of the sweep (a function of ``config.seed`` and ``index`` only)."""
    rng = np.random.default_rng(draw_seed(config.seed, index))
    t, b = config.target, config.base
    mass = t.mass.sample(rng)
    for _ in range(MAX_REDRAWS):  # redraw triples that are not a rigid body's
        moments = np.array([t.Ixx.sample(rng), t.Iyy.sample(rng), t.Izz.sample(rng)])
        if _triangle(moments):
            break
    else:  # pragma: no cover - excluded by the acceptance check of the configuration
        raise ConfigError(f"draw {index}: no principal moments satisfying the triangle inequality")
    if t.random_rotation:  # uniform on SO(3): a normalised 4-D Gaussian
        q = rng.standard_normal(4)
        q = q / np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
    else:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    target_com = (t.com_x.sample(rng), t.com_y.sample(rng), t.com_z.sample(rng))
    ratio = b.true_ratio.sample(rng)
    base_com = (b.com_x.sample(rng), b.com_y.sample(rng), b.com_z.sample(rng))
    return Draw(
        index, mass, tuple(moments.tolist()), tuple(q.tolist()), target_com, ratio, base_com
    )


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def draw_parameters(
    draw: Draw, a_true: np.ndarray, a_nominal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's parameter vectors (20,) = [base, target] with the draw applied.

    Planned: the scenario's (the paper's: base of Table III, CoM at the geometric centre,
    target zero). True: the planned base's mass and inertia about its CoM times
    ``base_true_ratio`` (§IV: 0.8), with its CoM at the drawn offset; the drawn target.
    ``a_true`` is not used (kept for a uniform signature with evaluators of other kinds).
    """
    from ...dynamics.parameters import dynamic_to_physical, physical_to_dynamic

    nominal = np.asarray(a_nominal, dtype=float).copy()
    m_b, _, I_b = dynamic_to_physical(nominal[:10])
    r = draw.base_true_ratio
    true = np.concatenate(
        [
            physical_to_dynamic(r * m_b, draw.base_com, r * I_b),
            physical_to_dynamic(draw.target_mass, draw.target_com, draw.target_inertia_matrix()),
        ]
    )
    return true, nominal
