"""The servicer's sensors and navigation filter (ffadapt.sim.navigation).

What is asserted: the kinematic identity the angular velocity rests on, an unbiased tracker
whose latency compensation leaves no lag on a uniform motion, determinism of the noise,
the stated settings checks, and a closed loop that runs on it.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.exceptions import ConfigError
from ffadapt.sim.navigation import ServicerSensors

PERIOD = 1e-3  # [s]


def test_end_effector_angular_velocity_needs_no_base_linear_velocity(paper_chaser, rng) -> None:
    """The end-effector's angular velocity from the base's angular velocity and the joint
    rates alone: at random states it equals the true one (base linear velocity included) to
    round-off, which is why a gyro and encoders give it without any position sensor."""
    robot = paper_chaser
    for _ in range(20):
        q_b, v_b = robot.random_state(rng, velocity_scale=0.5)
        _, v_true = robot.to_inverted(q_b, v_b)
        q0 = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], q_b[7:]])  # base pose: any
        v0 = v_b.copy()
        v0[:3] = 0.0  # no base linear velocity
        _, v = robot.to_inverted(q0, v0)
        np.testing.assert_allclose(v[3:6], v_true[3:6], rtol=0, atol=1e-13)


def _uniform_translation(robot, velocity: np.ndarray, duration: float):
    """States of the whole robot drifting at a constant world velocity, joints still."""
    q_b = robot.base_configuration(np.array([0, 0, 0, 0, 0, 0, 1.0]), np.zeros(robot.n) + 0.3)
    q0, _ = robot.to_inverted(q_b)
    R = pin.XYZQUATToSE3(q0[:7]).rotation
    v = np.concatenate([R.T @ velocity, np.zeros(3 + robot.n)])
    for k in range(round(duration / PERIOD) + 1):
        q = q0.copy()
        q[:3] += velocity * k * PERIOD
        yield k * PERIOD, q, v


@pytest.mark.parametrize(("rate", "latency"), [(20.0, 0.05), (30.0, 0.02), (10.0, 0.0)])
def test_tracker_has_no_lag_on_a_uniform_motion(paper_chaser, rate, latency) -> None:
    """Frames taken in the past are compared with the estimate of their own instant: on a
    motion of constant velocity (after the start from rest) position and velocity converge
    to the truth, so the vision latency leaves no bias (a filter that compared each frame
    with the present estimate would trail by velocity x latency = up to 5 mm here)."""
    sensors = ServicerSensors(vision_rate=rate, vision_latency=latency, latency=0)
    model = sensors.model(paper_chaser, PERIOD)
    velocity = np.array([0.1, -0.05, 0.02])  # [m/s]
    for t, q, v in _uniform_translation(paper_chaser, velocity, 8.0):
        m = model.measure(t, q, v)
    R = pin.XYZQUATToSE3(m.q[:7]).rotation
    # the tracker's double pole at exp(-T_frame / 0.08 s): after 8 s (80 to 240 frames) the
    # start's error has decayed to below 1e-7 of the velocity
    np.testing.assert_allclose(m.q[:3], q[:3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(R @ m.v[:3], velocity, rtol=0, atol=1e-8)
    np.testing.assert_allclose(m.v[3:], 0.0, atol=1e-12)  # still joints, no rotation


def test_exact_sensors_give_the_state_up_to_their_filters(paper_chaser) -> None:
    """No noise, frames every sample without latency, fast filters: on a simulated run the
    measurement stays within the filters' lag of the truth."""
    from ffadapt.scenarios import get_scenario, simulate

    sensors = ServicerSensors(vision_rate=1000.0, vision_latency=0.0, latency=0,
                              joint_rate_cutoff=400.0, attitude_time_constant=1e-3,
                              position_time_constant=1e-3)  # fmt: skip
    sc = get_scenario("practical", mode="sampled", control_rate=1000.0).replace(sensors=sensors)
    run = simulate(sc, duration=1.0, backend="python").run
    assert run.complete
    # the tracker at 1 ms: its lag on the circle's acceleration (~0.01 m/s^2) is ~1e-8 m
    assert np.abs(run.ee_pose_measured[:, :3] - run.ee_pose[:, :3]).max() < 1e-7  # [m]
    assert np.abs(run.phi_measured - run.phi).max() == 0.0  # no noise, no quantisation
    # joint rates: backward differences of exact angles (half a sample late) through a
    # 400 Hz filter (about half a sample more): within 1.5 ms of joint acceleration
    ddphi = np.abs(np.gradient(run.dphi, run.t, axis=0)).max()
    assert np.abs(run.dphi_measured - run.dphi).max() <= 1.5e-3 * ddphi
    # the end-effector's angular velocity carries the same lag through the arm's kinematics
    assert np.abs(run.ee_twist_measured[:, 3:] - run.ee_twist[:, 3:]).max() <= 3e-3 * ddphi


def test_noise_is_seeded_and_levels_scale(paper_chaser) -> None:
    """The same seed gives the same measurements, another seed others; scaled(0) leaves no
    noise but keeps quantisation, rates and latencies; scaled(k) scales each noise level."""
    servicer = ServicerSensors.servicer()
    states = list(_uniform_translation(paper_chaser, np.array([0.01, 0, 0]), 0.2))

    def measurements(sensors, seed):
        model = sensors.model(paper_chaser, PERIOD, seed)
        return np.array([np.concatenate([m.q, m.v]) for m in (model.measure(*s) for s in states)])

    a, b, c = measurements(servicer, 1), measurements(servicer, 1), measurements(servicer, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    quiet = servicer.scaled(0.0)
    assert quiet.encoder_counts == 2**18 and quiet.vision_rate == servicer.vision_rate
    assert all(getattr(quiet, f) == 0.0 for f in ("vision_position", "gyro_noise", "joint_angle"))
    assert servicer.scaled(2.0).vision_position == 2 * servicer.vision_position
    quantum = 2 * math.pi / 2**18
    phi = paper_chaser.phi_from_inverted(measurements(quiet, 3)[:, 7 + 0 : 7 + paper_chaser.n])
    np.testing.assert_allclose(phi / quantum, np.round(phi / quantum), atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"vision_rate": 0.0}, "vision_rate"),
        ({"vision_latency": -0.01}, "vision_latency"),
        ({"gyro_noise": float("nan")}, "gyro_noise"),
        ({"encoder_counts": 2.5}, "whole number"),
        ({"latency": True}, "expected a number"),
        ({"position_time_constant": 0.0}, "position_time_constant"),
        ({"vision_latency": 11.0}, "at most 10 s"),
    ],
)
def test_bad_settings_are_one_line_errors(kwargs, words) -> None:
    with pytest.raises(ConfigError) as info:
        ServicerSensors(**kwargs)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_joint_rate_filter_must_be_below_nyquist(paper_chaser) -> None:
    with pytest.raises(ConfigError, match="below the Nyquist frequency 500 Hz"):
        ServicerSensors(joint_rate_cutoff=600.0).model(paper_chaser, PERIOD)
