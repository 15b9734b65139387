"""Desired end-effector trajectories (world frame).

A trajectory is any callable ``t -> Reference`` (pose, twist, acceleration); the paper's
inclined circle is :class:`InclinedCircle`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .controllers.base import Reference


@dataclass(frozen=True)
class InclinedCircle:
    """A circle of radius ``radius`` in the plane through ``start`` spanned by the world x
    axis ``u`` and the world y axis rotated by ``inclination`` about x, ``w`` (§IV: 0.30 m,
    30 deg), starting at ``start`` and at rest, orientation held constant at ``quat``.

    The point at angle θ is ``center + radius (cos(θ0 + θ) u + sin(θ0 + θ) w)``: the start
    is the circle's point at ``start_angle`` θ0, so the centre is
    ``start - radius (cos θ0 u + sin θ0 w)``.

    The angle θ(t) around the circle accelerates smoothly: its rate follows the smoothstep
    ``Ω (3u² - 2u³)``, ``u = t / ramp``, up to ``Ω = 2π / period`` at ``t = ramp``, then stays
    constant; so the desired velocity and acceleration start at zero and are continuous.

    Attributes:
        start: (3,) start point (the initial end-effector position) [m].
        quat: (4,) desired orientation (x y z w), constant.
        radius: [m]. inclination: [rad] about the world x axis. period: one revolution at
        full speed [s]. ramp: [s]. direction: +1 or -1 (sense of rotation). start_angle:
        θ0 [rad].
    """

    start: np.ndarray
    quat: np.ndarray
    radius: float = 0.30
    inclination: float = np.deg2rad(30.0)
    period: float = 10.0
    ramp: float = 2.0
    direction: float = 1.0
    start_angle: float = 0.0
    _u: np.ndarray = field(init=False, repr=False)
    _w: np.ndarray = field(init=False, repr=False)
    _center: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        u = np.array([1.0, 0.0, 0.0])
        c, s = np.cos(self.inclination), np.sin(self.inclination)
        w = np.array([0.0, c, s])
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_w", w)
        c0, s0 = np.cos(self.start_angle), np.sin(self.start_angle)
        center = np.asarray(self.start, dtype=float) - self.radius * (c0 * u + s0 * w)
        object.__setattr__(self, "_center", center)

    @property
    def center(self) -> np.ndarray:
        """Centre of the circle [m]."""
        return self._center

    def angle(self, t: float) -> tuple[float, float, float]:
        """θ [rad], θ̇ [rad/s], θ̈ [rad/s^2] at time ``t``."""
        Om = self.direction * 2.0 * np.pi / self.period
        T = self.ramp
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if T > 0.0 and t < T:
            u = t / T
            th = Om * T * (u**3 - 0.5 * u**4)
            dth = Om * (3 * u**2 - 2 * u**3)
            ddth = Om * (6 * u - 6 * u**2) / T
            return th, dth, ddth
        return Om * (t - 0.5 * T), Om, 0.0

    def __call__(self, t: float) -> Reference:
        th, dth, ddth = self.angle(t)
        c, s = np.cos(self.start_angle + th), np.sin(self.start_angle + th)
        r, u, w = self.radius, self._u, self._w
        pos = self._center + r * (c * u + s * w)
        vel = r * dth * (-s * u + c * w)
        acc = r * ddth * (-s * u + c * w) - r * dth**2 * (c * u + s * w)
        return Reference(
            pose=np.concatenate([pos, self.quat]),
            twist=np.concatenate([vel, np.zeros(3)]),
            accel=np.concatenate([acc, np.zeros(3)]),
        )

    def points(self, num: int = 200) -> np.ndarray:
        """(num, 3) points of the full circle, for plots and the replay."""
        th = np.linspace(0.0, 2 * np.pi, num)
        return self._center + self.radius * (
            np.outer(np.cos(th), self._u) + np.outer(np.sin(th), self._w)
        )
