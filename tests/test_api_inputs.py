"""Every public function refuses bad arguments with an ffadapt exception of one line.

Each case calls a function of ``ffadapt.__all__`` (or a method of what they return) with one
argument replaced by a value of the wrong kind or range, drawn by Hypothesis from a pool of
usual mistakes; the call must succeed or raise :class:`ffadapt.FFAdaptError` whose message
is one line — never an ``AttributeError`` or a numpy error from deep inside. (Calls with the
wrong number of arguments are Python's own ``TypeError`` and are not tested.)
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ffadapt
from ffadapt.control import AccelerationBasedController
from ffadapt.dynamics.parameters import physical_to_dynamic
from ffadapt.exceptions import FFAdaptError
from ffadapt.sim import ActuatorModel, SensorNoise
from ffadapt.sim.trajectory import Excitation, InclinedCircle

BAD = st.sampled_from(
    [None, "x", "", 5, -1, 0, 1e300, math.nan, math.inf, True, [], [1, 2], {}, object(),
     np.zeros(3), np.full(20, np.nan), b"bytes", 10**400, -(10**400), 1j, "3", np.int64(-1),
     np.float32(np.nan), np.bool_(True), np.zeros((2, 3)), (1, 2, 3), np.array(["a", "b"])]
)  # fmt: skip


@pytest.fixture(scope="module")
def env() -> dict[str, Any]:
    robot = ffadapt.load_paper_chaser()
    sc = ffadapt.get_scenario("practical")
    q, v = sc.initial_state()
    ctrl = sc.controller()
    ref = sc.trajectory()(0.0)
    m = ffadapt.Measurement(0.0, q, v)
    return {"robot": robot, "sc": sc, "q": q, "v": v, "ctrl": ctrl, "ref": ref, "m": m,
            "x0": ctrl.initial_state(m, ref)}  # fmt: skip


def _cases(e: dict[str, Any]) -> dict[str, tuple[Callable[..., Any], list[Any]]]:
    """Function and good arguments; each argument in turn is replaced by a bad value."""
    sc, robot = e["sc"], e["robot"]
    g = sc.gains
    return {
        "simulate": (
            lambda s, a, d, m: ffadapt.simulate(s, a, duration=d, mode=m),
            [sc, True, 0.01, "continuous"],
        ),
        "get_scenario": (lambda n, d: ffadapt.get_scenario(n, duration=d), ["practical", 1.0]),
        "Scenario.replace": (
            lambda dt, dur, rate, sens: sc.replace(
                dt=dt, duration=dur, control_rate=rate, sensors=sens
            ),
            [1e-3, 1.0, None, None],
        ),
        "Scenario.with_parameters": (lambda a, b: sc.with_parameters(a, b), [sc.a_true, None]),
        "compute_dynamics": (ffadapt.compute_dynamics, [robot, e["q"], e["v"]]),
        "Gains": (
            lambda K, L, Lq, G: ffadapt.Gains(K, L, Lq, G),
            [g.K_v, g.Lambda, g.Lambda_q, g.Gamma_inv],
        ),
        "AdaptiveController": (
            lambda r, gg, a, damping: ffadapt.AdaptiveController(r, gg, a, dls_damping=damping),
            [robot, g, sc.a_nominal, 1e-6],
        ),
        "AdaptiveController.compute": (e["ctrl"].compute, [e["m"], e["ref"], e["x0"]]),
        "Measurement in compute": (
            lambda q, v: e["ctrl"].compute(ffadapt.Measurement(0.0, q, v), e["ref"], e["x0"]),
            [e["q"], e["v"]],
        ),
        "Regressor": (ffadapt.Regressor, [robot]),
        "FreeFloatingRobot.from_urdf": (
            lambda p, ee, t: ffadapt.FreeFloatingRobot.from_urdf(p, ee, target_link=t),
            [ffadapt.paper.CHASER_URDF, "ee", "target"],
        ),
        "robot.to_inverted": (robot.to_inverted, [np.r_[np.zeros(6), 1.0, np.zeros(7)]]),
        "load_run": (ffadapt.load_run, [os.devnull]),
        "Run.from_mapping": (ffadapt.Run.from_mapping, [{}]),
        "Simulator": (
            lambda r, pm, c, tr, settings: ffadapt.Simulator(r, pm, c, tr, settings),
            [robot, sc.plant_model(), e["ctrl"], sc.trajectory(), sc.run_settings()],
        ),
        "Simulator.run": (
            lambda q0, v0, prog: ffadapt.Simulator(
                robot,
                sc.plant_model(),
                e["ctrl"],
                sc.trajectory(),
                ffadapt.sim.RunSettings(dt=1e-3, duration=0.01),
            ).run(q0, v0, progress=prog),
            [e["q"], e["v"], False],
        ),
        "simulate progress": (
            lambda prog, limits: ffadapt.simulate(
                sc, duration=0.01, progress=prog, check_limits=limits, backend="python"
            ),
            [False, True],
        ),
        "SensorNoise": (
            lambda pos, counts, lat: SensorNoise(
                ee_position=pos, encoder_counts=counts, latency=lat
            ),
            [1e-3, 2**18, 1],
        ),
        "ActuatorModel": (
            lambda sat, noise, lag, seed: ActuatorModel(sat, noise, lag, seed),
            [True, 0.1, 0.01, 0],
        ),
        "Excitation": (
            lambda a, f, oa, of, ramp: Excitation(a, f, oa, of, ramp),
            [0.02, 0.1, (0.03, 0.03, 0.06), (0.11, 0.17, 0.23), 2.0],
        ),
        "InclinedCircle": (
            lambda start, quat, radius, period, direction, excitation: InclinedCircle(
                start,
                quat,
                radius=radius,
                period=period,
                direction=direction,
                excitation=excitation,
            ),
            [e["q"][:3], e["q"][3:7], 0.3, 30.0, -1.0, None],
        ),
        "AccelerationBasedController": (
            lambda period, cutoff, forgetting, prior, effort: AccelerationBasedController(
                robot,
                g,
                sc.a_nominal,
                control_period=period,
                cutoff=cutoff,
                forgetting=forgetting,
                prior_std=prior,
                effort_limits=effort,
            ),
            [1e-3, 20.0, 1.0, None, None],
        ),
        "make_controller": (sc.make_controller, ["acceleration_based", 1000.0]),
        "scenario factory": (
            lambda name, dur, dt, mode, rate, seed: ffadapt.get_scenario(
                name, duration=dur, dt=dt, mode=mode, control_rate=rate, seed=seed
            ),
            ["practical", 1.0, 1e-3, "sampled", 500.0, 3],
        ),
        "Scenario circle": (
            lambda radius, ramp, direction: sc.replace(
                circle={**sc.circle, "radius": radius, "ramp": ramp, "direction": direction}
            ),
            [0.3, 2.0, 1.0],
        ),
        "Scenario fields": (
            lambda seed, runs, reading, robot_: sc.replace(
                sensor_seed=seed, runs=runs, reading=reading, robot=robot_
            ),
            [0, ("adaptive",), "exact", robot],
        ),
        "RunSettings": (
            lambda dt, dur, mode, rate, rec: ffadapt.sim.RunSettings(
                dt=dt, duration=dur, mode=mode, control_rate=rate, record_dt=rec
            ),
            [1e-3, 1.0, "sampled", 500.0, None],
        ),
    }


@settings(
    max_examples=1500 if os.environ.get("HYPOTHESIS_PROFILE") == "dev" else 150,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_public_functions_refuse_bad_arguments_in_one_line(env, data) -> None:
    cases = _cases(env)
    name = data.draw(st.sampled_from(sorted(cases)))
    fn, args = cases[name]
    i = data.draw(st.integers(0, len(args) - 1))
    args = list(args)
    args[i] = data.draw(BAD)
    try:
        fn(*args)
    except FFAdaptError as err:
        assert "\n" not in str(err), (name, i, str(err))


def _numpy_scalar(x: Any) -> Any:
    """``x`` as the numpy scalar of its kind (bools, ints and floats; anything else as it is)."""
    if isinstance(x, bool):
        return np.bool_(x)
    if isinstance(x, int):
        return np.int64(x)
    if isinstance(x, float):
        return np.float32(x) if x == float(np.float32(x)) else np.float64(x)
    if isinstance(x, tuple):
        return tuple(_numpy_scalar(v) for v in x)
    return x


@pytest.mark.parametrize(
    "name",
    ["simulate", "get_scenario", "Scenario.replace", "simulate progress", "SensorNoise",
     "ActuatorModel", "Excitation", "InclinedCircle", "AccelerationBasedController",
     "make_controller", "scenario factory", "Scenario circle", "RunSettings", "Gains",
     "AdaptiveController"],
)  # fmt: skip
def test_numpy_scalars_are_taken_wherever_python_numbers_are(env, name: str) -> None:
    """np.float32, np.int64 and np.bool_ in place of every number and bool of a good call."""
    fn, args = _cases(env)[name]
    fn(*args)  # the premise: the good call succeeds
    fn(*[_numpy_scalar(a) for a in args])


def _chaser_scenario(edit: tuple[str, str] | None = None, target: str | None = "target") -> Any:
    """The practical scenario on the shipped chaser, its URDF edited once."""
    text = ffadapt.paper.CHASER_URDF.read_text()
    if edit is not None:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1], 1)
    robot = ffadapt.FreeFloatingRobot.from_string(text, "ee", target_link=target)
    return ffadapt.scenarios.practical_scenario(robot=robot)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda sc: sc.make_controller("acceleration_based", control_rate=0), "control_rate"),
        (lambda sc: ffadapt.simulate(sc, duration=10**400), "beyond any floating-point"),
        (lambda sc: ffadapt.simulate(sc, duration=0.02, progress="yes"), "progress"),
        (lambda sc: sc.with_parameters(a_true=np.r_[-sc.a_true[:1], sc.a_true[1:]]),
         "a_true: the base is not a rigid body: mass -134.4 kg"),
        (lambda sc: sc.with_parameters(a_true=1e200 * sc.a_true), "is not a rigid body"),
        (lambda sc: sc.replace(circle={**sc.circle, "radius": -0.3}), "circle radius"),
        (lambda sc: sc.replace(circle={**sc.circle, "direction": 5}), "circle direction = 5"),
        (lambda sc: sc.replace(circle={**sc.circle, "colour": 5}), "circle: "),
        (lambda sc: sc.replace(circle={**sc.circle, "excitation": Excitation(0.3)}),
         "radius amplitude 0.3 m is not below the radius 0.3 m"),
        (lambda sc: SensorNoise(ee_position=10**400), "sensor ee_position"),
        (lambda sc: ActuatorModel(lag="0.1"), "actuator lag"),
        (lambda sc: Excitation(orientation_amplitude=None), "expected three numbers"),
        (lambda sc: AccelerationBasedController(sc.robot, sc.gains, sc.a_nominal,
                                                control_period="1e-3"), "control_period"),
        (lambda sc: _chaser_scenario(target=None), "has no target link"),
        (lambda sc: sc.replace(base_pose0=np.r_[1e300, 0.0, 0.0, sc.base_pose0[3:]]),
         "from the world origin"),
        (lambda sc: sc.with_parameters(a_true=np.r_[
            physical_to_dynamic(1e9, np.zeros(3), np.diag([5e11, 5e11, 7e11])),
            physical_to_dynamic(1e-9, np.zeros(3), np.diag([1e-12, 1e-12, 1.5e-12]))]),
         "the plant's mass matrix is ill-conditioned"),
    ],
)  # fmt: skip
def test_named_cases_are_refused_naming_the_argument(call: Callable[..., Any], words: str) -> None:
    """The cases of issue 21 that raised ZeroDivisionError, OverflowError, TypeError or ran
    to 'complete' with non-physical values."""
    sc = ffadapt.get_scenario("practical")
    with pytest.raises(FFAdaptError) as err:
        call(sc)
    assert words in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_massless_base_is_refused_alike_on_both_backends() -> None:
    """The two backends gave different messages; now the robot is refused before either: its
    mass matrix is singular."""
    with pytest.raises(ffadapt.URDFError, match=r"mass matrix is singular.*: base"):
        _chaser_scenario(
            ('<mass value="134.4"/>\n      <inertia ixx="17.28" ixy="0.0" ixz="0.0" iyy="19.2" '
             'iyz="0.0" izz="21.12"/>', '<mass value="0"/><inertia ixx="0" ixy="0" ixz="0" '
             'iyy="0" iyz="0" izz="0"/>')
        )  # fmt: skip


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda S, sc, run, tmp: S.run_sweep("x", 1, tmp / "s"), "config: expected SweepConfig"),
        (lambda S, sc, run, tmp: S.run_sweep(S.load_config(), 1, None), "--out: expected a path"),
        (lambda S, sc, run, tmp: S.run_sweep(S.load_config(), 1, tmp / "s", workers="2"),
         "--workers '2'"),
        (lambda S, sc, run, tmp: S.run_sweep(S.load_config(), 1, tmp / "s", evaluate=5),
         "evaluate: expected a function"),
        (lambda S, sc, run, tmp: S.run_sweep(S.load_config(), 1, tmp / "s", progress="no"),
         "progress: expected True or False"),
        (lambda S, sc, run, tmp: S.load_config(5), "--config: expected a path"),
        (lambda S, sc, run, tmp: ffadapt.studies.run_comparison("x", tmp / "o"),
         "scenario: expected Scenario"),
        (lambda S, sc, run, tmp: ffadapt.studies.run_comparison(sc, None), "out: expected a path"),
        (lambda S, sc, run, tmp: ffadapt.studies.run_comparison(sc, tmp / "o", extra_metadata=[1]),
         "extra_metadata"),
        (lambda S, sc, run, tmp: ffadapt.analysis.write_figures({"a": run}, tmp, fmt="bmp"),
         "figure format"),
        (lambda S, sc, run, tmp: ffadapt.analysis.write_figures([run], tmp), "runs: expected"),
        (lambda S, sc, run, tmp: ffadapt.analysis.write_figures({"a": run}, tmp, dpi=10**9),
         "dpi"),
        (lambda S, sc, run, tmp: ffadapt.analysis.write_figures({"a": 5}, tmp), "runs['a']"),
        (lambda S, sc, run, tmp: ffadapt.analysis.summarize({}), "lack the key(s)"),
        (lambda S, sc, run, tmp: ffadapt.Clearance("x"), "robot: expected FreeFloatingRobot"),
        (lambda S, sc, run, tmp: ffadapt.replay.find_runs(5), "run: expected a path"),
        (lambda S, sc, run, tmp: ffadapt.replay.write_html("x", tmp / "r.html"), "runs:"),
    ],
)  # fmt: skip
def test_entry_points_of_the_subpackages_check_their_arguments(
    tmp_path, call: Callable[..., Any], words: str
) -> None:
    """The public functions of ffadapt.studies, .analysis and .replay, and Clearance: they
    raised AttributeError, TypeError or matplotlib's ValueError."""
    import ffadapt.analysis
    import ffadapt.replay
    import ffadapt.studies
    from ffadapt.studies import sweep as S

    sc = ffadapt.get_scenario("practical")
    run = ffadapt.simulate(sc, duration=0.02).run
    with pytest.raises(FFAdaptError) as err:
        call(S, sc, run, tmp_path)
    assert words in str(err.value) and "\n" not in str(err.value), str(err.value)
    assert not (tmp_path / "s").exists() and not (tmp_path / "o").exists()
