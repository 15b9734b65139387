"""The tumbling start: its momentum is the target's and stays so; the exact reading's V still
never rises; the controllers that identify estimate the momentum with the parameters."""

from __future__ import annotations

import numpy as np
import pytest

from ffadapt.exceptions import FFAdaptError
from ffadapt.scenarios import get_scenario, simulate
from ffadapt.scenarios.catalog import tumbling_momentum
from ffadapt.sim.recording import world_momentum


def test_initial_state_has_the_target_momentum(practical):
    h = tumbling_momentum(practical)
    sc = practical.replace(initial_momentum=h)
    assert np.allclose(h[:3], 0.0)
    # 5 deg/s on ~20 kg m^2: |L| ~ 1.8 kg m^2/s
    assert 1.0 < np.linalg.norm(h) < 3.0
    q, v = sc.initial_state()
    model = sc.plant_model()
    assert np.allclose(world_momentum(model, model.createData(), q, v), h, atol=1e-12)
    assert np.all(v[6:] == 0.0)  # the joints held through the capture


def test_exact_reading_keeps_its_guarantee_with_nonzero_momentum(practical):
    """V_dot = -s^T Λ s - s_q^T Λ_q s_q does not use the momentum's value (exact data, RK4)."""
    sc = practical.replace(initial_momentum=tumbling_momentum(practical))
    res = simulate(sc, duration=1.0, record_dt=1e-3, backend="python")
    assert res.complete
    # RK4 at 1 ms keeps the momentum to ~1e-13 kg m^2/s over a second
    assert np.abs(res.run.momentum - sc.initial_momentum).max() < 1e-9
    V = res.run.lyapunov
    assert np.diff(V).max() <= 1e-12 * V[0]  # round-off of V ~1e3


def test_paper_tumbling_scenario_and_bad_momenta():
    sc = get_scenario("paper-tumbling")
    assert sc.initial_momentum is not None and np.linalg.norm(sc.initial_momentum) > 1.0
    with pytest.raises(FFAdaptError, match="initial_momentum"):
        sc.replace(initial_momentum=np.full(6, np.nan))
    with pytest.raises(FFAdaptError, match="initial_momentum"):
        sc.replace(initial_momentum=np.zeros(5))
