"""The dynamics of §II and the regressor computed by the compiled core, for controllers.

Two twins of the Python reference, for use inside a :class:`~ffadapt.control.Controller`
where an evaluation must cost little (both hold their workspaces, like Pinocchio's ``Data``):

* :class:`CompiledDynamics` — ``dyn = CompiledDynamics(robot)``, then ``d = dyn(q, v)``: the
  quantities of :func:`~ffadapt.dynamics.compute_dynamics` (``d.H``, ``d.H_em``,
  ``d.J_star_e``, ``d.H_star``, ...), as the same :class:`~ffadapt.dynamics.Dynamics`;
* :class:`CompiledRegressor` — the methods of :class:`~ffadapt.dynamics.Regressor`
  (``update``, ``set_reference_velocity``, ``set_reference_acceleration``, ``effort``,
  ``regressor_transpose``, ``regressor``, ``inertia``) evaluated in C++.

They agree with the Python functions to round-off (1e-12 relative, held by
``tests/test_compiled_dynamics.py``); the Python ones stay the specification. A call from
Python costs little more than its Pinocchio calls (``ffadapt bench`` reports the ratio as
``compute_dynamics_floor_ratio``), where :func:`~ffadapt.dynamics.compute_dynamics` pays
about a hundred numpy calls. Both need the compiled core
(:class:`~ffadapt.exceptions.BackendUnavailable` where it is not built)::

    from ffadapt.dynamics import CompiledDynamics, CompiledRegressor

    class MyController(Controller):
        def __init__(self, robot, ...):
            self.dynamics = CompiledDynamics(robot)
            ...

        def compute(self, measurement, reference, state):
            d = self.dynamics(measurement.q, measurement.v)
            phidot_ref = -np.linalg.pinv(d.H_em) @ d.H_e @ eta   # any §II quantity
            ...

The arrays of the :class:`~ffadapt.dynamics.Dynamics` a call returns are read-only views of
the evaluator's buffers, refreshed by its next call (one object, no allocation per call):
copy what is kept across calls.
"""

from __future__ import annotations

import weakref
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .. import _native
from ..exceptions import BackendUnavailable, ModelError
from ..robot.model import FreeFloatingRobot
from ..robot.urdf import to_xml
from ..validation import check_type
from .quantities import Dynamics
from .regressor import Regressor, UncertainBody

if TYPE_CHECKING:  # the build's stub, ffadapt/_core.pyi: the core's real signatures
    from .. import _core

_XML: weakref.WeakKeyDictionary[FreeFloatingRobot, str] = weakref.WeakKeyDictionary()


def core() -> ModuleType:
    """The ``ffadapt._core`` module; :class:`BackendUnavailable` saying how to build it."""
    if _native._core is None:
        raise BackendUnavailable(_native.BUILD_HINT)
    return _native._core


def inverted_xml(robot: FreeFloatingRobot) -> str:
    """The inverted chain's URDF XML, which the core parses (cached per robot)."""
    xml = _XML.get(robot)
    if xml is None:
        xml = _XML[robot] = to_xml(robot.inverted_urdf)
    return xml


def raw_inertias(model: pin.Model) -> np.ndarray:
    """(njoints, 10) body inertias as Pinocchio holds them.

    Each row is the mass [kg], the lever (3) [m] and the rotational inertia about the centre
    of mass (xx, xy, yy, xz, yz, zz) [kg m^2].
    """
    out = np.zeros((model.njoints, 10))
    for j, inertia in enumerate(model.inertias):
        I = inertia.inertia
        out[j, 0] = inertia.mass
        out[j, 1:4] = inertia.lever
        out[j, 4:] = (I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2])
    return out


def _check_structure(robot: FreeFloatingRobot, model: pin.Model, what: str) -> None:
    """``model`` has the kinematics of the robot's inverted chain (the XML the core parses)."""
    ref = robot.inverted_model
    same = (
        model.njoints == ref.njoints
        and list(model.names) == list(ref.names)
        and list(model.parents) == list(ref.parents)
        and all(
            np.array_equal(a.homogeneous, b.homogeneous)
            for a, b in zip(model.jointPlacements, ref.jointPlacements)
        )
    )
    if not same:
        raise ModelError(f"{what} does not have the kinematics of {robot.source}'s inverted chain")


