"""The composite law: the certified V never rises with exact data, and V_dot is (C4)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.control import Measurement
from ffadapt.control.composite import CompositeAdaptiveController
from ffadapt.exceptions import ConfigError
from ffadapt.scenarios import simulate


def _controller(sc, **kw):
    return CompositeAdaptiveController(
        sc.robot,
        sc.gains,
        sc.a_nominal,
        regressor=sc.regressor,
        dls_damping=sc.dls_damping,
        nullspace_gain=sc.nullspace_gain,
        centering_gain=sc.centering_gain,
        **kw,
    )


@pytest.mark.parametrize("gain", ["constant", "least-squares"])
def test_certified_lyapunov_function_never_rises_with_exact_data(practical, gain):
    ctrl = _controller(practical, gain=gain, R0=1e3, rate_limit=100.0)
    res = simulate(practical, controller=ctrl, duration=1.5, record_dt=1e-3, backend="python",
                   record_controller_state=True)  # fmt: skip
    assert res.complete
    states, arrays = res.controller_state, res.run.to_arrays()
    # the record is the certified V of (C3) / (C5): the controller gives its weight (Γ, Omega)
    V = arrays["lyapunov"]
    # V ~ 1.2e3; a step's round-off is ~1e-13 of it (measured: largest rise 2.3e-13)
    assert np.diff(V).max() <= 1e-12 * V[0]
    assert V[-1] < V[0]

    # and dV/dt is the sum of the three terms of (C4): central differences at 1 ms match to
    # O(dt^2) of the rate (measured agreement ~1e-6 relative)
    t, traj = arrays["t"], practical.trajectory()
    for k in (300, 900, 1400):
        pose, tw = arrays["ee_pose"][k], arrays["ee_twist"][k]
        R = pin.XYZQUATToSE3(pose).rotation
        q, v = practical.robot.inverted_state_from_ee(
            pose, arrays["phi"][k], np.r_[R.T @ tw[:3], R.T @ tw[3:]], arrays["dphi"][k]
        )
        rate = sum(ctrl.lyapunov_rate(Measurement(t[k], q, v), traj(t[k]), states[k]).values())
        fd = (V[k + 1] - V[k - 1]) / (t[k + 1] - t[k - 1])
        assert fd == pytest.approx(rate, rel=1e-3, abs=1e-9)


def test_composite_refuses_the_printed_reading_and_a_projection_without_period(practical):
    with pytest.raises(ConfigError, match="reading"):
        _controller(practical, reading="printed")
    with pytest.raises(ConfigError, match="control_period"):
        _controller(practical, projection=True)
    with pytest.raises(ConfigError, match="R0"):
        _controller(practical, R0=-1.0)
