"""The contract between the simulator and a user's controller (docs/development.md).

A controller sees copies of what the loop holds: whatever it does to the measurement, the
reference or its state, the plant and the record change only through its torques. Anything
it returns or raises that breaks the contract — at the first call or later — ends the run
as ``controller_error`` or ``non_finite`` with the rows kept (at least the start); a
``state_size()`` that is not a whole number of entries is refused before the run, and a
discrete-time controller in another mode or at another rate too.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ffadapt.control import Controller, ControlOutput, Measurement, Reference
from ffadapt.exceptions import ConfigError
from ffadapt.scenarios import practical_scenario, simulate
from ffadapt.sim.loop import MAX_CONTROLLER_STATE

N = 7  # the chaser's joints


@pytest.fixture(scope="module")
def scenario():
    return practical_scenario()


class Scripted(Controller):
    """A controller whose every part is given: ``compute(m, r, x) -> output``."""

    def __init__(
        self,
        compute: Any = None,
        size: Any = 0,
        initial: Any = None,
        estimate: Any = None,
    ) -> None:
        self._compute = compute or (lambda m, r, x: ControlOutput(np.zeros(N), np.zeros_like(x)))
        self._size, self._initial, self._estimate = size, initial, estimate

    def state_size(self) -> Any:
        if callable(self._size):
            return self._size()
        return self._size

    def initial_state(self, measurement: Measurement, reference: Reference) -> Any:
        if callable(self._initial):
            return self._initial(measurement, reference)
        return np.zeros(self._size) if self._initial is None else self._initial

    def compute(self, measurement: Measurement, reference: Reference, state: np.ndarray) -> Any:
        return self._compute(measurement, reference, state)

    def parameter_estimate(self, state: np.ndarray) -> Any:
        if callable(self._estimate):
            return self._estimate(state)
        return self._estimate


def _zero(m: Measurement, r: Reference, x: np.ndarray) -> ControlOutput:
    return ControlOutput(np.zeros(N), np.zeros_like(x))


def _vandal(m: Measurement, r: Reference, x: np.ndarray) -> ControlOutput:
    """Writes into everything it is given, flags and all, then returns zero torque."""
    for a in (m.q, m.v, r.pose, r.twist, r.accel, x):
        a.flags.writeable = True
        a += 0.5
    return ControlOutput(np.zeros(N), np.zeros_like(x))


@pytest.mark.parametrize("backend", ["python"])
def test_a_controller_that_writes_into_its_inputs_changes_nothing(scenario, backend) -> None:
    """measurement.q[0] += 0.5 used to move the plant 25 m in 0.05 s; writing into
    reference.pose rewrote the recorded ee_pose_des. With copies, the run is the same as
    that of a controller that only reads them."""
    quiet = simulate(scenario, controller=Scripted(_zero, 3), duration=0.05, backend=backend)
    vandal = simulate(scenario, controller=Scripted(_vandal, 3), duration=0.05, backend=backend)
    assert quiet.complete and vandal.complete, vandal.message
    for key in ("ee_pose", "ee_pose_des", "ee_twist_des", "base_pose", "phi", "tau"):
        np.testing.assert_array_equal(getattr(vandal.run, key), getattr(quiet.run, key), key)


def test_the_adaptive_controller_is_unchanged_by_the_copies(scenario) -> None:
    """The paper's controller through the Python loop gives the compiled core's run (the
    agreement tests hold both to the same numbers; here: to round-off of 50 steps)."""
    py = simulate(scenario, duration=0.05, backend="python")
    auto = simulate(scenario, duration=0.05, backend="auto")
    np.testing.assert_allclose(py.run.ee_pose, auto.run.ee_pose, atol=1e-9)  # round-off


def _at_first_call(result: Any) -> Any:
    return lambda m, r, x: result


class _Booby(ControlOutput):
    """A ControlOutput whose torque raises when it is read."""

    @property  # type: ignore[override]
    def tau(self) -> np.ndarray:
        raise RuntimeError("read me not")

    @tau.setter
    def tau(self, value: np.ndarray) -> None:
        pass


@pytest.mark.parametrize(
    ("compute", "reason", "words"),
    [
        (_at_first_call(ControlOutput(np.full(N, np.nan), np.zeros(0))), "non_finite",
         "non-finite torque"),
        (_at_first_call(ControlOutput(np.full(N, np.inf), np.zeros(0))), "non_finite",
         "non-finite torque"),
        (_at_first_call(ControlOutput(np.zeros(5), np.zeros(0))), "controller_error",
         "tau of shape (5,)"),
        (_at_first_call(ControlOutput(np.zeros(N), np.zeros(4))), "controller_error",
         "state_derivative of shape (4,)"),
        (lambda m, r, x: 1 / len(""), "non_finite", "division by zero"),
        (lambda m, r, x: {}["missing"], "controller_error", "KeyError"),
        (_at_first_call(None), "controller_error", "returned NoneType"),
        (_at_first_call((np.zeros(N), np.zeros(0))), "controller_error", "returned tuple"),
        (_at_first_call(ControlOutput(np.zeros(N, complex), np.zeros(0))), "controller_error",
         "tau of complex128"),
        (_at_first_call(ControlOutput(np.array([object()] * N), np.zeros(0))),
         "controller_error", "tau of object"),
        (_at_first_call(ControlOutput(None, np.zeros(0))), "controller_error", "tau of NoneType"),
        (_at_first_call(ControlOutput(np.zeros(N), np.zeros(0), np.zeros(3))),
         "controller_error", "reference_velocity"),
        (_at_first_call(_Booby(np.zeros(N), np.zeros(0))), "controller_error",
         "its output raised RuntimeError: read me not"),
    ],
)  # fmt: skip
def test_a_controller_failing_at_its_first_call_keeps_the_start(
    scenario, compute, reason: str, words: str
) -> None:
    """It used to end in ``RunFileError: key 't' has shape (0,)``: now the run stops with the
    category and keeps the start as its one row (zero torque: none was applied)."""
    res = simulate(scenario, controller=Scripted(compute), duration=0.05, backend="python")
    assert not res.complete and res.stop_reason == reason, res.message
    assert words in res.message and "t = 0 s" in res.message, res.message
    assert res.run.num_samples == 1 and res.run.t[0] == 0.0
    np.testing.assert_array_equal(res.run.tau, 0.0)


@pytest.mark.parametrize(
    ("controller", "words"),
    [
        (Scripted(initial=lambda m, r: {}["x"]), "initial_state raised KeyError"),
        (Scripted(size=3, initial=np.zeros(5)), "initial_state returned (5,)"),
        (Scripted(size=3, initial="abc"), "initial_state returned str"),
        (Scripted(size=2, initial=np.array([1.0, np.nan])), "initial_state is not finite"),
        (Scripted(estimate=lambda x: 1 / len("")), "parameter_estimate raised ZeroDivisionError"),
        (Scripted(estimate="abc"), "parameter_estimate returned 'abc'"),
        (Scripted(estimate=np.full(20, np.inf)), "parameter_estimate is infinite"),
    ],
)
def test_initial_state_and_estimate_that_break_the_contract(scenario, controller, words) -> None:
    res = simulate(scenario, controller=controller, duration=0.05, backend="python")
    assert not res.complete and words in res.message, res.message
    assert res.stop_reason in ("controller_error", "non_finite")
    assert res.run.num_samples == 1


def test_an_estimate_that_changes_length_stops_the_run(scenario) -> None:
    sizes = iter([20, 20, 20, 3])
    res = simulate(
        scenario, controller=Scripted(estimate=lambda x: np.zeros(next(sizes, 3))),
        duration=0.05, backend="python",
    )  # fmt: skip
    assert res.stop_reason == "controller_error" and "expected None or 20 numbers" in res.message
    assert res.run.num_samples >= 2


@pytest.mark.parametrize(
    ("size", "words"),
    [
        (-1, "= -1: expected a whole number >= 0"),
        (2.5, "expected a whole number, got float 2.5"),
        ("3", "expected a whole number, got str '3'"),
        (True, "expected a whole number, got bool True"),
        (10**12, f"at most {MAX_CONTROLLER_STATE:.3g}"),
        (lambda: {}["x"], "state_size() raised KeyError"),
    ],
)
def test_state_size_is_checked_before_the_run(scenario, size, words: str) -> None:
    """-1, 2.5, "3", True and 10**12 (a 7 TiB allocation) ended in numpy errors."""
    with pytest.raises(ConfigError, match=r"Scripted\.state_size\(\)") as err:
        simulate(scenario, controller=Scripted(size=size), duration=0.05, backend="python")
    assert words in str(err.value)


def test_numpy_integers_are_a_state_size(scenario) -> None:
    res = simulate(scenario, controller=Scripted(size=np.int64(2)), duration=0.02)
    assert res.complete


def test_the_acceleration_based_rival_runs_only_as_built() -> None:
    """It differentiates the measured velocity over its control period: continuous mode or
    another rate gave silently wrong estimates."""
    from ffadapt.scenarios import get_scenario

    sc = get_scenario("paper-noisy")
    rival = sc.make_controller("acceleration_based")
    with pytest.raises(ConfigError, match="cannot run in continuous mode"):
        simulate(sc.replace(sensors=None), controller=rival, mode="continuous", duration=0.05)
    with pytest.raises(ConfigError, match=r"built for a control period of 0\.001 s"):
        simulate(sc, controller=rival, control_rate=500.0, duration=0.05)
    assert simulate(sc, controller=rival, duration=0.01).complete


# --------------------------------------------------------------------------- random outputs

_ARRAYS = st.one_of(
    st.none(),
    st.integers(-3, 3),
    st.sampled_from(["x", b"y", (), [], {}, object(), 1j]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=9),
    st.integers(0, 9).map(np.zeros),
    st.integers(0, 9).map(lambda k: np.zeros(k, complex)),
    st.integers(0, 9).map(lambda k: np.zeros(k, bool)),
    st.integers(0, 9).map(lambda k: np.full(k, np.nan)),
    st.just(np.zeros((N, 1))),
    st.just(np.zeros(N)),
    st.just(np.ones(N, dtype=np.int32)),
)
_OUTPUTS = st.one_of(
    st.builds(ControlOutput, _ARRAYS, _ARRAYS, _ARRAYS, _ARRAYS),
    _ARRAYS,
    st.tuples(_ARRAYS, _ARRAYS),
)


@settings(
    max_examples=60 * (10 if os.environ.get("HYPOTHESIS_PROFILE") == "dev" else 1),
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(first=_OUTPUTS, later=_OUTPUTS, size=st.sampled_from([0, 0, 3]))
def test_any_output_ends_as_a_run_or_a_stop_category(scenario, first, later, size) -> None:
    """Random return values and types at the first and the later calls: the run completes or
    stops with a category, a one-line message and its rows kept — never an exception."""
    calls = {"n": 0}

    def compute(m: Measurement, r: Reference, x: np.ndarray) -> Any:
        calls["n"] += 1
        return first if calls["n"] == 1 else later

    res = simulate(scenario, controller=Scripted(compute, size), duration=0.02, backend="python")
    assert res.complete or res.stop_reason in ("controller_error", "non_finite"), res.message
    assert "\n" not in res.message and res.run.num_samples >= 1
    assert math.isfinite(res.run.t[-1])