def make_regressor(reg: Regressor) -> _core.Regressor:
    """The core's regressor for a Python :class:`~ffadapt.dynamics.regressor.Regressor`."""
    core()
    _check_structure(reg.robot, reg.known_model, "the regressor's known-link model")
    return _native._core.Regressor(
        inverted_xml(reg.robot),
        raw_inertias(reg.known_model),
        [b.joint_id for b in reg.bodies],
        [np.asarray(b.M, dtype=float) for b in reg.bodies],
    )


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class CompiledDynamics:
    """:func:`~ffadapt.dynamics.compute_dynamics` evaluated by the compiled core.

    Args:
        robot: the robot.
        model: another Pinocchio model of the inverted chain's structure (e.g. with
            estimated inertias), instead of ``robot.inverted_model``.

    Call it with the inverted-chain state ``(q, v)`` (7+n and 6+n numbers, as
    :class:`~ffadapt.control.Measurement` holds them); it returns its one
    :class:`~ffadapt.dynamics.Dynamics`, every field refreshed (module docstring).

    Raises:
        BackendUnavailable: the core is not built.
        ModelError: ``model`` is not of the robot's inverted chain.
    """

    def __init__(self, robot: FreeFloatingRobot, model: pin.Model | None = None) -> None:
        """Build the core's evaluator and the buffers it writes."""
        check_type(robot, FreeFloatingRobot, "robot")
        c = core()
        m = robot.inverted_model if model is None else model
        if model is not None:
            check_type(model, pin.Model, "model")
            _check_structure(robot, model, "model")
        nv, n = m.nv, m.nv - 6
        buffers = {
            "H": np.zeros((nv, nv)),
            "C": np.zeros((nv, nv)),
            "J_star_e": np.zeros((6, n)),
            "L_e": np.zeros(6),
            "H_star": np.zeros((n, n)),
            "c_star": np.zeros(n),
            "J_b": np.zeros((6, nv)),
            "J_star_b": np.zeros((6, n)),
        }
        self._core = c.Dynamics(
            inverted_xml(robot),
            raw_inertias(m),
            robot.base_link,
            robot.link_offsets[robot.base_link].homogeneous,
            buffers,
        )
        self._buffers = buffers  # the core writes into them
        view = {k: _read_only(a) for k, a in buffers.items()}
        H, C = view["H"], view["C"]
        self._dynamics = Dynamics(
            H=H, H_e=H[:6, :6], H_em=H[:6, 6:], H_m=H[6:, 6:],
            C=C, c_e=C[:6, :6], c_em=C[:6, 6:], c_me=C[6:, :6], c_m=C[6:, 6:],
            J_star_e=view["J_star_e"], L_e=view["L_e"], H_star=view["H_star"],
            c_star=view["c_star"], J_b=view["J_b"], J_star_b=view["J_star_b"],
        )  # fmt: skip

    def __call__(self, q: np.ndarray, v: np.ndarray) -> Dynamics:
        """Every quantity at ``(q, v)``.

        Raises:
            StateError: ``q`` or ``v`` of the wrong size or with a non-finite entry.
        """
        self._core.compute(q, v)
        return self._dynamics

    def time_floor(self, q: np.ndarray, v: np.ndarray, calls: int, repeat: int = 1) -> float:
        """Median time [s] of the Pinocchio calls of one evaluation, timed in C++."""
        return float(self._core.time_floor(q, v, calls, repeat))


class CompiledRegressor:
    """:class:`~ffadapt.dynamics.Regressor` with its evaluations in the compiled core.

    The same methods and results (round-off aside); the parameters and models stay the
    Python regressor's (``python``, whose ``parameters_from_urdf``, ``model_with`` and
    ``body_inertias`` it offers too).

    Args:
        robot: the robot, or a Python :class:`~ffadapt.dynamics.Regressor` to mirror.
        uncertain_links: as for the Python class (when ``robot`` is a robot).

    Raises:
        BackendUnavailable: the core is not built.
    """

    def __init__(
        self, robot: FreeFloatingRobot | Regressor, uncertain_links: tuple[str, ...] | None = None
    ) -> None:
        """Build (or take) the Python regressor and the core's twin of it."""
        core()
        if isinstance(robot, Regressor):
            reg = robot
        else:
            reg = Regressor(robot, uncertain_links)
        #: the Python regressor this one mirrors (the specification)
        self.python = reg
        self.robot: FreeFloatingRobot = reg.robot
        self.links: tuple[str, ...] = reg.links
        self.n_params: int = reg.n_params
        self.nv: int = reg.nv
        self.known_model: pin.Model = reg.known_model
        self.bodies: tuple[UncertainBody, ...] = reg.bodies
        self._core = make_regressor(reg)

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """As :meth:`Regressor.update` (``crba``, ``computeCoriolisMatrix``, Jacobians)."""
        self._core.update(q, v)

    def set_reference_velocity(self, v_r: np.ndarray) -> None:
        """As :meth:`Regressor.set_reference_velocity`."""
        self._core.set_reference_velocity(v_r)

    def set_reference_acceleration(self, a_r: np.ndarray) -> None:
        """As :meth:`Regressor.set_reference_acceleration`."""
        self._core.set_reference_acceleration(a_r)

    def effort(self, a: np.ndarray) -> np.ndarray:
        """``H(a) a_r + C(a) v_r`` (6+n,) at the ``v_r``, ``a_r`` set last [N, N m]."""
        return self._core.effort(a)

    def regressor_transpose(self, u: np.ndarray) -> np.ndarray:
        """``[Y; Z]^T u`` (p,) at the ``v_r``, ``a_r`` set last."""
        return self._core.regressor_transpose(u)

    def regressor(self, v_r: np.ndarray, a_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(W, Yfull)`` with ``H a_r + C v_r = W + Yfull @ a`` at the last :meth:`update`."""
        W, Y = self._core.regressor(v_r, a_r)
        return W, Y

    def inertia(self, a: np.ndarray) -> np.ndarray:
        """``H(q)`` (6+n, 6+n) with the parameters ``a`` at the last :meth:`update`."""
        return self._core.inertia(a)

    @property
    def H_known(self) -> np.ndarray:
        """(6+n, 6+n) the known links' inertia at the last :meth:`update`."""
        return self._core.H_known

    @property
    def C_known(self) -> np.ndarray:
        """(6+n, 6+n) the known links' Coriolis matrix at the last :meth:`update`."""
        return self._core.C_known

    def parameters_from_urdf(self) -> np.ndarray:
        """As :meth:`Regressor.parameters_from_urdf`."""
        return self.python.parameters_from_urdf()

    def model_with(self, a: np.ndarray) -> pin.Model:
        """As :meth:`Regressor.model_with`."""
        return self.python.model_with(a)

    def body_inertias(self, a: np.ndarray) -> np.ndarray:
        """As :meth:`Regressor.body_inertias` (a function of ``a`` alone)."""
        return self.python.body_inertias(a)
