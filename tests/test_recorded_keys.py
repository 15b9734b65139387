"""Both closed loops record exactly the run-file schema's loop keys, in its order and shapes.

:func:`ffadapt.sim.schema.row_shapes` is the one list of what a loop records: the Python
recorder allocates it and the compiled core is given it (``CompiledSimulator.keys``), with
the groups of the run's sensors and actuators. These
tests hold the raw :class:`~ffadapt.sim.recording.SimulationResult` of each backend (before
``simulate()`` adds the derived keys and the run's constants) to it, key for key, shape for
shape. The compiled cases skip, with the reason, where the core is not built.
"""

from __future__ import annotations

import pytest

from ffadapt.scenarios import practical_scenario
from ffadapt.sim import (
    ActuatorModel,
    CompiledSimulator,
    RunSettings,
    SensorNoise,
    Simulator,
    compiled,
    row_shapes,
)
from ffadapt.sim.schema import BY_NAME

needs_core = pytest.mark.skipif(
    not compiled.is_available(), reason=compiled.unavailable_reason() or "core not built"
)


@pytest.fixture(scope="module")
def practical():
    return practical_scenario()


def _settings(mode: str) -> RunSettings:
    rate = 500.0 if mode == "sampled" else None  # [Hz]: two steps a control period
    return RunSettings(dt=1e-3, duration=0.02, mode=mode, control_rate=rate)


def _assert_schema(arrays: dict, expected: dict, rows: int) -> None:
    assert list(arrays) == list(expected)
    for key, shape in expected.items():
        assert arrays[key].shape == (rows, *shape), key
        assert BY_NAME[key].source == "loop", key


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_core)])
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_raw_arrays_are_the_loop_keys(practical, backend, mode) -> None:
    sc = practical
    ctrl = sc.controller()
    settings = _settings(mode)
    cls = Simulator if backend == "python" else CompiledSimulator
    sim = cls(sc.robot, sc.plant_model(), ctrl, sc.trajectory(), settings, a_true=sc.a_true)
    res = sim.run(*sc.initial_state())
    assert res.complete, res.message
    _assert_schema(res.arrays, row_shapes(sc.robot.n, (), ctrl.p), settings.rows)
    assert "clearance" not in res.arrays  # derived after the loop, from the rows


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_core)])
def test_both_record_the_groups_they_have(practical, backend) -> None:
    """Sensors and actuators add their groups' keys, nothing else."""
    sc = practical
    ctrl = sc.controller()
    settings = _settings("sampled")
    cls = Simulator if backend == "python" else CompiledSimulator
    sim = cls(sc.robot, sc.plant_model(), ctrl, sc.trajectory(), settings,
              a_true=sc.a_true, sensors=SensorNoise.servicer(),
              actuators=ActuatorModel(saturate=True))  # fmt: skip
    res = sim.run(*sc.initial_state())
    expected = row_shapes(sc.robot.n, ("sensors", "actuators"), ctrl.p)
    _assert_schema(res.arrays, expected, settings.rows)


@needs_core
def test_the_compiled_simulator_is_given_the_schema(practical) -> None:
    sc = practical
    ctrl = sc.controller()
    sim = CompiledSimulator(sc.robot, sc.plant_model(), ctrl, sc.trajectory(), _settings("sampled"))
    assert sim.keys == row_shapes(sc.robot.n, (), ctrl.p)
    noisy = CompiledSimulator(sc.robot, sc.plant_model(), ctrl, sc.trajectory(),
                              _settings("sampled"), sensors=SensorNoise.servicer())  # fmt: skip
    assert noisy.keys == row_shapes(sc.robot.n, ("sensors",), ctrl.p)
