"""The compiled core (``ffadapt._core``) against the Python reference.

Each compiled piece is compared with its Python specification: the regressor, the
controller, the trajectory (excited or not), the sensor models and the actuators at random
states, then whole closed-loop runs, whose run files must agree to 1e-9 m / rad in poses and
joint angles and 1e-9 relative in parameter estimates and torques (the project's
tolerances, docs/performance.md). Both sides do the same arithmetic in a different order
(Eigen against numpy/LAPACK, one Householder QR against LAPACK's gels for the DLS inverse),
so they differ by round-off, ~1e-16 relative per operation; a closed loop over 2 s grows
that to ~1e-14 m in poses and ~1e-12 relative in torques here (measured: ``python
tests/test_compiled.py`` prints the largest of each kind), far below the tolerance. The
noise of the sensors and actuators is the same on both sides: the same rows of the run's
:class:`~ffadapt.sim.noise.NoiseStream`.

The agreement matrix, chosen for the suite's time budget (the Python backend costs ~0.4 ms a
step at 1 ms, ~0.5 ms at 0.1 ms):

* ``practical`` (1 ms), 2 s: all 16 combinations of continuous/sampled, exact/printed
  reading, adaptive/non-adaptive, with/without the null-space term;
* ``paper`` (every printed gain, 0.1 ms), 2 s, continuous: exact/printed x
  adaptive/non-adaptive (marked ``slow``);
* the Panda-on-a-satellite chaser on the practical settings, 2 s, both modes;
* Python controllers on the compiled plant (the README's JointPD, an AdaptiveController
  subclass, the acceleration-based rival), both modes where they run;
* sensing and actuation, sampled at 1 kHz, 1 s: exact, white-noise and servicer sensors x
  ideal, saturating and noisy-lagging actuators, for the built-in controller, and the
  servicer's sensors with saturation for each Python controller; the excited circle in both
  modes (saturation on).

Every test here skips, with the reason, where the core is not built
(``FFADAPT_BUILD_CORE=0``).
"""

from __future__ import annotations

import dataclasses
import json
import signal
from pathlib import Path

import numpy as np
import pytest
from conftest import build_panda_chaser

from ffadapt.cli import main
from ffadapt.control import AdaptiveController, Measurement
from ffadapt.control.compiled import CompiledTorqueLaw, controller_settings, torque_law_for
from ffadapt.dynamics.compiled import make_regressor
from ffadapt.exceptions import BackendUnavailable, ConfigError, StateError
from ffadapt.scenarios import get_scenario, paper_scenario, practical_scenario, simulate
from ffadapt.scenarios.catalog import PAPER_EXCITATION, SCENARIOS
from ffadapt.sim import ActuatorModel, RunSettings, SensorNoise, compiled, row_shapes
from ffadapt.sim.navigation import ServicerSensors
from ffadapt.studies.bench_cases import JointPD

pytestmark = pytest.mark.skipif(
    not compiled.is_available(), reason=compiled.unavailable_reason() or "core not built"
)

ATOL_POSE = 1e-9  # [m], [rad] (quaternion components), joint angles [rad]
RTOL_PARAM = 1e-9  # of each parameter's scale (max |a_true| of its body, at least 1)
RTOL_TAU = 1e-9  # of the largest torque of the run
#: the keys compared and how (run-file arrays)
POSE_KEYS = ("base_pose", "ee_pose", "phi")
#: measured poses and joint angles (sensor models), compared as the poses [m], [rad]
MEASURED_KEYS = ("ee_pose_measured", "phi_measured")
#: controller options without the null-space term
NO_NULLSPACE = {"nullspace_gain": 0.0, "centering_gain": 0.0}


def joint_pd(sc):
    """The README's controller, holding the scenario's start."""
    return JointPD(sc.robot, sc.phi0)


class AdaptiveSubclass(AdaptiveController):
    """The paper's controller as a user's subclass: the compiled plant calls it back."""


def adaptive_subclass(sc):
    return AdaptiveSubclass(
        sc.robot, sc.gains, sc.a_nominal, regressor=sc.regressor,
        nullspace_gain=sc.nullspace_gain, centering_gain=sc.centering_gain,
    )  # fmt: skip


def acceleration_based(sc):
    return sc.make_controller("acceleration_based", 1000.0)


#: the Python controllers of the matrix, by name
PYTHON_CONTROLLERS = {"joint_pd": joint_pd, "adaptive_subclass": adaptive_subclass,
                      "acceleration_based": acceleration_based}  # fmt: skip
#: the sensors of the matrix
SENSORS = {"exact": None, "white": SensorNoise.servicer(), "servicer": ServicerSensors.servicer()}
#: the actuators of the matrix
ACTUATORS = {
    "ideal": None,
    "saturating": ActuatorModel(saturate=True),
    "noisy_lagging": ActuatorModel(saturate=True, torque_noise=0.5, lag=2e-3, seed=3),
}


def sensing_scenario(sensors: str, actuators: str):
    """``practical`` sampled at 1 kHz with the named sensors and actuators."""
    return practical_scenario(mode="sampled", control_rate=1000.0).replace(
        sensors=SENSORS[sensors], actuators=ACTUATORS[actuators]
    )


@pytest.fixture(scope="module")
def practical():
    return practical_scenario()


@pytest.fixture(scope="module")
def panda():
    return _panda_scenario()


