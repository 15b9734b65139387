"""What the benchmark times: one robot with its controller and simulators at a fixed state.

A :class:`Case` is made from a scenario or for a synthetic arm of ``n`` joints;
:class:`JointPD` is the README's own controller, the benchmark's user controller.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.adaptive import AdaptiveController
from ..control.controller import Controller, ControlOutput
from ..control.gains import Gains
from ..control.signals import Measurement, Reference
from ..dynamics.regressor import Regressor
from ..robot.model import FreeFloatingRobot
from ..sim.loop import Simulator
from ..sim.settings import RunSettings
from ..sim.trajectory import InclinedCircle


class JointPD(Controller):
    """The README's example controller (docs/example_api.py): a joint-space PD in Python.

    It holds the joint angles ``phi_ref`` (URDF order and sign) with gains ``kp`` [N m/rad]
    and ``kd`` [N m s/rad]. The method bodies are the README's (a test holds them equal), so
    that the benchmark times what a user's first controller costs on the compiled plant.
    """

    def __init__(  # noqa: D107
        self, robot: FreeFloatingRobot, phi_ref: np.ndarray, kp: float = 200.0, kd: float = 100.0
    ) -> None:
        self.robot, self.phi_ref, self.kp, self.kd = robot, phi_ref, kp, kd

    def state_size(self) -> int:
        """No state."""
        return 0

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The empty state."""
        return np.zeros(0)

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """``tau = kp (phi_ref - phi) - kd dphi``."""
        phi = self.robot.phi_from_inverted(measurement.q[7:])  # URDF order and sign
        dphi = self.robot.phi_from_inverted(measurement.v[6:])
        tau = self.kp * (self.phi_ref - phi) - self.kd * dphi  # [N m], URDF order and sign
        return ControlOutput(tau=tau, state_derivative=np.zeros(0))


@dataclass
class Case:
    """One robot with its controller and simulators at a fixed state, for timing."""

    name: str
    robot: FreeFloatingRobot
    regressor: Regressor
    controller: AdaptiveController
    plant: pin.Model
    trajectory: Callable[[float], Reference]
    q: np.ndarray
    v: np.ndarray
    t: float = 0.5  # [s] time of the reference used (inside the trajectory's ramp)

    def floor_calls(self) -> tuple[list[str], Callable[[], None]]:
        """The Pinocchio calls of one controller evaluation, described and as a callable."""
        reg = self.regressor
        m, d = reg.known_model, reg.known_model.createData()
        q, v = self.q, self.v
        moving = [b.joint_id for b in reg.bodies if b.joint_id != 1]
        names = [f"crba (nv={m.nv})", "computeCoriolisMatrix"]
        for jid in moving:
            names += [f"getJointJacobian(joint {jid}, LOCAL)",
                      f"getJointJacobianTimeVariation(joint {jid}, LOCAL)"]  # fmt: skip
        crba, coriolis, getJ, getdJ, LOCAL = (
            pin.crba, pin.computeCoriolisMatrix, pin.getJointJacobian,
            pin.getJointJacobianTimeVariation, pin.LOCAL,
        )  # fmt: skip

        def floor() -> None:
            crba(m, d, q)
            coriolis(m, d, q, v)
            for jid in moving:
                getJ(m, d, jid, LOCAL)
                getdJ(m, d, jid, LOCAL)

        return names, floor

    def items(self, with_sampled: bool = True) -> dict[str, Callable[[], object]]:
        """The callables timed for this case (floors, controller, steps)."""
        _, floor = self.floor_calls()
        pd = self.plant.createData()
        q, v, plant = self.q, self.v, self.plant
        tau = np.zeros(plant.nv)
        ctrl, ref = self.controller, self.trajectory(self.t)
        meas = Measurement(self.t, q, v)
        xc = ctrl.initial_state(meas, ref)
        out: dict[str, Callable[[], object]] = {
            "floor_controller": floor,
            "floor_plant": lambda: pin.aba(plant, pd, q, v, tau),
            "controller": lambda: ctrl.compute(meas, ref, xc),
            "rk4_continuous": self._step(xc, "continuous"),
        }
        if with_sampled:
            out["rk4_sampled_1khz"] = self._step(xc, "sampled")
        return out

    def _step(self, xc: np.ndarray, mode: str) -> Callable[[], object]:
        """One loop iteration of :class:`Simulator` (controller at t, RK4 step to t + dt).

        Each call starts from the same fixed state, the time advancing by dt per call.
        """
        dt = 1e-3  # [s]
        settings = RunSettings(dt=dt, duration=dt, mode=mode,
                               control_rate=1000.0 if mode == "sampled" else None)  # fmt: skip
        sim = Simulator(self.robot, self.plant, self.controller, self.trajectory, settings)
        q, v = self.q, self.v
        k = [0]

        def step() -> object:
            t = self.t + k[0] * dt
            k[0] += 1
            out, _ = sim._control(t, q, v, xc)
            if mode == "sampled":
                return sim._rk4_step(t, q, v, xc, out, None)
            return sim._rk4_step(t, q, v, xc, None, out, self.t + k[0] * dt)

        return step


