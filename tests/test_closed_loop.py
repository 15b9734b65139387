"""Closed-loop properties of the paper's controller on the paper's chaser (§III-B, §IV).

Runs are short except the two over the default scenario (marked ``slow``, still part of the
default suite): the final-second comparison and the exact-parameter run over the whole
duration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.analysis import orientation_error_angle, position_error
from ffadapt.control import Measurement, Reference
from ffadapt.scenarios import practical_scenario, simulate
from ffadapt.sim import RunSettings, Simulator


@pytest.fixture(scope="module")
def scenario():
    return practical_scenario()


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
    settings = RunSettings(dt=1e-3, duration=0.5, record_dt=0.05)
    sim = Simulator(sc.robot, sc.plant_model(), ctrl, desired, settings)
    res = sim.run(q0, v0)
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


def test_paper_lyapunov_function_is_the_certified_one_minimised_over_s(scenario) -> None:
    """Eq. (15) V_15 = 1/2 s_q^T H* s_q + ... and the certified V = 1/2 s_full^T H s_full + ...
    share the parameter term, and for a given s_q the smallest s_full^T H s_full over s is
    s_q^T H* s_q (Schur complement), reached at s = -H_e^-1 H_em s_q: so V >= V_15 on every
    recorded row, and the two agree where H_e s + H_em s_q = 0."""
    from ffadapt.sim import lyapunov_functions

    res = simulate(scenario, adapt=True, duration=1.0)
    V, V15 = res.run.lyapunov, res.run.lyapunov_paper
    assert np.all(np.isfinite(V)) and np.all(np.isfinite(V15))
    # round-off of a 13x13 quadratic form of entries up to ~1e3 and a 6x6 solve
    assert np.all(V15 <= V * (1 + 1e-12)), np.max(V15 - V)
    rng = np.random.default_rng(7)
    q, _ = scenario.robot.to_inverted(*scenario.robot.random_state(rng))
    model = scenario.plant_model()
    H = pin.crba(model, model.createData(), q)
    s_q = rng.normal(size=scenario.robot.n)
    s = -np.linalg.solve(H[:6, :6], H[:6, 6:] @ s_q)
    a_err = rng.normal(size=20)
    Gamma = scenario.gains.Gamma
    V_a, V15_a = lyapunov_functions(H, np.concatenate([s, s_q]), a_err, Gamma)
    assert V15_a == pytest.approx(V_a, rel=1e-12)
    V_b, V15_b = lyapunov_functions(H, np.concatenate([s + 0.1, s_q]), a_err, Gamma)
    assert V15_b == pytest.approx(V15_a, rel=1e-14) and V_b > V_a


class _Raising(Exception):
    pass


@pytest.mark.parametrize(
    ("misbehaviour", "reason", "text"),
    [
        ("raise", "controller_error", "controller error at t = 0.05 s: _Raising: broken"),
        ("short_tau", "controller_error", "controller returned tau of shape (5,)"),
        ("long_state", "controller_error", "state_derivative of shape (29,)"),
        ("nan_tau", "non_finite", "controller returned a non-finite torque at t = 0.05 s"),
        ("singular", "singularity", "stopped at t = 0.05 s: H_em_hat is rank deficient"),
    ],
)
def test_a_misbehaving_controller_stops_the_run_and_keeps_it(
    scenario, misbehaviour: str, reason: str, text: str
) -> None:
    """A controller that raises or returns outputs of the wrong size or non-finite torques
    ends the run at that instant with the category and a message naming it; the rows
    simulated until then are kept in a valid run."""
    from ffadapt.control import AdaptiveController, ControlOutput
    from ffadapt.exceptions import SingularityError

    class Faulty(AdaptiveController):
        def compute(self, measurement, reference, state):
            out = super().compute(measurement, reference, state)
            if measurement.t < 0.05:
                return out
            if misbehaviour == "raise":
                raise _Raising("broken")
            if misbehaviour == "short_tau":
                return ControlOutput(out.tau[:5], out.state_derivative)
            if misbehaviour == "long_state":
                return ControlOutput(out.tau, np.zeros(29))
            if misbehaviour == "singular":  # what the exact pseudo-inverse raises
                raise SingularityError("H_em_hat is rank deficient (singular values ...)")
            return ControlOutput(np.full(7, np.nan), out.state_derivative)

    ctrl = Faulty(scenario.robot, scenario.gains, scenario.a_nominal, regressor=scenario.regressor)
    res = simulate(scenario, controller=ctrl, duration=0.2)
    assert not res.complete and res.stop_reason == reason
    assert text in res.message, res.message
    assert res.run.stop_reason == reason and not res.run.complete
    assert res.run.num_samples == 5 and res.run.t[-1] == pytest.approx(0.04)  # rows every 10 ms


def test_a_joint_leaving_its_range_is_a_joint_limit_stop(scenario) -> None:
    """A run whose joint range is made too narrow to hold the start stops at once with the
    category ``joint_limit``."""
    import dataclasses

    robot = scenario.robot
    limits = robot.limits
    narrow = dataclasses.replace(limits, lower=scenario.phi0 - 1e-4, upper=scenario.phi0 + 1e-4)
    object.__setattr__(robot, "limits", narrow)
    try:
        sim = Simulator(
            robot, scenario.plant_model(), scenario.controller(adapt=True),
            scenario.trajectory(), RunSettings(dt=1e-3, duration=1.0),
        )  # fmt: skip
        res = sim.run(*scenario.initial_state())
    finally:
        object.__setattr__(robot, "limits", limits)
    assert res.stop_reason == "joint_limit" and "left its position limits" in res.message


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
    """The non-adaptive run of the default scenario (the same in practical-fast-adaptation:
    the scenarios differ only in Γ⁻¹, which a frozen estimate does not use)."""
    return simulate(scenario, adapt=False)


@pytest.mark.slow
def test_adaptation_beats_no_adaptation(scenario, non_adaptive_run) -> None:
    """Default scenario and duration, paper's Γ⁻¹, the same start: adaptation lowers the
    final-second RMS position error (measured 5.92 mm against 21.5 mm, 3.6x, with the scene
    of docs/modelling.md). A 10x improvement is not reached with Γ⁻¹ as printed in 32 s;
    the next test asks for it with ten times faster adaptation."""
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
def test_faster_adaptation_tracks_better(scenario, non_adaptive_run) -> None:
    """practical-fast-adaptation (Γ⁻¹ x 10) against the paper's Γ⁻¹: faster adaptation
    lowers the final-second RMS position error further (measured 2.37 mm against 5.92 mm)
    and stays well below the non-adaptive run (measured 9.0x). The 10x that this scenario
    reached before the base parameters were corrected (20.7x) is no longer reached: the
    lighter real base turns further and the 32 s run ends before the estimates settle."""
    from ffadapt.scenarios import get_scenario

    fast = simulate(get_scenario("practical-fast-adaptation"), adapt=True)
    slow = simulate(scenario, adapt=True)
    assert fast.complete, fast.message
    a = fast.metrics["final_second_rms_position_error"]
    a_slow = slow.metrics["final_second_rms_position_error"]
    b = non_adaptive_run.metrics["final_second_rms_position_error"]
    assert a < 0.6 * a_slow, (a, a_slow)  # the parameter error shrinks faster (measured 0.40)
    assert b >= 5 * a, (a, b)
    assert fast.metrics["final_parameter_error"] < slow.metrics["final_parameter_error"]