def deviations(a, b) -> dict[str, float]:
    """Largest differences between two runs: poses and joint angles absolute, torques
    relative to the run's largest, parameters relative to each body's scale."""
    scale = np.maximum(np.abs(a.a_true).reshape(2, 10).max(axis=1).repeat(10), 1.0)
    out = {k: float(np.abs(getattr(a, k) - getattr(b, k)).max()) for k in POSE_KEYS}
    out["dphi"] = float(np.abs(a.dphi - b.dphi).max())
    out["tau"] = float(np.abs(a.tau - b.tau).max() / max(np.abs(a.tau).max(), 1e-12))
    if np.isnan(a.a_hat).all():
        out["a_hat"] = 0.0
    else:
        out["a_hat"] = float((np.abs(a.a_hat - b.a_hat) / scale).max())
    V = np.abs(a.lyapunov - b.lyapunov) / np.maximum(np.abs(a.lyapunov), 1.0)
    out["lyapunov"] = float(np.nanmax(V)) if np.isfinite(V).any() else 0.0
    out["momentum"] = float(np.abs(a.momentum - b.momentum).max())
    arrays_a, arrays_b = a.to_arrays(), b.to_arrays()
    for key in ("ee_pose_measured", "phi_measured", "dphi_measured"):
        if key in arrays_a:
            out[key] = float(np.abs(arrays_a[key] - arrays_b[key]).max())
    for key in ("a_identified", "momentum_estimate"):  # an identifier's, relative
        if key in arrays_a:
            x, y = arrays_a[key], arrays_b[key]
            assert np.array_equal(np.isnan(x), np.isnan(y)), key
            size = np.maximum(np.nan_to_num(np.abs(x)).max(axis=0), 1.0)
            out[key] = float(np.nan_to_num(np.abs(x - y) / size).max())
    if "tau_commanded" in arrays_a:
        x, y = arrays_a["tau_commanded"], arrays_b["tau_commanded"]
        out["tau_commanded"] = float(np.abs(x - y).max() / max(np.abs(x).max(), 1e-12))
    return out


def both_runs(sc, controller, derived=True, **settings):
    """Simulate on both backends; the same rows, stop, keys and derived arrays; the two runs.

    ``controller``: options of the scenario's own controller (a dict), or a function of the
    scenario that makes one (a new one per backend). ``derived=False``: the caller checks the
    clearance and excitation itself (a controller that amplifies round-off).
    """
    runs = {}
    for backend in ("python", "compiled"):
        ctrl = controller(sc) if callable(controller) else sc.controller(**controller)
        res = simulate(sc, controller=ctrl, backend=backend, **settings)
        assert res.metadata["backend"] == backend
        runs[backend] = res
    a, b = runs["python"], runs["compiled"]
    assert (a.complete, a.stop_reason, a.message, a.steps) == (
        b.complete, b.stop_reason, b.message, b.steps,
    )  # fmt: skip
    assert (a.saturated_samples, a.saturated_per_joint) == (
        b.saturated_samples, b.saturated_per_joint,
    )  # fmt: skip
    ra, rb = a.run, b.run
    np.testing.assert_array_equal(ra.t, rb.t)
    assert sorted(ra.to_arrays()) == sorted(rb.to_arrays())
    # clearance and excitation are Python's post-processing of the rows of either backend:
    # functions of the recorded states. The clearance is coal's GJK distance, converged to
    # its own tolerance (1e-6 m): states equal to 1e-12 give distances equal to ~1e-8 m; the
    # excitation is a smooth function of states and their differences
    if derived:
        np.testing.assert_allclose(ra.clearance, rb.clearance, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ra.excitation, rb.excitation, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ra.ee_pose_des, rb.ee_pose_des, rtol=0, atol=1e-15)
    return ra, rb


#: the strict tolerances of the agreement, by deviations() key
TOLERANCES = {"tau": RTOL_TAU, "tau_commanded": RTOL_TAU, "a_hat": RTOL_PARAM,
              "a_identified": RTOL_PARAM, "momentum_estimate": RTOL_PARAM, "lyapunov": 1e-9,
              **{k: ATOL_POSE for k in POSE_KEYS + MEASURED_KEYS}}  # fmt: skip


def assert_runs_agree(sc, controller, **settings) -> dict[str, float]:
    """Simulate on both backends; same rows, same stop, run files within the tolerances.

    ``controller``: options of the scenario's own controller (a dict), or a function of the
    scenario that makes one (a new one per backend).
    """
    ra, rb = both_runs(sc, controller, **settings)
    dev = deviations(ra, rb)
    poses = [k for k in dev if k in POSE_KEYS or k in MEASURED_KEYS]
    assert max(dev[k] for k in poses) <= ATOL_POSE, dev
    assert dev["tau"] <= RTOL_TAU and dev["a_hat"] <= RTOL_PARAM, dev
    assert dev.get("tau_commanded", 0.0) <= RTOL_TAU, dev
    assert dev["lyapunov"] <= 1e-9, dev
    assert dev.get("a_identified", 0.0) <= RTOL_PARAM, dev
    assert dev.get("momentum_estimate", 0.0) <= RTOL_PARAM, dev
    return dev


# --------------------------------------------------------------------------- pieces


def _random_states(robot, rng, count=3):
    for _ in range(count):
        q, v = robot.to_inverted(*robot.random_state(rng, velocity_scale=0.3))
        yield q, v


