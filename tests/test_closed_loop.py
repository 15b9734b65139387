"""Closed-loop properties of the paper's controller on the paper's chaser (§III-B, §IV).

Runs are short except the two over the default scenario (marked ``slow``, still part of the
default suite): the final-second comparison and the exact-parameter run over the whole
duration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.controllers import Measurement, Reference
from ffadapt.metrics import orientation_error_angle, position_error
from ffadapt.scenarios import paper_scenario
from ffadapt.simulation import Simulator, simulate


@pytest.fixture(scope="module")
def scenario():
    return paper_scenario()


def test_exact_parameters_error_decays_exponentially(scenario) -> None:
    """Exact parameters, no adaptation, exact reading: started on the reference (s = 0,
    s_q = 0) with a pose error x̃(0), s stays zero and x̃' = -K_v x̃, so |e_p| falls as
    exp(-20 t) (K_v = 20 /s) over 0.5 s (a factor e^-10), and the orientation error angle
    as exp(-10 t)."""
    sc = scenario.with_parameters(a_nominal=scenario.a_true)
    ctrl = sc.controller(adapt=False)
    q0, _ = sc.initial_state()
    offset = np.array([0.01, -0.006, 0.008])  # [m] desired minus actual at t = 0
    R_off = pin.exp3(np.array([0.004, 0.002, -0.003]))  # [rad]
    R0 = pin.Quaternion(q0[6], q0[3], q0[4], q0[5]).toRotationMatrix()
    quat_d = pin.SE3ToXYZQUAT(pin.SE3(R_off @ R0, np.zeros(3)))[3:]
    pose_d = np.concatenate([q0[:3] + offset, quat_d])

    def desired(t: float) -> Reference:
        return Reference(pose_d, np.zeros(6), np.zeros(6))

    # initial velocity on the reference: v = [eta; phidot_r] makes s = 0 and s_q = 0
    v_zero = np.zeros(sc.robot.n + 6)
    state0 = ctrl.initial_state(Measurement(0.0, q0, v_zero), desired(0.0))
    out0 = ctrl.compute(Measurement(0.0, q0, v_zero), desired(0.0), state0)
    v0 = out0.reference_velocity.copy()
    sim = Simulator(sc.robot, sc.plant_model(), ctrl, desired, dt=1e-3, record_dt=0.05)
    res = sim.run(q0, v0, 0.5)
    assert res.complete, res.message
    a = {**res.arrays}
    e = position_error(a)
    expected = np.linalg.norm(offset) * np.exp(-20.0 * a["t"])
    # relative 1e-6: RK4 at 1 ms on exp(-20 t) has relative error ~(20 h)^4/120 per step
    np.testing.assert_allclose(e, expected, rtol=1e-6, atol=1e-13)
    # the quaternion error's vector part obeys d/dt eps = -1/2 (xi I + [eps]x) K_o eps, so the
    # angle decays at K_o / 2 = 10 /s; the (xi - 1) ~ angle^2/8 correction is 4e-6 here
    eo = orientation_error_angle(a)
    np.testing.assert_allclose(eo, eo[0] * np.exp(-10.0 * a["t"]), rtol=1e-4, atol=1e-13)


def test_lyapunov_function_never_increases(scenario) -> None:
    """Paper's uncertainties, adaptation on, exact reading: V(t) with the true parameters
    does not increase (V̇ = -sᵀΛs - s_qᵀΛ_q s_q <= 0), up to integration error."""
    res = simulate(scenario, adapt=True, duration=2.0, record_dt=0.001)
    assert res.complete, res.message
    V = res.run.lyapunov
    assert np.all(np.isfinite(V))
    # RK4 at 1 ms: the local error of V per step is O(h^5) relative; 1e-10 V(0) per step
    # leaves margin and is far below the decrease the gains produce
    assert np.max(np.diff(V)) <= 1e-10 * V[0], np.max(np.diff(V))
    assert V[-1] < V[0]


def test_printed_reading_runs_and_differs(scenario) -> None:
    """The printed reading is offered as in the paper's text: it runs, and it is a different
    controller (its phiddot_r is not the derivative of its phidot_r)."""
    ctrl = scenario.controller(adapt=True, reading="printed")
    res = simulate(scenario, controller=ctrl, duration=0.2)
    exact = simulate(scenario, adapt=True, duration=0.2)
    assert res.run.num_samples == exact.run.num_samples
    assert np.abs(res.run.tau - exact.run.tau).max() > 1e-6


@pytest.mark.slow
def test_exact_parameters_track_to_round_off_over_the_run(scenario) -> None:
    """With exact parameters the end-effector follows the circle to round-off over the whole
    default duration, within the joint velocity limits of the model."""
    res = simulate(scenario.with_parameters(a_nominal=scenario.a_true), adapt=False)
    assert res.complete, res.message
    m = res.metrics
    assert m["max_position_error"] <= 1e-9, m["max_position_error"]  # [m]
    assert m["max_orientation_error"] <= 1e-9, m["max_orientation_error"]  # [rad]
    assert np.all(np.abs(res.run.dphi) <= scenario.robot.limits.velocity)


@pytest.fixture(scope="module")
def non_adaptive_run(scenario):
    """The non-adaptive run of the default scenario (the same in paper-fast-adaptation:
    the scenarios differ only in Γ⁻¹, which a frozen estimate does not use)."""
    return simulate(scenario, adapt=False)


@pytest.mark.slow
def test_adaptation_beats_no_adaptation(scenario, non_adaptive_run) -> None:
    """Default scenario and duration, paper's Γ⁻¹, the same start: adaptation lowers the
    final-second RMS position error (measured 3.34 mm against 14.0 mm, 4.2x; README). The
    issue's 10x goal is not reached with Γ⁻¹ as printed in 32 s; the next test shows it with
    ten times faster adaptation."""
    adaptive = simulate(scenario, adapt=True)
    assert adaptive.complete, adaptive.message
    assert non_adaptive_run.complete, non_adaptive_run.message
    a = adaptive.metrics["final_second_rms_position_error"]
    b = non_adaptive_run.metrics["final_second_rms_position_error"]
    assert b >= 3 * a, (a, b)
    # the estimates moved towards the truth: the parameter error shrank
    assert (
        adaptive.metrics["final_parameter_error"]
        < non_adaptive_run.metrics["final_parameter_error"]
    )


@pytest.mark.slow
def test_fast_adaptation_beats_no_adaptation_tenfold(non_adaptive_run) -> None:
    """paper-fast-adaptation (Γ⁻¹ x 10): the adaptive run's final-second RMS position error
    is at least ten times smaller than the non-adaptive run's (measured 20.7x)."""
    from ffadapt.scenarios import get_scenario

    adaptive = simulate(get_scenario("paper-fast-adaptation"), adapt=True)
    assert adaptive.complete, adaptive.message
    a = adaptive.metrics["final_second_rms_position_error"]
    b = non_adaptive_run.metrics["final_second_rms_position_error"]
    assert b >= 10 * a, (a, b)
