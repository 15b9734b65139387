"""``ffadapt bench``: it runs and writes valid JSON (no timing is asserted), and the
Pinocchio facts its floor and the regressor's hot path rely on.

Timings depend on the machine and its load, so nothing here compares a time with a limit;
the smoke test uses one repetition of the shortest settings.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.cli import main
from ffadapt.dynamics import Regressor
from ffadapt.robot import FreeFloatingRobot
from ffadapt.studies.bench import TARGETS
from ffadapt.studies.bench_cases import synthetic_arm_urdf

TOP_LEVEL = (
    "controller_floor_ratio",
    "rk4_continuous_floor_ratio",
    "realtime_factor_sampled_1khz",
    "realtime_factor_continuous",
    "scaling_exponent",
)


def test_bench_quick_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--repeat", "1", "--json", str(path)]) == 0
    out, _ = capsys.readouterr()
    assert "controller evaluation" in out and "real-time factor" in out and str(path) in out
    r = json.loads(path.read_text())
    for key in TOP_LEVEL:
        assert isinstance(r[key], float) and math.isfinite(r[key]), key
    for key in ("controller_floor_ratio", "rk4_continuous_floor_ratio",
                "realtime_factor_sampled_1khz", "realtime_factor_continuous"):  # fmt: skip
        assert r[key] > 0.0, key
    for key in ("floor_controller_us", "floor_plant_us", "controller_us", "rk4_continuous_us",
                "rk4_sampled_1khz_us"):  # fmt: skip
        assert r[key] > 0.0, key
    for key in ("user_controller_realtime_factor_continuous",
                "user_controller_realtime_factor_sampled_1khz",
                "noisy_realtime_factor_sampled_1khz",
                "noisy_realtime_factor_sampled_1khz_record_every_sample",
                "acceleration_based_realtime_factor_sampled_1khz",
                "acceleration_based_controller_us", "compute_dynamics_us",
                "projection_us", "projection_cuts_us", "projection_newton_steps",
                "compute_dynamics_floor_us", "compute_dynamics_floor_ratio"):  # fmt: skip
        assert isinstance(r[key], float) and math.isfinite(r[key]) and r[key] > 0.0, key
    assert any("crba" in c for c in r["floor_controller_calls"])
    assert any("computeCoriolisMatrix" in c for c in r["floor_controller_calls"])
    assert [a["n"] for a in r["arms"]] == [7, 14, 28]
    assert set(r["targets"]) == {key for key, _, _ in TARGETS}
    for t in r["targets"].values():
        assert isinstance(t["met"], bool)
    assert r["machine"]["cores"] >= 1 and r["machine"]["pinocchio"] == pin.__version__
    from ffadapt.sim import compiled

    if compiled.is_available():  # the compiled figures on top, the Python ones beside them
        assert r["backend"] == "compiled" and r["floor_timed_in"] == "C++ loop"
        for key in TOP_LEVEL:
            assert isinstance(r["python"][key], float) and math.isfinite(r["python"][key]), key
            assert r["python"][key] != r[key], key  # measured, not copied
        assert "compiled" in out and "python" in out
    else:
        assert r["backend"] == "python" and "python" not in r


def test_bench_bad_repeat_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--quick", "--repeat", "0"]) == 2
    _, err = capsys.readouterr()
    assert "--repeat" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("n", [7, 14])
def test_synthetic_arm(n: int) -> None:
    """The benchmark's arm: n revolute joints, base at the tip, target in the root body."""
    robot = FreeFloatingRobot.from_string(synthetic_arm_urdf(n), "ee", target_link="target")
    assert robot.n == n and robot.inverted_model.nv == 6 + n
    assert robot.total_mass == pytest.approx(168.0 + 140.0 + 3.3 * n, rel=1e-12)
    assert [b.joint_id for b in Regressor(robot).bodies] == [robot.tip_joint, 1]


def test_coriolis_matrix_leaves_the_jacobians(paper_chaser: FreeFloatingRobot,
                                              rng: np.random.Generator) -> None:  # fmt: skip
    """What the floor and ``Regressor.update`` rely on (pin 4.1): after ``crba`` and
    ``computeCoriolisMatrix`` the LOCAL joint Jacobians and their time variation read from
    ``data`` are those of ``computeJointJacobiansTimeVariation``; the root free flyer's are
    ``[I 0]`` and zero."""
    model = Regressor(paper_chaser).known_model
    for _ in range(5):
        q, v = paper_chaser.to_inverted(*paper_chaser.random_state(rng))
        ref, data = model.createData(), model.createData()
        pin.computeJointJacobiansTimeVariation(model, ref, q, v)
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)
        for j in range(1, model.njoints):
            for get in (pin.getJointJacobian, pin.getJointJacobianTimeVariation):
                # the same recursion on the same numbers: identical
                np.testing.assert_array_equal(get(model, data, j, pin.LOCAL),
                                              get(model, ref, j, pin.LOCAL))  # fmt: skip
        E = np.zeros((6, model.nv))
        E[:, :6] = np.eye(6)
        # the free flyer's Jacobian through its placement and back: round-off of a rotation
        np.testing.assert_allclose(pin.getJointJacobian(model, data, 1, pin.LOCAL), E, atol=1e-14)
        dJ = pin.getJointJacobianTimeVariation(model, data, 1, pin.LOCAL)
        np.testing.assert_allclose(dJ, 0.0, atol=1e-13 * max(1.0, np.abs(v).max()))
