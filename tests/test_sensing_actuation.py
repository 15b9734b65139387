"""Sensors, actuators and the acceleration-based rival (docs/studies.md): what a
controller measures, what the joints apply, and the estimator that needs accelerations.

Statistical checks use enough samples that the stated tolerance is several standard errors
wide (a sample standard deviation of N Gaussian draws has a relative standard error of
1/sqrt(2N): 1.6 % for N = 2000).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.exceptions import ConfigError
from ffadapt.scenarios import simulate
from ffadapt.sim import ActuatorModel, Actuators, RunSettings, SensorModel, SensorNoise, Simulator

PERIOD = 1e-3  # [s] control period of the sampled runs


@pytest.fixture(scope="module")
def practical():
    from ffadapt.scenarios import practical_sampled_scenario

    return practical_sampled_scenario()


def _random_states(robot, rng: np.random.Generator, count: int):
    for _ in range(count):
        yield robot.to_inverted(*robot.random_state(rng, velocity_scale=0.3))


# --------------------------------------------------------------------------- sensors


def test_exact_sensors_measure_the_truth(paper_chaser, rng) -> None:
    """Zero noise, no quantisation, no latency: the measurement is the state (round-off of
    the pose's conversions to SE(3) and back)."""
    model = SensorModel(paper_chaser, SensorNoise(), PERIOD, seed=3)
    for q, v in _random_states(paper_chaser, rng, 10):
        m = model.measure(0.0, q, v)
        np.testing.assert_allclose(m.q[:3], q[:3], rtol=0, atol=1e-15)
        assert abs(abs(m.q[3:7] @ q[3:7]) - 1.0) < 1e-15
        np.testing.assert_array_equal(m.q[7:], q[7:])
        np.testing.assert_array_equal(m.v, v)


def test_sensor_noise_has_the_stated_levels_and_is_reproducible(paper_chaser, rng) -> None:
    """2000 samples of one state: the errors' standard deviations are the levels (within
    5 %, three standard errors), angles are multiples of the encoder quantum, and the same
    seed gives the same draws."""
    noise = SensorNoise.servicer()
    q, v = next(_random_states(paper_chaser, rng, 1))
    a, b = SensorModel(paper_chaser, noise, PERIOD, seed=11), None
    errors = {"position": [], "attitude": [], "w": [], "dphi": [], "phi": []}
    R = pin.XYZQUATToSE3(q[:7]).rotation
    first = []
    for k in range(2000):
        m = a.measure(k * PERIOD, q, v)
        if k < 5:
            first.append(m.q.copy())
        errors["position"].append(m.q[:3] - q[:3])
        errors["attitude"].append(pin.log3(pin.XYZQUATToSE3(m.q[:7]).rotation @ R.T))
        errors["phi"].append(paper_chaser.phi_from_inverted(m.q[7:]))
        errors["dphi"].append(paper_chaser.phi_from_inverted(m.v[6:] - v[6:]))
    e = {k: np.asarray(x) for k, x in errors.items()}
    # the first sample is the start-up value repeated for one period of latency
    np.testing.assert_allclose(np.std(e["position"][1:]), noise.ee_position, rtol=0.05)
    np.testing.assert_allclose(np.std(e["attitude"][1:]), noise.ee_attitude, rtol=0.05)
    np.testing.assert_allclose(np.std(e["dphi"][1:]), noise.joint_rate, rtol=0.05)
    quantum = 2 * math.pi / noise.encoder_counts
    np.testing.assert_allclose(e["phi"] / quantum, np.round(e["phi"] / quantum), atol=1e-6)
    b = SensorModel(paper_chaser, noise, PERIOD, seed=11)
    for k in range(5):
        np.testing.assert_array_equal(b.measure(k * PERIOD, q, v).q, first[k])
    c = SensorModel(paper_chaser, noise, PERIOD, seed=12)
    assert not np.array_equal(c.measure(0.0, q, v).q, first[0])


def test_latency_delays_by_whole_periods(paper_chaser, rng) -> None:
    """With a latency of 3 periods the controller gets the state of three samples before
    (and the first one until then)."""
    model = SensorModel(paper_chaser, SensorNoise(latency=3), PERIOD)
    states = list(_random_states(paper_chaser, rng, 8))
    seen = [model.measure(k * PERIOD, q, v) for k, (q, v) in enumerate(states)]
    for k, m in enumerate(seen):
        np.testing.assert_array_equal(m.v, states[max(0, k - 3)][1])
        assert m.t == pytest.approx(max(0, k - 3) * PERIOD)


def test_gyro_bias_walks_with_the_stated_rate(paper_chaser, rng) -> None:
    """A bias random walk of σ_b: after k samples its variance is σ_b² k Δ (checked over
    400 seeds at k = 100, within 15 %: 2.1 standard errors of a variance of 400 draws)."""
    sigma_b = 1e-3
    q, v = next(_random_states(paper_chaser, rng, 1))
    ends = []
    for seed in range(400):
        model = SensorModel(paper_chaser, SensorNoise(ee_angular_velocity_bias=sigma_b),
                            PERIOD, seed)  # fmt: skip
        for k in range(101):
            m = model.measure(k * PERIOD, q, v)
        ends.append(m.v[3:6] - v[3:6])
    np.testing.assert_allclose(np.var(ends), sigma_b**2 * 100 * PERIOD, rtol=0.15)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"ee_position": -1e-3}, "ee_position = -0.001"),
        ({"joint_rate": math.nan}, "joint_rate = nan"),
        ({"latency": 1.5}, "latency = 1.5"),
        ({"encoder_counts": -4}, "encoder_counts = -4"),
        ({"latency": 10**6}, "at most 1000"),
    ],
)
def test_bad_sensor_settings_are_one_line_errors(kwargs, words) -> None:
    with pytest.raises(ConfigError) as info:
        SensorNoise(**kwargs)
    assert words in str(info.value) and "\n" not in str(info.value)


