"""The compiled core's sensing and actuation pieces, and a Python controller on its plant.

* The noise streams: blocks of a seed's rows, whatever the block size, the same rows again
  after a reset.
* The core's sensor models and actuators against the Python models, sample for sample, fed
  the same rows of noise (1e-12: round-off of the rotations and the filters).
* A Python :class:`~ffadapt.control.Controller` called back by the core's loop keeps the
  Python loop's contract: each breach (an error, a wrong shape, a non-finite torque, Ctrl-C)
  is the same stop with the same message and the rows kept; its inputs are read-only views
  (a write raises, a controller error, and the plant is untouched).

Every test skips, with the reason, where the core is not built.
"""

from __future__ import annotations

import numpy as np
import pytest

from ffadapt.control import Controller, ControlOutput
from ffadapt.exceptions import SingularityError
from ffadapt.scenarios import get_scenario, practical_scenario, simulate
from ffadapt.sim import ActuatorModel, Actuators, SensorNoise, compiled
from ffadapt.sim.navigation import ServicerSensors
from ffadapt.sim.noise import NoiseStream
from ffadapt.studies.bench_cases import JointPD

pytestmark = pytest.mark.skipif(
    not compiled.is_available(), reason=compiled.unavailable_reason() or "core not built"
)

PERIOD = 1e-3  # [s] the control period of the sensing tests


@pytest.fixture(scope="module")
def practical():
    return practical_scenario()


# --------------------------------------------------------------------------- noise


@pytest.mark.parametrize("block_rows", [1, 7, 1024])
def test_a_stream_is_its_seeds_rows_whatever_the_blocks(block_rows) -> None:
    stream = NoiseStream(5, 13, block_rows)
    rows = np.array([stream.next() for _ in range(50)])
    expected = np.random.default_rng(5).standard_normal((50, 13))
    np.testing.assert_array_equal(rows, expected)
    stream.reset()
    np.testing.assert_array_equal(stream.next(), expected[0])


# --------------------------------------------------------------------------- sensing


def _states(sc, rng, count):
    robot = sc.robot
    q0, _ = sc.initial_state()
    for k in range(count):
        q_b, v_b = robot.random_state(rng, velocity_scale=0.3)
        q, v = robot.to_inverted(q_b, v_b)
        if k < count // 2:  # near the start: a smooth path for the filters
            q = q0 + 1e-3 * k * np.r_[np.ones(3), np.zeros(4), np.ones(robot.n)]
        yield k * PERIOD, q, v


@pytest.mark.parametrize("kind", ["white", "servicer", "white_latency_5"])
def test_sensor_models_agree_sample_for_sample(practical, rng, kind) -> None:
    """What the controller is given, sample for sample, over 200 samples of random states
    (the filters and latency buffers carried through): the same to 1e-12."""
    if kind == "servicer":
        sensors = ServicerSensors.servicer()
    else:
        sensors = SensorNoise.servicer()
        if kind.endswith("5"):
            from dataclasses import replace

            sensors = replace(sensors, latency=5, joint_rate_bias=1e-3)
    robot = practical.robot
    py = sensors.model(robot, PERIOD, seed=11)
    plant = compiled.make_plant(robot, practical.plant_model(), base_chain=True)
    core = compiled.sensor_model(sensors, robot, plant, PERIOD, 11)
    for model in (py, core):
        model.reset()
    for t, q, v in _states(practical, rng, 200):
        m = py.measure(t, q, v)
        t_c, q_c, v_c = core.measure(t, q, v)
        assert t_c == m.t
        np.testing.assert_allclose(q_c, m.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_c, m.v, rtol=0, atol=1e-12 * max(1.0, np.abs(m.v).max()))


def test_the_base_chains_end_effector_twist_is_to_inverted(practical, rng) -> None:
    """The plant's base-rooted chain gives FreeFloatingRobot.to_inverted's twist."""
    robot = practical.robot
    plant = compiled.make_plant(robot, practical.plant_model(), base_chain=True)
    for _ in range(5):
        q_b, v_b = robot.random_state(rng)
        _, v_inv = robot.to_inverted(q_b, v_b)
        np.testing.assert_allclose(plant.end_effector_twist(q_b, v_b), v_inv[:6], atol=1e-13)


@pytest.mark.parametrize("lag", [0.0, 2e-3])
def test_actuators_agree_command_for_command(practical, rng, lag) -> None:
    """Saturation, its counts, torque noise and the lag at the RK4 stages' times."""
    robot = practical.robot
    model = ActuatorModel(saturate=True, torque_noise=0.7, lag=lag, seed=4)
    py = Actuators(model, robot.limits.effort)
    core = compiled.actuator_model(model, robot)
    for a in (py, core):
        a.reset()
    for k in range(300):
        tau = rng.normal(scale=40.0, size=robot.n)  # [N m] beyond the 50 N m limits at times
        t = k * PERIOD
        py.command(t, tau)
        core.command(t, tau)
        for s in (0.0, 0.5 * PERIOD, PERIOD):
            np.testing.assert_allclose(core.applied(t + s), py.applied(t + s), rtol=1e-14, atol=0)
    assert core.saturated_samples == py.saturated_samples > 0
    assert core.saturated_per_joint.tolist() == py.saturated_per_joint.tolist()


