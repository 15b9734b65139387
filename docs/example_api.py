"""The README's Python example (run by tests/test_readme_example.py with a short duration)."""

import numpy as np

import ffadapt
from ffadapt.analysis import load_run, save_run
from ffadapt.control import Controller, ControlOutput
from ffadapt.scenarios import get_scenario, simulate

DURATION = 2.0  # [s]

# load a chaser: the paper's (shipped in the package), or any serial arm's URDF
robot = ffadapt.FreeFloatingRobot.from_urdf(ffadapt.paper.CHASER_URDF, "ee", target_link="target")
print(robot.joint_names, robot.inverted_joint_names, f"{robot.total_mass:.1f} kg")

# a scenario: §IV of the paper (true and planned parameters, start, circle) with gains that a
# 1 kHz controller can realise ("paper" has every gain as printed and needs a 0.1 ms step)
scenario = get_scenario("practical")
q, v = scenario.initial_state()  # inverted chain: end-effector pose, reversed joints
dyn = ffadapt.compute_dynamics(scenario.robot, q, v)
print("sigma_min(J*_e) =", np.linalg.svd(dyn.J_star_e, compute_uv=False)[-1])

# the paper's controller (adapt=False gives the non-adaptive baseline)
adaptive = simulate(scenario, adapt=True, duration=DURATION)
print("adaptive: final position error", adaptive.metrics["final_position_error"], "m")


# your own controller: a joint-space PD that holds the initial joint angles
class JointPD(Controller):
    def __init__(self, robot, phi_ref, kp=200.0, kd=100.0):
        self.robot, self.phi_ref, self.kp, self.kd = robot, phi_ref, kp, kd

    def state_size(self):
        return 0

    def initial_state(self, measurement, reference):
        return np.zeros(0)

    def compute(self, measurement, reference, state):
        phi = self.robot.phi_from_inverted(measurement.q[7:])  # URDF order and sign
        dphi = self.robot.phi_from_inverted(measurement.v[6:])
        tau = self.kp * (self.phi_ref - phi) - self.kd * dphi  # [N m], URDF order and sign
        return ControlOutput(tau=tau, state_derivative=np.zeros(0))


pd = simulate(scenario, controller=JointPD(scenario.robot, scenario.phi0), duration=DURATION)

# read the result: a validated run file, time on axis 0, world frame, URDF joint order
save_run("pd_trajectory.npz", pd.run)
run = load_run("pd_trajectory.npz")
print(run.t.shape, run.ee_pose[-1], run.phi[-1], np.abs(run.momentum).max())