@pytest.mark.parametrize("name", ["paper", "panda"])
def test_regressor_agrees(name, paper_chaser, panda_chaser, rng) -> None:
    """effort, [Y; Z]^T u, H(a) and (W, [Y; Z]) at random states and references: the same
    identity and parameter order as the Python regressor (round-off of 13x13 products of
    entries up to ~1e3: 1e-11 relative)."""
    from ffadapt.dynamics import Regressor

    robot = paper_chaser if name == "paper" else panda_chaser
    reg = Regressor(robot)
    creg = make_regressor(reg)
    for q, v in _random_states(robot, rng):
        v_r, a_r, a, u = (rng.normal(size=n) for n in (reg.nv, reg.nv, reg.n_params, reg.nv))
        reg.update(q, v)
        creg.update(q, v)
        W, Y = reg.regressor(v_r, a_r)
        Wc, Yc = creg.regressor(v_r, a_r)
        scale = max(1.0, np.abs(Y).max())
        np.testing.assert_allclose(Wc, W, rtol=0, atol=1e-11 * max(1.0, np.abs(W).max()))
        np.testing.assert_allclose(Yc, Y, rtol=0, atol=1e-11 * scale)
        reg.set_reference_velocity(v_r)
        reg.set_reference_acceleration(a_r)
        creg.set_reference_velocity(v_r)
        creg.set_reference_acceleration(a_r)
        e = reg.effort(a)
        np.testing.assert_allclose(creg.effort(a), e, rtol=0, atol=1e-11 * np.abs(e).max())
        g = reg.regressor_transpose(u)
        np.testing.assert_allclose(
            creg.regressor_transpose(u), g, rtol=0, atol=1e-11 * np.abs(g).max()
        )
        H = reg.inertia(a)
        np.testing.assert_allclose(creg.inertia(a), H, rtol=0, atol=1e-11 * np.abs(H).max())
        np.testing.assert_allclose(creg.H_known, reg.H_known, rtol=0, atol=1e-12 * np.abs(H).max())


@pytest.mark.parametrize("reading", ["exact", "printed"])
@pytest.mark.parametrize("adapt", [True, False])
@pytest.mark.parametrize("nullspace", [True, False])
def test_controller_evaluation_agrees(practical, rng, reading, adapt, nullspace) -> None:
    """One evaluation at random states: torques, state rate, v_r, initial state (the DLS
    solves of a 6x13 system and 20x13 products: 1e-10 relative)."""
    options = {"reading": reading, "adapt": adapt}
    if not nullspace:
        options |= NO_NULLSPACE
    ctrl = practical.controller(**options)
    core = compiled.make_controller(ctrl)
    traj = practical.trajectory()
    for k, (q, v) in enumerate(_random_states(practical.robot, rng)):
        ref = traj(0.3 + k)
        x0 = ctrl.initial_state(Measurement(0.0, q, v), ref)
        x0c = core.initial_state(q, v, ref.pose, ref.twist, ref.accel)
        np.testing.assert_allclose(x0c, x0, rtol=0, atol=1e-10 * np.abs(x0).max())
        state = x0 + rng.normal(size=x0.size) * 0.01 * np.maximum(np.abs(x0), 1.0)
        out = ctrl.compute(Measurement(0.0, q, v), ref, state)
        oc = core.compute(q, v, ref.pose, ref.twist, ref.accel, state)
        for key, py in (("tau", out.tau), ("state_derivative", out.state_derivative),
                        ("reference_velocity", out.reference_velocity)):  # fmt: skip
            np.testing.assert_allclose(
                oc[key], py, rtol=0, atol=1e-10 * max(1.0, np.abs(py).max()), err_msg=key
            )


def test_compiled_torque_law_is_the_python_law(practical, rng) -> None:
    """:class:`CompiledTorqueLaw`, the law the identifying controllers call: the Python law's
    ControlOutput (its estimate the state's first p entries), as the evaluation above."""
    law = practical.controller(adapt=False)
    compiled_law = torque_law_for(law, "compiled")
    assert isinstance(compiled_law, CompiledTorqueLaw) and torque_law_for(law, "python") is law
    traj = practical.trajectory()
    for k, (q, v) in enumerate(_random_states(practical.robot, rng)):
        m, ref = Measurement(0.0, q, v), traj(0.3 + k)
        state = law.initial_state(m, ref) * (1.0 + 0.01 * rng.normal(size=law.state_size()))
        py, cc = law.compute(m, ref, state), compiled_law.compute(m, ref, state)
        for key in ("tau", "state_derivative", "reference_velocity", "a_hat"):
            x = getattr(py, key)
            np.testing.assert_allclose(
                getattr(cc, key), x, rtol=0, atol=1e-10 * max(1.0, np.abs(x).max()), err_msg=key
            )
    with pytest.raises(ConfigError, match="torque_law_backend"):
        torque_law_for(law, "fortran")


@pytest.mark.parametrize("label", ["acceleration_based", "momentum_identification"])
def test_identifying_controllers_run_alike_with_the_cores_torque_law(label) -> None:
    """An identifying controller whose torque law the core evaluates makes the run its Python
    law makes (the Python loop both times): the acceleration-based rival to the strict
    tolerances; the momentum identifier, which amplifies round-off (above), within 10 x its
    own deviation under a one-ulp start (measured over 2 s: 6.6e-14 of the torque for the
    rival; 6e-7 rad and 6e-2 of the torque for the identifier after its gate opens, as
    under the one-ulp start)."""
    sc = get_scenario("paper-noisy")

    def run(backend, scenario=sc):
        c = scenario.make_controller(label, torque_law_backend=backend)
        assert (c.law is c.torque_law) == (backend == "python")
        return simulate(scenario, controller=c, backend="python", duration=1.0).run

    ra, rb = run("python"), run("compiled")
    dev = deviations(ra, rb)
    if label == "acceleration_based":
        own = {key: 0.0 for key in dev}
    else:
        phi0 = np.array(sc.phi0, dtype=float)
        phi0[3] = np.nextafter(phi0[3], np.inf)  # [rad] one ulp
        own = deviations(ra, run("python", sc.replace(phi0=phi0)))
    for key, tolerance in TOLERANCES.items():
        if key in dev:
            assert dev[key] <= max(tolerance, 10.0 * own[key]), (key, dev, own)