# --------------------------------------------------------------------------- actuators


def test_saturation_clips_and_counts() -> None:
    act = Actuators(ActuatorModel(), np.array([50.0, 50.0, 10.0]))
    assert np.array_equal(act.command(0.0, np.array([60.0, -5.0, -11.0])), [50.0, -5.0, -10.0])
    act.command(PERIOD, np.array([1.0, 2.0, 3.0]))
    act.command(2 * PERIOD, np.array([-70.0, 2.0, 3.0]))
    assert act.saturated_samples == 2 and act.saturated_per_joint.tolist() == [2, 0, 1]


def test_first_order_lag_is_solved_exactly() -> None:
    """τ(t_k + s) = τ_n + (τ(t_k) - τ_n) e^{-s/T}, continued across samples: after a step
    command held for 5 periods the applied torque is 1 - e^{-5Δ/T}."""
    T = 3e-3  # [s]
    act = Actuators(ActuatorModel(saturate=False, lag=T), np.array([1e3]))
    for k in range(5):
        act.command(k * PERIOD, np.array([1.0]))
        assert act.applied(k * PERIOD + 0.4e-3)[0] == pytest.approx(
            1 - math.exp(-(k * PERIOD + 0.4e-3) / T), rel=1e-12
        )
    act.command(5 * PERIOD, np.array([0.0]))  # released: decays from where it was
    assert act.applied(5 * PERIOD)[0] == pytest.approx(1 - math.exp(-5 * PERIOD / T), rel=1e-12)
    assert act.applied(6 * PERIOD)[0] == pytest.approx(
        (1 - math.exp(-5 * PERIOD / T)) * math.exp(-PERIOD / T), rel=1e-12
    )


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"torque_noise": -1.0}, "torque_noise = -1.0"),
        ({"lag": math.inf}, "lag = inf"),
        ({"saturate": "yes"}, "saturate = 'yes'"),
        ({"effort_scale": 0.0}, "effort_scale = 0.0"),
        ({"effort_scale": math.nan}, "effort_scale = nan"),
    ],
)
def test_bad_actuator_settings_are_one_line_errors(kwargs, words) -> None:
    with pytest.raises(ConfigError) as info:
        ActuatorModel(**kwargs)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_noise_and_lag_need_sampled_mode(practical) -> None:
    for kwargs in ({"sensors": SensorNoise()}, {"actuators": ActuatorModel(lag=1e-3)}):
        with pytest.raises(ConfigError, match="sampled mode"):
            Simulator(practical.robot, practical.plant_model(), practical.controller(),
                      practical.trajectory(), RunSettings(dt=1e-3, duration=0.1),
                      **kwargs)  # fmt: skip


# --------------------------------------------------------------------------- closed loop