def _case_from_scenario(sc: Any) -> Case:
    q, v = sc.initial_state()
    return Case(sc.name, sc.robot, sc.regressor, sc.controller(adapt=True), sc.plant_model(),
                sc.trajectory(), q, v)  # fmt: skip


def synthetic_arm_urdf(n: int, link_length: float = 0.3) -> str:
    """URDF of the paper's base and target joined by a serial arm of ``n`` revolute joints.

    Joints alternate between the z axis (roll) and the y axis (pitch), one every
    ``link_length`` along z; each link is the paper's (3.3 kg, 0.0056 kg m² per axis); the
    end-effector link ``ee`` is massless and holds the target 0.464 m beyond it.
    """
    box = "1.014 0.926 0.828"
    parts = [
        f'<robot name="arm{n}">',
        '<link name="base"><inertial><origin xyz="0.05 0 0.05"/><mass value="168"/>'
        '<inertia ixx="21.6" ixy="0" ixz="0" iyy="24" iyz="0" izz="26.4"/></inertial>'
        f'<visual><geometry><box size="{box}"/></geometry></visual></link>',
    ]
    parent = "base"
    for j in range(1, n + 1):
        xyz = "0.3 0 0.464" if j == 1 else f"0 0 {link_length}"
        axis = "0 0 1" if j % 2 else "0 1 0"
        parts.append(
            f'<joint name="joint{j}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{j}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-6.283" upper="6.283" velocity="1.5" effort="50"/></joint>'
            f'<link name="link{j}"><inertial><origin xyz="0 0 {link_length / 2}"/>'
            '<mass value="3.3"/><inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" '
            'izz="0.0056"/></inertial></link>'
        )
        parent = f"link{j}"
    parts += [
        f'<joint name="flange" type="fixed"><parent link="{parent}"/><child link="ee"/>'
        f'<origin xyz="0 0 {link_length}"/></joint><link name="ee"/>',
        '<joint name="grasp" type="fixed"><parent link="ee"/><child link="target"/>'
        '<origin xyz="0 0 0.464"/></joint>',
        '<link name="target"><inertial><origin xyz="0.05 0 -0.05"/><mass value="140"/>'
        '<inertia ixx="18" ixy="0" ixz="0" iyy="20" iyz="0" izz="22"/></inertial>'
        f'<visual><geometry><box size="{box}"/></geometry></visual></link>',
        "</robot>",
    ]
    return "\n".join(parts)


def arm_case(n: int) -> Case:
    """A :class:`Case` for the synthetic arm of ``n`` joints (paper gains, planned model)."""
    from ..scenarios.scenario import planned_parameters

    robot = FreeFloatingRobot.from_string(synthetic_arm_urdf(n), "ee", target_link="target")
    reg = Regressor(robot)
    a_true = reg.parameters_from_urdf()
    ctrl = AdaptiveController(robot, Gains.practical(n), planned_parameters(a_true), regressor=reg)
    phi = 0.5 * np.sin(1.0 + np.arange(n))  # [rad] away from the straight, singular arm
    q_b = robot.base_configuration(np.array([0.0, 0, 0, 0, 0, 0, 1]), phi)
    q, _ = robot.to_inverted(q_b)
    traj = InclinedCircle(start=q[:3].copy(), quat=q[3:7].copy())
    return Case(
        f"arm{n}",
        robot,
        reg,
        ctrl,
        reg.model_with(a_true),
        traj,
        q,
        np.zeros(robot.inverted_model.nv),
    )


# --------------------------------------------------------------------------- the benchmark