@pytest.mark.parametrize("excited", [False, True])
def test_trajectory_agrees(practical, excited) -> None:
    """The circle and the excited circle: the same arithmetic (1e-15, the round-off of the
    rotation products)."""
    sc = practical.replace(circle={**practical.circle, "excitation": PAPER_EXCITATION})
    traj = (sc if excited else practical).trajectory()
    core = compiled.make_trajectory(traj)
    for t in (-1.0, 0.0, 0.3, 1.999, 2.0, 7.5, 31.0):
        ref = traj(t)
        pose, twist, accel = core(t)
        np.testing.assert_allclose(pose, ref.pose, rtol=0, atol=1e-15)
        np.testing.assert_allclose(twist, ref.twist, rtol=0, atol=1e-15)
        np.testing.assert_allclose(accel, ref.accel, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
@pytest.mark.parametrize("reading", ["exact", "printed"])
@pytest.mark.parametrize("adapt", [True, False])
@pytest.mark.parametrize("nullspace", [True, False])
def test_practical_runs_agree(practical, mode, reading, adapt, nullspace) -> None:
    options = {"reading": reading, "adapt": adapt}
    if not nullspace:
        options |= NO_NULLSPACE
    assert_runs_agree(practical, options, duration=2.0, mode=mode)


@pytest.mark.slow
@pytest.mark.parametrize("reading", ["exact", "printed"])
@pytest.mark.parametrize("adapt", [True, False])
def test_paper_runs_agree(reading, adapt) -> None:
    """Every printed gain at 0.1 ms, 2 s (20 000 steps), controller inside RK4."""
    assert_runs_agree(paper_scenario(), {"reading": reading, "adapt": adapt}, duration=2.0)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_panda_runs_agree(panda, mode) -> None:
    assert_runs_agree(panda, {"adapt": True}, duration=2.0, mode=mode)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
@pytest.mark.parametrize("name", ["joint_pd", "adaptive_subclass"])
def test_python_controllers_on_the_compiled_plant_agree(practical, name, mode) -> None:
    """A Python Controller called back by the core's loop: the Python loop's run."""
    assert_runs_agree(practical, PYTHON_CONTROLLERS[name], duration=2.0, mode=mode)


@pytest.mark.parametrize("sensors", sorted(SENSORS))
@pytest.mark.parametrize("actuators", sorted(ACTUATORS))
def test_sensing_and_actuation_agree(sensors, actuators) -> None:
    """Sensor noise, bias walks, quantisation, latency, the navigation filter, saturation,
    torque noise and lag, sampled at 1 kHz: the same noise, the same run."""
    sc = sensing_scenario(sensors, actuators)
    assert_runs_agree(sc, {}, duration=1.0)


@pytest.mark.parametrize("name", sorted(PYTHON_CONTROLLERS))
def test_python_controllers_with_servicer_sensors_agree(name) -> None:
    """``paper-noisy``'s sensing and saturation with each Python controller."""
    sc = get_scenario("paper-noisy")
    assert_runs_agree(sc, PYTHON_CONTROLLERS[name], duration=1.0)


@pytest.mark.parametrize("name", ["paper-noisy", "paper-tumbling"])
def test_acceleration_based_rival_agrees_with_its_estimator_rows(name) -> None:
    """The acceleration-based rival on the compiled plant: its rows, the identifier's own
    estimate included, as on the Python loop, within the strict tolerances."""
    sc = get_scenario(name)
    dev = assert_runs_agree(
        sc, lambda s: s.make_controller("acceleration_based", s.control_rate), duration=1.0
    )
    assert "a_identified" in dev, dev


@pytest.mark.parametrize("name", ["paper-noisy", "paper-tumbling"])
@pytest.mark.parametrize("label", ["momentum_identification", "composite", "composite-momentum"])
def test_momentum_rivals_agree_as_closely_as_the_python_loop_with_itself(name, label) -> None:
    """The momentum identifier and the composite law on the compiled plant: the identifier's
    estimate, the momentum estimate and the certified V (with its momentum part) recorded as
    on the Python loop.

    Both estimators amplify round-off: the Python loop started one ulp away on one joint
    angle (about 1e-16 rad) differs from itself, within one second, by up to 6e-7 rad,
    6e-2 of the largest torque and 2e-5 in the estimate (momentum identification on
    ``paper-noisy``: least squares on noisy rows, an estimate gated by its posterior; the
    clearance, a function of the states, by up to 6e-5 m); the
    two backends' plants differ by round-off too. So each deviation between the backends
    must be within the strict tolerance or within 10 x the Python loop's own deviation
    under that one-ulp start, whichever is larger (measured: 0.2 to 1.7 x).
    """
    sc = get_scenario(name)
    options = {"rows": "momentum"} if label == "composite-momentum" else {}
    kind = label.split("-")[0]
    make = lambda s: s.make_controller(kind, s.control_rate, **options)  # noqa: E731
    # the composite law's memory term (its default) acts once the rows have weight (~2 s)
    duration = 3.0 if label == "composite" else 1.0
    ra, rb = both_runs(sc, make, derived=False, duration=duration)
    phi0 = np.array(sc.phi0, dtype=float)
    phi0[3] = np.nextafter(phi0[3], np.inf)  # [rad] one ulp
    perturbed = simulate(sc.replace(phi0=phi0), controller=make(sc), backend="python",
                         duration=duration)  # fmt: skip
    dev, own = deviations(ra, rb), deviations(ra, perturbed.run)
    for key, rtol, atol in (("clearance", 0.0, 1e-6), ("excitation", 1e-6, 1e-9)):
        x, y, z = (np.asarray(getattr(r, key)) for r in (ra, rb, perturbed.run))
        assert np.array_equal(np.isnan(x), np.isnan(y)), key  # functions of the states
        if np.isnan(x).all():  # the excitation's window is longer than the run
            continue
        dev[key], own[key] = (float(np.nanmax(np.abs(x - w))) for w in (y, z))
        strict = atol + rtol * float(np.nanmax(np.abs(x)))
        assert dev[key] <= max(strict, 10.0 * own[key]), (key, dev, own)
    assert ("a_identified" in dev) == (label != "composite-momentum" or name == "paper-tumbling")
    for key, tolerance in TOLERANCES.items():
        if key in dev:
            assert dev[key] <= max(tolerance, 10.0 * own[key]), (key, dev, own)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_excited_circle_runs_agree(mode) -> None:
    """``paper-excited`` (saturating actuators), both modes."""
    sc = get_scenario("paper-excited")
    settings = {"mode": mode, "control_rate": 1000.0} if mode == "sampled" else {}
    assert_runs_agree(sc, {}, duration=2.0, **settings)


# --------------------------------------------------------------------------- stops


def test_joint_limit_stop_is_the_same(practical) -> None:
    """A joint range too narrow to hold the start: the same category and message."""
    robot = practical.robot
    limits = robot.limits
    narrow = dataclasses.replace(limits, lower=practical.phi0 - 1e-4, upper=practical.phi0 + 1e-4)
    object.__setattr__(robot, "limits", narrow)
    try:
        runs = [simulate(practical, duration=0.5, backend=b) for b in ("python", "compiled")]
    finally:
        object.__setattr__(robot, "limits", limits)
    a, b = runs
    assert a.stop_reason == b.stop_reason == "joint_limit"
    assert a.message == b.message and "left its position limits" in a.message
    assert a.run.num_samples == b.run.num_samples


def test_non_finite_stop_is_the_same(practical) -> None:
    """A start with absurd joint rates overflows within the first step: the same
    non_finite stop, message and rows on both backends."""
    q0, v0 = practical.initial_state()
    v0 = v0.copy()
    v0[6:] = 1e140  # [rad/s]
    runs = []
    for backend in ("python", "compiled"):
        ctrl = practical.controller()
        from ffadapt.sim import CompiledSimulator, Simulator

        cls = Simulator if backend == "python" else CompiledSimulator
        settings = RunSettings(dt=1e-3, duration=0.1, check_limits=False)
        sim = cls(practical.robot, practical.plant_model(), ctrl, practical.trajectory(),
                  settings, a_true=practical.a_true)  # fmt: skip
        runs.append(sim.run(q0, v0))
    a, b = runs
    assert a.stop_reason == b.stop_reason == "non_finite", (a.message, b.message)
    assert a.message == b.message
    assert a.arrays["t"].shape == b.arrays["t"].shape


def test_interrupt_stops_the_compiled_run(practical) -> None:
    """Ctrl-C during a compiled run (SIGINT raised from the progress hook, which the core
    polls) stops it as interrupted, keeping the rows, with the Python loop's message."""
    from ffadapt.sim import CompiledSimulator

    sim = CompiledSimulator(practical.robot, practical.plant_model(), practical.controller(),
                            practical.trajectory(), RunSettings(dt=1e-3, duration=2.0,
                                                                record_dt=0.01))  # fmt: skip
    calls = []

    def hook(done: int) -> None:
        calls.append(done)
        if len(calls) == 2:
            signal.raise_signal(signal.SIGINT)

    out = sim.core_simulator.run(*practical.initial_state(), 2000, hook, 100)
    assert not out.complete and out.stop_reason == "interrupted"
    assert out.message.startswith("interrupted at t = ") and out.message.endswith(" s")
    assert 0 < out.steps < 2000 and len(out.arrays["t"]) == out.steps // 10


# --------------------------------------------------------------------------- named settings


def test_settings_cross_by_name(practical) -> None:
    """Each field of the core's settings holds the public attribute of the same name."""
    robot = practical.robot
    ctrl = practical.controller(reading="printed", adapt=False)
    s = controller_settings(ctrl)
    for name in ("K_v", "Lambda", "Lambda_q", "Gamma_inv"):
        np.testing.assert_array_equal(getattr(s, name), getattr(ctrl.gains, name), err_msg=name)
    for name in ("a_hat0", "centering_mid", "centering_weight"):
        np.testing.assert_array_equal(getattr(s, name), getattr(ctrl, name), err_msg=name)
    for name in ("adapt", "reading", "dls_damping", "nullspace_gain", "centering_gain"):
        assert getattr(s, name) == getattr(ctrl, name), name
    traj = practical.trajectory()
    c = compiled.circle_settings(traj)
    for name in ("center", "u", "w", "quat"):
        np.testing.assert_array_equal(getattr(c, name), getattr(traj, name), err_msg=name)
    for name in ("radius", "period", "ramp", "direction", "start_angle"):
        assert getattr(c, name) == getattr(traj, name), name
    run = RunSettings(dt=1e-3, duration=0.1, mode="sampled", control_rate=500.0,
                      record_dt=0.01, check_limits=False)  # fmt: skip
    r = compiled.simulator_settings(robot, run)
    for name in ("dt", "mode", "substeps", "record_every", "check_limits"):
        assert getattr(r, name) == getattr(run, name), name
    np.testing.assert_array_equal(r.lower, robot.limits.lower)
    np.testing.assert_array_equal(r.upper, robot.limits.upper)
    assert r.inverted_joint_names == list(robot.inverted_joint_names)
    assert r.Gamma.size == r.a_true.size == 0  # no Lyapunov functions without a_true
    g = compiled.simulator_settings(robot, run, ctrl.gains.Gamma, practical.a_true)
    np.testing.assert_array_equal(g.Gamma, ctrl.gains.Gamma)
    np.testing.assert_array_equal(g.a_true, practical.a_true)


def test_enumerations_cross_by_their_python_names() -> None:
    s = compiled.core().ControllerSettings()
    assert s.reading == "exact"
    s.reading = "printed"
    assert s.reading == "printed"
    with pytest.raises(ConfigError, match=r"^reading: 'Printed' is not one of"):
        s.reading = "Printed"
    r = compiled.core().SimulatorSettings()
    r.mode = "sampled"
    assert r.mode == "sampled"
    with pytest.raises(ConfigError, match=r"^mode 'held' is not one of"):
        r.mode = "held"


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("K_v", np.eye(5), r"K_v: shape \(5, 5\) but expected \(6, 6\)"),
        ("Lambda", np.eye(6)[:3], r"Lambda: shape \(3, 6\) but expected \(6, 6\)"),
        ("Lambda_q", np.eye(3), r"gains: gains are for n=3, p=20; robot has n=7, p=20"),
        ("Gamma_inv", np.eye(4), r"gains: gains are for n=7, p=4; robot has n=7, p=20"),
        ("a_hat0", np.zeros(3), r"a_hat0: shape \(3,\) but expected \(20,\)"),
        ("centering_mid", np.zeros(2), r"centering_mid: shape \(2,\) but expected \(7,\)"),
        ("centering_weight", np.zeros(0), r"centering_weight: shape \(0,\) but"),
    ],
)
def test_a_controller_setting_of_the_wrong_size_is_one_line(practical, field, value, message):
    ctrl = practical.controller()
    s = controller_settings(ctrl)
    setattr(s, field, value)
    reg = make_regressor(ctrl.regressor)
    with pytest.raises(ConfigError, match=f"^{message}") as info:
        compiled.core().AdaptiveController(reg, s)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("field", "size"), [("center", 2), ("u", 4), ("w", 0), ("quat", 3)])
