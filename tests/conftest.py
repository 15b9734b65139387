"""Shared fixtures: the paper's chaser, a chaser built on the Franka panda arm, a seeded rng.

Both robots are session-scoped (built once, ~20 ms each): tests must not modify their models,
and create their own Pinocchio ``Data`` where they need one.
"""

from __future__ import annotations

import os
import signal
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import settings

from ffadapt.robot import FreeFloatingRobot, box_link, mount_arm
from ffadapt.robot import urdf as U
from ffadapt.scenarios.paper import load_paper_chaser

#: example-robot-data (a dependency of ffadapt) ships its URDFs under the cmeel prefix; its
#: 6.x wheel has no Python module to ask for the path, so look in site-packages
PANDA_URDF_SUFFIX = "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"

# Hypothesis profiles (tests/test_fuzz.py): "ci", the default, derandomised so that every run
# sees the same examples; "dev" (HYPOTHESIS_PROFILE=dev) randomised with ten times as many
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# Ctrl-C as a terminal delivers it: a suite started as a background job (`cmd &`, `nohup`)
# inherits SIGINT ignored, which the commands it starts would inherit too; the Ctrl-C tests
# are about Python's default handler, so the suite runs with it whatever started it
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: the panda chaser's end-effector: the tool centre point of the hand
PANDA_EE = "panda_hand_tcp"

ROBOT_NAMES = ("paper", "panda")


def panda_urdf_path() -> Path:
    """Path of example-robot-data's panda URDF in the running interpreter's site-packages."""
    candidates = {Path(sysconfig.get_paths()[k]) for k in ("purelib", "platlib")}
    for site in candidates:
        path = site / PANDA_URDF_SUFFIX
        if path.is_file():
            return path
    pytest.skip(f"example-robot-data's panda URDF not found under {sorted(map(str, candidates))}")


def build_panda_chaser() -> FreeFloatingRobot:
    """The panda arm on the paper's base satellite (168 kg), holding the paper's target."""
    arm = U.read_urdf(panda_urdf_path())
    urdf = mount_arm(
        arm,
        "panda_link0",
        PANDA_EE,
        base=box_link(
            "base", 168.0, (1.014, 0.926, 0.828), com=(0.05, 0.0, 0.05), inertia=(21.6, 24.0, 26.4)
        ),
        mount_xyz=(0.3, 0.0, 0.414),
        target=box_link(
            "target",
            140.0,
            (1.014, 0.926, 0.828),
            com=(0.05, 0.0, -0.05),
            inertia=(18.0, 20.0, 22.0),
        ),
        grasp_xyz=(0.0, 0.0, 0.45),
        name="panda_chaser",
    )
    return FreeFloatingRobot(urdf, ee_link=PANDA_EE, target_link="target", source="panda_chaser")


@pytest.fixture(scope="session")
def paper_chaser() -> FreeFloatingRobot:
    return load_paper_chaser()


@pytest.fixture(scope="session")
def panda_chaser() -> FreeFloatingRobot:
    return build_panda_chaser()


@pytest.fixture(params=ROBOT_NAMES)
def robot(request: pytest.FixtureRequest) -> FreeFloatingRobot:
    """Each robot in turn: every check on ``robot`` must hold for both."""
    return request.getfixturevalue(f"{request.param}_chaser")


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed, so that every test sees the same states."""
    return np.random.default_rng(20240607)


def rkmk4_step(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of the free dynamics ``vdot = aba(q, v, tau)`` on the manifold.

    Runge-Kutta-Munthe-Kaas: RK4 on the displacement ``u`` with ``q(u) = integrate(q, u)``
    and ``udot = dIntegrate_du(q, u)^-1 v``. The naive scheme that adds tangent vectors taken
    at different stage configurations ignores that correction and is only second order in
    the root pose: from a random state at 0.1 to 0.3 times ``random_state``'s velocities it
    let the world momentum drift by 1e-10 to 7e-8 relative over 1 s at dt = 1 ms, this
    scheme by < 1e-12.
    """

    def rates(u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        J = pin.dIntegrate(model, q, u, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(J, w), pin.aba(model, data, pin.integrate(model, q, u), w, tau)

    k1u, k1v = rates(np.zeros(model.nv), v)
    k2u, k2v = rates(0.5 * dt * k1u, v + 0.5 * dt * k1v)
    k3u, k3v = rates(0.5 * dt * k2u, v + 0.5 * dt * k2v)
    k4u, k4v = rates(dt * k3u, v + dt * k3v)
    u = dt / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
    return pin.integrate(model, q, u), v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


@pytest.fixture(scope="session")
def rk4_step():
    """The integrator step :func:`rkmk4_step` (a fixture so that test modules share it)."""
    return rkmk4_step


def momentum_state(scenario, rng: np.random.Generator, h_world: np.ndarray | None = None):
    """A random inverted-chain state whose world momentum (true model) is ``h_world`` (default 0).

    Random configuration and joint rates; the end-effector twist solves the momentum
    equation ``H_e xdot_e + H_em phidot = X(q) h`` (eq. 4 with the world-to-root map).
    """
    from ffadapt.dynamics.momentum import world_to_root_momentum_map

    robot = scenario.robot
    qb, vb = robot.random_state(rng, velocity_scale=0.1)
    q, v = robot.to_inverted(qb, vb)
    model = scenario.plant_model()
    H = pin.crba(model, model.createData(), q)
    L = np.zeros(6) if h_world is None else world_to_root_momentum_map(q[:7]) @ h_world
    v[:6] = np.linalg.solve(H[:6, :6], L - H[:6, 6:] @ v[6:])
    return q, v


@pytest.fixture(scope="session")
def practical():
    """The ``practical`` scenario, built once (tests must not modify its robot or regressor)."""
    from ffadapt.scenarios import get_scenario

    return get_scenario("practical")
