"""Desired end-effector trajectories (world frame).

A trajectory is any callable ``t -> Reference`` (pose, twist, acceleration); the paper's
inclined circle is :class:`InclinedCircle`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..control.signals import Reference
from ..exceptions import ConfigError
from ..validation import brief, check_type, check_unit_quaternion, check_vector, finite_real, real


def _smootherstep(t: float, T: float) -> tuple[float, float, float]:
    """``s(t) = u^3 (10 - 15 u + 6 u^2)``, ``u = t / T`` clipped to [0, 1], and ``ṡ``, ``s̈``.

    0 before, 1 after, twice continuously differentiable.
    """
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if T <= 0.0 or t >= T:
        return 1.0, 0.0, 0.0
    u = t / T
    return (
        u**3 * (10.0 - 15.0 * u + 6.0 * u * u),
        30.0 * u * u * (1.0 - u) ** 2 / T,
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2,
    )


def _sine(t: float, amplitude: float, frequency: float, ramp: float) -> tuple[float, float, float]:
    """``A s(t) sin(2π f t)`` with the smootherstep envelope ``s`` over ``ramp``, and its rates.

    Value and first two derivatives are zero at rest, so a run can start from rest.
    """
    s, ds, dds = _smootherstep(t, ramp)
    om = 2.0 * np.pi * frequency
    sn, cs = np.sin(om * t), np.cos(om * t)
    return (
        amplitude * s * sn,
        amplitude * (ds * sn + s * om * cs),
        amplitude * (dds * sn + 2.0 * ds * om * cs - s * om * om * sn),
    )


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@dataclass(frozen=True)
class Excitation:
    """Sinusoids superposed on the circle to excite the parameters (persistent excitation).

    * radius: ``r(t) = r_0 + A_r s(t) sin(2π f_r t)``;
    * orientation: ``R_d(t) = R_0 R_x(θ_1) R_y(θ_2) R_z(θ_3)``, ``θ_i(t) = A_i s(t)
      sin(2π f_i t)`` (angles about the desired frame's own axes, in that order);

    with ``s`` the smootherstep envelope over ``ramp`` seconds (so the desired motion starts
    at rest and is C² in time). Angular velocity and acceleration are exact: in the frame of
    ``R_0``, ``ω' = a_1 + a_2 + a_3`` with ``a_1 = e_x θ̇_1``, ``a_2 = R_x e_y θ̇_2``,
    ``a_3 = R_x R_y e_z θ̇_3``, and ``ω̇' = e_x θ̈_1 + R_x e_y θ̈_2 + R_x R_y e_z θ̈_3 + a_1 × a_2
    + (a_1 + a_2) × a_3``.

    Attributes:
        radius_amplitude: A_r [m] (< the circle's radius).
        radius_frequency: f_r [Hz].
        orientation_amplitude: (A_1, A_2, A_3) [rad].
        orientation_frequency: (f_1, f_2, f_3) [Hz].
        ramp: envelope duration [s].
    """

    radius_amplitude: float = 0.0
    radius_frequency: float = 0.0
    orientation_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation_frequency: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ramp: float = 2.0

    def __post_init__(self) -> None:
        """Refuse settings that are not finite numbers >= 0; store the triples as floats.

        Raises:
            ConfigError: a setting is not a number, negative or not finite, or an
                orientation setting does not have three entries.
        """
        for name in ("orientation_amplitude", "orientation_frequency"):
            value = getattr(self, name)
            if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list, np.ndarray)):
                raise ConfigError(f"excitation {name} = {brief(value)}: expected three numbers")
            if len(value) != 3:
                raise ConfigError(f"excitation {name} = {brief(value)}: expected three numbers")
        values = {
            "radius_amplitude": [self.radius_amplitude],
            "radius_frequency": [self.radius_frequency],
            "orientation_amplitude": list(self.orientation_amplitude),
            "orientation_frequency": list(self.orientation_frequency),
            "ramp": [self.ramp],
        }
        checked = {
            name: [finite_real(x, f"excitation {name}", low=0.0) for x in vals]
            for name, vals in values.items()
        }
        for name in ("radius_amplitude", "radius_frequency", "ramp"):
            object.__setattr__(self, name, checked[name][0])
        object.__setattr__(self, "orientation_amplitude", tuple(checked["orientation_amplitude"]))
        object.__setattr__(self, "orientation_frequency", tuple(checked["orientation_frequency"]))

    def radius(self, t: float, r0: float) -> tuple[float, float, float]:
        """``r``, ``ṙ``, ``r̈`` at ``t`` [m, m/s, m/s^2] around the radius ``r0``."""
        r, dr, ddr = _sine(t, self.radius_amplitude, self.radius_frequency, self.ramp)
        return r0 + r, dr, ddr

    def orientation(self, t: float, quat0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired quaternion (x y z w), world angular velocity and acceleration at ``t``."""
        th = [
            _sine(t, a, f, self.ramp)
            for a, f in zip(self.orientation_amplitude, self.orientation_frequency)
        ]
        Rx, Ry, Rz = (_rot(i, th[i][0]) for i in range(3))
        ex, ey, ez = np.eye(3)
        a1 = ex * th[0][1]
        a2 = Rx @ ey * th[1][1]
        RxRy = Rx @ Ry
        a3 = RxRy @ ez * th[2][1]
        dw = ex * th[0][2] + Rx @ ey * th[1][2] + RxRy @ ez * th[2][2]
        dw = dw + np.cross(a1, a2) + np.cross(a1 + a2, a3)
        R0 = pin.Quaternion(quat0[3], quat0[0], quat0[1], quat0[2]).toRotationMatrix()
        R = R0 @ RxRy @ Rz
        q = pin.Quaternion(R)
        q.normalize()
        quat = np.array([q.x, q.y, q.z, q.w])
        if quat @ quat0 < 0:  # the same hemisphere as the start, for continuity
            quat = -quat
        return quat, R0 @ (a1 + a2 + a3), R0 @ dw

    def to_dict(self) -> dict[str, object]:
        """The settings by name, for run-file metadata."""
        return {
            "radius_amplitude": self.radius_amplitude,
            "radius_frequency": self.radius_frequency,
            "orientation_amplitude": list(self.orientation_amplitude),
            "orientation_frequency": list(self.orientation_frequency),
            "ramp": self.ramp,
        }


@dataclass(frozen=True)
class InclinedCircle:
    """The paper's desired path (§IV: 0.30 m, 30 deg): a circle in an inclined plane.

    A circle of radius ``radius`` in the plane through ``start`` spanned by the world x axis
    ``u`` and the world y axis rotated by ``inclination`` about x, ``w``, starting at
    ``start`` and at rest, orientation held constant at ``quat``.

    The point at angle θ is ``center + radius (cos(θ0 + θ) u + sin(θ0 + θ) w)``: the start
    is the circle's point at ``start_angle`` θ0, so the centre is
    ``start - radius (cos θ0 u + sin θ0 w)``.

    The angle θ(t) around the circle accelerates smoothly: its rate follows the smoothstep
    ``Ω (3u² - 2u³)``, ``u = t / ramp``, up to ``Ω = 2π / period`` at ``t = ramp``, then stays
    constant; so the desired velocity and acceleration start at zero and are continuous.

    Attributes:
        start: (3,) start point (the initial end-effector position) [m].
        quat: (4,) desired orientation (x y z w), constant.
        radius: [m].
        inclination: [rad] about the world x axis.
        period: one revolution at full speed [s].
        ramp: [s].
        direction: +1 or -1 (sense of rotation).
        start_angle: θ0 [rad].
        excitation: sinusoids superposed on the radius and the orientation
            (:class:`Excitation`), or None for the paper's circle at constant orientation.
    """

    start: np.ndarray
    quat: np.ndarray
    radius: float = 0.30
    inclination: float = np.deg2rad(30.0)
    period: float = 10.0
    ramp: float = 2.0
    direction: float = 1.0
    start_angle: float = 0.0
    excitation: Excitation | None = None
    _u: np.ndarray = field(init=False, repr=False)
    _w: np.ndarray = field(init=False, repr=False)
    _center: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Check the settings; fix the plane's axes ``u``, ``w`` and the centre.

        Raises:
            ConfigError: a setting that is not a finite number, a radius or period that is
                not positive, a negative ramp, a direction other than +1 or -1, an excitation
                that is not an :class:`Excitation` or whose radius amplitude is not below the
                radius (the radius would reach zero or below).
            StateError: ``start`` is not 3 finite numbers, ``quat`` not a unit quaternion.
        """
        object.__setattr__(self, "start", check_vector(self.start, 3, "circle start"))
        quat = check_vector(self.quat, 4, "circle quat")
        check_unit_quaternion(quat, "circle quat")
        object.__setattr__(self, "quat", quat)
        for name, positive, low in (("radius", True, None), ("inclination", False, None),
                                    ("period", True, None), ("ramp", False, 0.0),
                                    ("start_angle", False, None)):  # fmt: skip
            value = finite_real(getattr(self, name), f"circle {name}", positive=positive, low=low)
            object.__setattr__(self, name, value)
        direction = real(self.direction, "circle direction")
        if direction not in (1.0, -1.0):
            raise ConfigError(f"circle direction = {brief(self.direction)}: expected +1 or -1")
        object.__setattr__(self, "direction", direction)
        e = self.excitation
        if e is not None:
            check_type(e, Excitation, "circle excitation")
            if e.radius_amplitude >= self.radius:
                raise ConfigError(
                    f"circle excitation: radius amplitude {e.radius_amplitude:g} m is not below "
                    f"the radius {self.radius:g} m"
                )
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

    @property
    def u(self) -> np.ndarray:
        """(3,) the plane's first axis, the world x axis."""
        return self._u

    @property
    def w(self) -> np.ndarray:
        """(3,) the plane's second axis, the world y axis turned by ``inclination`` about x."""
        return self._w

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
        """The desired pose, twist and acceleration at time ``t`` [s] (world frame)."""
        th, dth, ddth = self.angle(t)
        c, s = np.cos(self.start_angle + th), np.sin(self.start_angle + th)
        u, w = self.u, self.w
        e = self.excitation
        r, dr, ddr = (self.radius, 0.0, 0.0) if e is None else e.radius(t, self.radius)
        # p = centre + r(t) (c u + s w): radial unit vector n = c u + s w, tangent m
        n, m = c * u + s * w, -s * u + c * w
        pos = self._center + r * n
        vel = dr * n + r * dth * m
        acc = (ddr - r * dth**2) * n + (2.0 * dr * dth + r * ddth) * m
        if e is None:
            quat, omega, alpha = self.quat, np.zeros(3), np.zeros(3)
        else:
            quat, omega, alpha = e.orientation(t, self.quat)
        return Reference(
            pose=np.concatenate([pos, quat]),
            twist=np.concatenate([vel, omega]),
            accel=np.concatenate([acc, alpha]),
        )

    def points(self, num: int = 200) -> np.ndarray:
        """(num, 3) points of the full circle, for plots and the replay."""
        th = np.linspace(0.0, 2 * np.pi, num)
        return self._center + self.radius * (
            np.outer(np.cos(th), self.u) + np.outer(np.sin(th), self.w)
        )