def test_a_circle_setting_of_the_wrong_size_is_one_line(practical, field, size) -> None:
    c = compiled.circle_settings(practical.trajectory())
    setattr(c, field, np.zeros(size))
    expected = 4 if field == "quat" else 3
    with pytest.raises(
        ConfigError, match=rf"^{field}: shape \({size},\) but expected \({expected},\)$"
    ):
        compiled.core().InclinedCircle(c)


def _core_pieces(sc, settings: RunSettings | None = None, **changes):
    """The core's plant, controller, circle and settings for a scenario (settings changed)."""
    ctrl = sc.controller()
    run = settings or RunSettings(dt=1e-3, duration=0.02)
    s = compiled.simulator_settings(sc.robot, run, ctrl.gains.Gamma, sc.a_true)
    for name, value in changes.items():
        setattr(s, name, value)
    return (compiled.make_plant(sc.robot, sc.plant_model()), compiled.make_controller(ctrl),
            compiled.make_trajectory(sc.trajectory()), s)  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"lower": np.zeros(3)}, r"lower: shape \(3,\) but expected \(7,\)"),
        ({"upper": np.zeros(8)}, r"upper: shape \(8,\) but expected \(7,\)"),
        ({"inverted_joint_names": ["a"]}, "inverted_joint_names: one name per joint"),
        ({"a_true": np.zeros(0)}, r"a_true: shape \(0,\) but expected \(20,\)"),
        ({"Gamma": np.eye(3)}, r"Gamma: shape \(3, 3\) but expected \(20, 20\)"),
        ({"substeps": 0}, "substeps and record_every must be positive"),
        ({"record_every": -1}, "substeps and record_every must be positive"),
    ],
)
def test_a_simulator_setting_that_does_not_fit_is_one_line(practical, changes, message) -> None:
    pieces = _core_pieces(practical, **changes)
    keys = list(row_shapes(practical.robot.n, (), 20).items())
    with pytest.raises(ConfigError, match=f"^{message}") as info:
        compiled.core().Simulator(*pieces, keys)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------- recorded keys


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ([("clearance", ())], "run-file key 'clearance': the compiled core does not record it"),
        ([("phi", (6,))], r"run-file key 'phi': shape \(6,\) but the compiled core records \(7,\)"),
        ([("t", (1,))], r"run-file key 't': shape \(1,\) but the compiled core records \(\)"),
        ([("a_hat", (20, 1))], r"run-file key 'a_hat': shape \(20, 1\) but the compiled core"),
        ([("t", ()), ("t", ())], "run-file key 't' is given twice"),
    ],
)
def test_the_core_refuses_a_key_it_does_not_record(practical, keys, message) -> None:
    with pytest.raises(ConfigError, match=f"^{message}") as info:
        compiled.core().Simulator(*_core_pieces(practical), keys)
    assert "\n" not in str(info.value)


