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
from ffadapt.exceptions import FFAdaptError

BAD = st.sampled_from(
    [None, "x", "", 5, -1, 0, 1e300, math.nan, math.inf, True, [], [1, 2], {}, object(),
     np.zeros(3), np.full(20, np.nan), b"bytes"]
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