# --------------------------------------------------------------------------- Python controllers


class Faulty(JointPD):
    """The README's PD, which misbehaves from ``t_fail`` [s] on in the given way."""

    def __init__(self, robot, phi_ref, fault: str, t_fail: float = 0.1) -> None:
        super().__init__(robot, phi_ref)
        self.fault, self.t_fail = fault, t_fail

    def compute(self, measurement, reference, state):
        out = super().compute(measurement, reference, state)
        if measurement.t < self.t_fail:
            return out
        if self.fault == "raise":
            raise ValueError("the gains went\nmissing")
        if self.fault == "singular":
            raise SingularityError("no inverse here")
        if self.fault == "shape":
            return ControlOutput(tau=out.tau[:3], state_derivative=out.state_derivative)
        if self.fault == "nan":
            return ControlOutput(tau=np.full(out.tau.shape, np.nan), state_derivative=np.zeros(0))
        if self.fault == "interrupt":
            raise KeyboardInterrupt
        raise AssertionError(self.fault)


@pytest.mark.parametrize(
    ("fault", "reason"),
    [("raise", "controller_error"), ("singular", "singularity"), ("shape", "controller_error"),
     ("nan", "non_finite"), ("interrupt", "interrupted")],
)  # fmt: skip
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_a_python_controllers_breach_is_the_same_stop(practical, fault, reason, mode) -> None:
    """The same category, message and rows on both backends; the rows are kept."""
    runs = {}
    for backend in ("python", "compiled"):
        ctrl = Faulty(practical.robot, practical.phi0, fault)
        runs[backend] = simulate(practical, controller=ctrl, duration=0.3, mode=mode,
                                 backend=backend)  # fmt: skip
    a, b = runs["python"], runs["compiled"]
    assert a.stop_reason == b.stop_reason == reason, (a.message, b.message)
    assert a.message == b.message and a.steps == b.steps, (a.message, b.message)
    assert a.run.num_samples == b.run.num_samples > 1
    np.testing.assert_allclose(a.run.phi, b.run.phi, rtol=0, atol=1e-12)


class Writer(JointPD):
    """Writes into what it is given, from 0.05 s on."""

    def compute(self, measurement, reference, state):
        if measurement.t >= 0.05:
            measurement.q[7:] = 0.0
        return super().compute(measurement, reference, state)


def test_a_python_controller_cannot_write_into_the_plant(practical) -> None:
    """It gets copies on both loops: what it writes into its inputs changes its own torque
    only, never the plant's state, the other stages' inputs or the record, and both loops
    run it alike (round-off)."""
    runs = [simulate(practical, controller=Writer(practical.robot, practical.phi0),
                     duration=0.1, backend=backend).run
            for backend in ("python", "compiled")]  # fmt: skip
    a, b = runs
    assert a.num_samples == b.num_samples == 11
    np.testing.assert_allclose(a.phi, b.phi, rtol=0, atol=1e-12)
    assert np.abs(a.phi[-1]).min() > 1e-3  # the zeros it wrote reached no record


class Exits(JointPD):
    def compute(self, measurement, reference, state):
        raise SystemExit(3)


def test_what_the_python_loop_lets_through_propagates(practical) -> None:
    """A SystemExit from a controller leaves both loops as it is."""
    for backend in ("python", "compiled"):
        with pytest.raises(SystemExit):
            simulate(practical, controller=Exits(practical.robot, practical.phi0),
                     duration=0.05, backend=backend)  # fmt: skip


class Keeper(Controller):
    """A PD with a state (the integral of the joint error), and an estimate of two numbers."""

    def __init__(self, robot, phi_ref) -> None:
        self.pd = JointPD(robot, phi_ref)

    def state_size(self):
        return self.pd.robot.n

    def initial_state(self, measurement, reference):
        return np.zeros(self.pd.robot.n)

    def compute(self, measurement, reference, state):
        out = self.pd.compute(measurement, reference, state)
        phi = self.pd.robot.phi_from_inverted(measurement.q[7:])
        return ControlOutput(tau=out.tau - 5.0 * state, state_derivative=phi - self.pd.phi_ref)

    def parameter_estimate(self, state):
        return state[:2]


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_a_python_controllers_state_and_estimate_agree(practical, mode) -> None:
    """Its state integrated inside RK4 or by zero-order hold, its estimate of another size
    than the scenario's recorded as the Python loop records it."""
    runs = [simulate(practical, controller=Keeper(practical.robot, practical.phi0), duration=0.5,
                     mode=mode, backend=b) for b in ("python", "compiled")]  # fmt: skip
    a, b = (r.run for r in runs)
    np.testing.assert_allclose(a.phi, b.phi, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(a.a_hat), np.isnan(b.a_hat))


def test_paper_noisy_runs_every_controller_compiled() -> None:
    sc = get_scenario("paper-noisy")
    for label in sc.runs:
        res = simulate(sc, controller=sc.make_controller(label), duration=0.02)
        assert res.metadata["backend"] == "compiled" and res.complete, label