def test_the_core_records_the_keys_it_is_given_in_their_order(practical) -> None:
    """A subset of the schema's keys, in another order: those rows only, the same numbers."""
    pieces = _core_pieces(practical)
    shapes = row_shapes(practical.robot.n, (), 20)
    subset = [(k, shapes[k]) for k in ("tau", "lyapunov", "t", "momentum")]
    q0, v0 = practical.initial_state()
    some = compiled.core().Simulator(*pieces, subset).run(q0, v0, 20)
    every = compiled.core().Simulator(*pieces, list(shapes.items())).run(q0, v0, 20)
    assert list(some.arrays) == ["tau", "lyapunov", "t", "momentum"]
    assert list(every.arrays) == list(shapes)
    for key in some.arrays:
        np.testing.assert_array_equal(some.arrays[key], every.arrays[key], err_msg=key)
    assert some.arrays["t"].shape == (21,) and some.arrays["tau"].shape == (21, 7)


def test_the_stub_is_installed_beside_the_core() -> None:
    """ffadapt/_core.pyi, generated by the build from the module itself."""
    from pathlib import Path

    stub = Path(compiled.core().__file__).with_name("_core.pyi")
    text = stub.read_text()
    for name in ("ControllerSettings", "CircleSettings", "SimulatorSettings", "RunResult"):
        assert f"class {name}" in text, name
    assert "settings: ControllerSettings" in text