def test_exact_sensors_and_ideal_actuators_change_nothing(practical) -> None:
    """A sensor model without noise, quantisation or latency and actuators far from their
    limits leave the closed loop as it was, to round-off (pose conversions, ~1e-15); the
    run file then also holds what was measured and commanded."""
    base = simulate(practical, adapt=True, duration=0.5)
    sc = practical.replace(sensors=SensorNoise(), actuators=ActuatorModel())
    modelled = simulate(sc, adapt=True, duration=0.5)
    a, b = base.run, modelled.run
    np.testing.assert_allclose(b.ee_pose, a.ee_pose, rtol=0, atol=1e-12)  # [m], quaternion
    np.testing.assert_allclose(b.tau, a.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b.phi_measured, b.phi, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(b.tau_commanded, b.tau)
    assert modelled.saturated_samples == 0 and a.phi_measured is None
    assert b.metadata["sensors"]["latency"] == 0 and b.metadata["actuators"]["saturate"]


def test_noisy_sensors_reach_the_controller_not_the_plant(practical) -> None:
    """With the servicer's sensor levels the recorded truth differs from what the controller
    measured by about those levels; momentum stays conserved (the plant is untouched)."""
    sc = practical.replace(sensors=SensorNoise.servicer(), sensor_seed=5)
    res = simulate(sc, adapt=True, duration=0.5)
    assert res.complete, res.message
    run = res.run
    d = np.linalg.norm(run.ee_pose_measured[1:, :3] - run.ee_pose[:-1, :3], axis=1)
    # one period of latency: the measurement of row k is the state of row k - 1 plus noise
    assert 0.5e-3 < np.sqrt(np.mean(d**2)) / np.sqrt(3) < 2e-3  # [m] about 1 mm per axis
    assert np.abs(run.momentum).max() < 1e-9


# --------------------------------------------------------------------------- the rival


def test_acceleration_based_rival_identifies_the_parameters_with_exact_measurements() -> None:
    """With exact measurements and a wide differentiator (2nd-order Butterworth at 200 Hz,
    so the filtered rows satisfy the dynamics to ~(1 Hz / 200 Hz)^2) and a residual sigma of
    0.01 the acceleration-based estimator identifies the masses, the target's centre of mass
    and principal inertias from an exciting trajectory within 2 s (measured: 0.01 kg, 9 um,
    0.012 kg m^2; tolerances ~10x that). Its rows pair the bilinear derivative at a sample
    with the torque at that instant (the mean of the two intervals'); pairing it with the
    earlier interval's torque alone measured 1.1 kg, 2.5 mm and 0.8 kg m^2."""
    from ffadapt.control import AccelerationBasedController
    from ffadapt.dynamics.parameters import describe
    from ffadapt.scenarios import practical_sampled_scenario
    from ffadapt.sim import Excitation

    sc = practical_sampled_scenario()
    ex = Excitation(0.03, 0.1, (0.05, 0.05, 0.05), (0.11, 0.17, 0.23), ramp=0.5)
    sc = sc.replace(circle={**sc.circle, "excitation": ex})
    ctrl = AccelerationBasedController(
        sc.robot, sc.gains, sc.a_nominal, control_period=PERIOD, regressor=sc.regressor,
        nullspace_gain=sc.nullspace_gain, centering_gain=sc.centering_gain, cutoff=200.0,
        residual_std=(0.01, 0.01),
    )  # fmt: skip
    res = simulate(sc, controller=ctrl, duration=2.0, record_controller_state=True)
    assert res.complete, res.message
    assert res.run.a_identified is not None
    est, true = describe(res.run.a_identified[-1]), describe(sc.a_true)
    for body in ("base", "target"):
        assert est[body]["mass"] == pytest.approx(true[body]["mass"], rel=1e-3), body
    np.testing.assert_allclose(est["target"]["com"], true["target"]["com"], atol=1e-4)  # [m]
    np.testing.assert_allclose(est["target"]["inertia"], true["target"]["inertia"], atol=0.1)


def test_saturated_samples_are_counted_into_the_summary(practical, tmp_path) -> None:
    """With every effort limit at 1 mN m (the start's commands reach 39 mN m) the commands
    clip from the first samples: the applied torque is the clipped command, and
    summary.json and the run file count the samples with a clipped joint."""
    import dataclasses
    import json

    from ffadapt.studies import run_comparison

    LIMIT = 1e-3  # [N m]
    robot = practical.robot
    limits = robot.limits
    object.__setattr__(robot, "limits", dataclasses.replace(limits, effort=np.full(robot.n, LIMIT)))
    try:
        sc = practical.replace(actuators=ActuatorModel(saturate=True))
        results = run_comparison(sc, tmp_path / "o", adapt="on", duration=0.05, record_dt=PERIOD)
    finally:
        object.__setattr__(robot, "limits", limits)
    run = results["adaptive"].run
    np.testing.assert_array_equal(run.tau, np.clip(run.tau_commanded, -LIMIT, LIMIT))
    clipped = int(np.sum(np.any(np.abs(run.tau_commanded) > LIMIT, axis=1)))
    assert clipped > 40  # of the 51 rows (a row per sample): the premise
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    count = summary["runs"]["adaptive"]["saturated_samples"]
    # the last row's command is recorded but not applied within the run: 50 or 51 counted
    assert count == run.metadata["saturated_samples"] and clipped - 1 <= count <= clipped


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_the_effort_scale_moves_the_limit_the_joints_saturate_at(practical, backend) -> None:
    """``effort_scale`` 2e-5 puts the URDF's 50 N m at 1 mN m (the start's commands reach
    39 mN m): on either backend the applied torque is the command clipped there, and the
    run's metadata names the scale (it is left out at 1, so older run files compare equal)."""
    from ffadapt import _native

    if backend == "compiled" and _native._core is None:
        pytest.skip("the compiled core is not built")
    scale = 2e-5
    limit = 50.0 * scale  # [N m]
    assert np.all(practical.robot.limits.effort == 50.0)  # the premise
    model = ActuatorModel(saturate=True, effort_scale=scale)
    np.testing.assert_array_equal(model.effort_limits(practical.robot.limits.effort), limit)
    assert "effort_scale" not in ActuatorModel().to_dict()
    sc = practical.replace(actuators=model)
    res = simulate(sc, duration=0.05, record_dt=PERIOD, backend=backend)
    assert res.metadata["backend"] == backend
    run = res.run
    np.testing.assert_array_equal(run.tau, np.clip(run.tau_commanded, -limit, limit))
    assert np.sum(np.any(np.abs(run.tau_commanded) > limit, axis=1)) > 40  # of 51 rows
    assert res.metadata["actuators"]["effort_scale"] == scale