# --------------------------------------------------------------------------- selection


def test_auto_takes_compiled_for_the_built_in_controller(practical) -> None:
    res = simulate(practical, duration=0.05)
    assert res.metadata["backend"] == "compiled" and res.run.metadata["backend"] == "compiled"


def test_auto_takes_compiled_for_a_python_controller(practical) -> None:
    """A user's Controller (a subclass of the paper's one included) runs on the compiled
    plant under ``auto``, called back."""
    for ctrl in (joint_pd(practical), adaptive_subclass(practical)):
        res = simulate(practical, controller=ctrl, duration=0.05)
        assert res.metadata["backend"] == "compiled", type(ctrl).__name__


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_dense_and_non_uniform_gains_agree(practical, mode) -> None:
    """Λ_q non-uniform and coupled (its URDF order matters), Γ⁻¹ with off-diagonal
    entries: the core's dense products (a diagonal gain takes a diagonal path) and its
    reversal of Λ_q into the inverted chain's order agree with the reference."""
    from ffadapt.control import Gains

    g = practical.gains
    n, p = g.n, g.Gamma_inv.shape[0]
    rng = np.random.default_rng(3)
    A = rng.normal(size=(n, n))
    Lambda_q = np.diag(np.linspace(0.5, 4.0, n)) + 0.05 * (A @ A.T)  # symmetric positive
    d = np.sqrt(np.diag(g.Gamma_inv))
    B = rng.normal(size=(p, p))
    coupling = 0.1 * (B @ B.T) / p  # small against the unit diagonal
    Gamma_inv = np.diag(d) @ (np.eye(p) + coupling) @ np.diag(d)
    gains = Gains(g.K_v, g.Lambda, Lambda_q, Gamma_inv, name="dense", n=n)
    assert_runs_agree(practical.replace(gains=gains), {}, duration=1.0, mode=mode)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_built_in_scenario_runs_compiled(name) -> None:
    """``auto`` takes the compiled loop for every scenario and every run of its comparison;
    ``compiled`` refuses none."""
    sc = get_scenario(name)
    for label in sc.runs:
        ctrl = sc.make_controller(label, sc.control_rate)
        for backend in ("auto", "compiled"):
            res = simulate(sc, controller=ctrl, duration=0.01, backend=backend)
            assert res.metadata["backend"] == "compiled", (label, backend)


def test_models_the_core_lacks_are_refused_and_auto_falls_back(practical) -> None:
    """A user's own Sensors and trajectory run on Python: ``compiled`` refuses them in one
    line, ``auto`` takes Python."""
    from ffadapt.sim import CompiledSimulator, Simulator
    from ffadapt.sim.sensors import Sensors

    class Mine(Sensors):
        def model(self, robot, control_period, seed=0):
            return SensorNoise().model(robot, control_period, seed)

        def scaled(self, factor):
            return self

        def to_dict(self):
            return {"model": "mine"}

    sc = practical.replace(sensors=Mine(), mode="sampled", control_rate=1e3)
    with pytest.raises(ConfigError, match="has no model of Mine sensors") as info:
        simulate(sc, duration=0.02, backend="compiled")
    assert "\n" not in str(info.value)
    assert simulate(sc, duration=0.02).metadata["backend"] == "python"
    settings = RunSettings(dt=1e-3, duration=0.01)
    circle = practical.trajectory()

    def trajectory(t):
        return circle(t)

    with pytest.raises(ConfigError, match="runs an InclinedCircle, not function"):
        CompiledSimulator(practical.robot, practical.plant_model(), practical.controller(),
                          trajectory, settings)  # fmt: skip
    Simulator(practical.robot, practical.plant_model(), practical.controller(), trajectory,
              settings)  # fmt: skip


def test_cli_runs_paper_noisy_compiled(tmp_path: Path) -> None:
    """``ffadapt simulate --scenario paper-noisy --backend compiled``: its five runs (the
    rivals Python controllers on the compiled plant)."""
    out = tmp_path / "noisy"
    assert main(["simulate", "--scenario", "paper-noisy", "--backend", "compiled",
                 "--duration", "0.05", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["backend"] == "compiled"
    assert sorted(summary["runs"]) == ["acceleration_based", "adaptive", "composite",
                                       "momentum_identification", "non_adaptive"]  # fmt: skip


def test_unknown_backend_is_refused(practical) -> None:
    with pytest.raises(ConfigError, match="backend 'fortran' is not one of"):
        simulate(practical, duration=0.05, backend="fortran")


def test_bad_start_is_refused_before_entering_the_core(practical) -> None:
    """The Python path's checks, the same one-line StateError."""
    from ffadapt.sim import CompiledSimulator

    sim = CompiledSimulator(practical.robot, practical.plant_model(), practical.controller(),
                            practical.trajectory(), RunSettings(dt=1e-3, duration=0.1))  # fmt: skip
    q0, v0 = practical.initial_state()
    bad = q0.copy()
    bad[3:7] *= 2.0
    with pytest.raises(StateError, match=r"measurement.q\[3:7\]: quaternion has norm 2"):
        sim.run(bad, v0)
    with pytest.raises(StateError, match=r"measurement.v: shape \(5,\)"):
        sim.run(q0, v0[:5])


def test_core_errors_are_ffadapt_errors(practical) -> None:
    """Bad input given straight to the core raises ffadapt exceptions, one line each."""
    reg = make_regressor(practical.regressor)
    with pytest.raises(ConfigError, match=r"^q: shape \(3,\) but expected \(14,\)$"):
        reg.update(np.zeros(3), np.zeros(13))
    from ffadapt.exceptions import CoreError, FFAdaptError

    with pytest.raises(ConfigError, match="Pinocchio could not build the model"):
        compiled.core().Regressor("<robot", np.zeros((9, 10)), [8, 1], [np.eye(10)] * 2)
    assert issubclass(CoreError, FFAdaptError)


def test_cli_backend_unavailable_is_one_line_exit_2(monkeypatch, tmp_path: Path, capsys) -> None:
    monkeypatch.setattr(compiled, "_core", None)
    code = main(["simulate", "--scenario", "practical", "--duration", "0.05", "--backend",
                 "compiled", "--out", str(tmp_path / "out"), "--quiet"])  # fmt: skip
    _, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "not built" in err and "pip install" in err
    with pytest.raises(BackendUnavailable):
        simulate(practical_scenario(), duration=0.05, backend="compiled")


def test_cli_backends_give_the_same_numbers(tmp_path: Path) -> None:
    """ffadapt simulate --backend compiled / python: summary.json names the backend and the
    figures agree."""
    summaries = {}
    for backend in ("compiled", "python"):
        out = tmp_path / backend
        assert main(["simulate", "--scenario", "practical", "--duration", "0.3", "--backend",
                     backend, "--out", str(out), "--quiet", "--adapt", "on"]) == 0  # fmt: skip
        summaries[backend] = json.loads((out / "summary.json").read_text())
        assert summaries[backend]["settings"]["backend"] == backend
    a = summaries["compiled"]["runs"]["adaptive"]
    b = summaries["python"]["runs"]["adaptive"]
    for key in ("rms_position_error", "final_orientation_error"):
        assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12), key


@pytest.mark.parametrize("duration", [1e12, 1e300])  # [s]
def test_absurd_durations_are_one_line_errors(practical, duration) -> None:
    """More rows or steps than the core can count: a ConfigError, not a crash."""
    with pytest.raises(ConfigError, match=r"too many rows|compiled core runs|steps; at most"):
        simulate(practical, duration=duration, backend="compiled")


def _panda_scenario():
    robot = build_panda_chaser()
    # a start away from the panda's joint limits and singularities
    phi0 = np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.9, 0.8])  # [rad]
    return practical_scenario(robot=robot).replace(name="panda", phi0=phi0)


def largest_deviations() -> dict[str, float]:
    """The agreement matrix of this module, run once: the largest deviation of each kind."""
    import itertools

    worst: dict[str, float] = {}
    runs = [
        (practical_scenario(), {"reading": r, "adapt": a, **({} if ns else NO_NULLSPACE)},
         {"duration": 2.0, "mode": m})
        for m, r, a, ns in itertools.product(
            ("continuous", "sampled"), ("exact", "printed"), (True, False), (True, False)
        )
    ]  # fmt: skip
    runs += [(paper_scenario(), {"reading": r, "adapt": a}, {"duration": 2.0})
             for r, a in itertools.product(("exact", "printed"), (True, False))]  # fmt: skip
    runs += [(_panda_scenario(), {"adapt": True}, {"duration": 2.0, "mode": m})
             for m in ("continuous", "sampled")]  # fmt: skip
    runs += [(practical_scenario(), PYTHON_CONTROLLERS[c], {"duration": 2.0, "mode": m})
             for c in ("joint_pd", "adaptive_subclass")
             for m in ("continuous", "sampled")]  # fmt: skip
    runs += [(sensing_scenario(s, a), {}, {"duration": 1.0}) for s in SENSORS for a in ACTUATORS]
    runs += [(get_scenario("paper-noisy"), c, {"duration": 1.0})
             for c in PYTHON_CONTROLLERS.values()]  # fmt: skip
    runs += [(get_scenario("paper-excited"), {}, {"duration": 2.0}),
             (get_scenario("paper-excited"), {}, {"duration": 2.0, "mode": "sampled",
                                                   "control_rate": 1000.0})]  # fmt: skip
    for sc, controller, settings in runs:
        for key, value in assert_runs_agree(sc, controller, **settings).items():
            worst[key] = max(worst.get(key, 0.0), value)
    return worst


if __name__ == "__main__":
    # python tests/test_compiled.py: the measured agreement quoted in docs/performance.md
    for key, value in largest_deviations().items():
        print(f"{key:>14}  {value:.2g}")
