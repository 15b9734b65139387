"""The composite law with memory (K1)-(K3): the certified V never rises with exact data, the
memory term's rates and its consistency, bad settings."""

from __future__ import annotations

import numpy as np
import pytest

from ffadapt.control.composite_memory import MemoryCompositeController
from ffadapt.control.estimation import RLSSettings
from ffadapt.exceptions import ConfigError


@pytest.fixture(scope="module")
def exact():
    """``paper-noisy`` with exact measurements (sampled at 1 kHz, saturating actuators)."""
    from ffadapt.scenarios import get_scenario

    return get_scenario("paper-noisy").replace(sensors=None)


@pytest.fixture(scope="module")
def exact_run(exact):
    """6 s of the memory composite law, exact measurements, every state recorded."""
    from ffadapt.scenarios import simulate

    ctrl = exact.make_controller("composite", rows="first-moment")
    res = simulate(exact, controller=ctrl, duration=6.0, record_dt=1e-3, backend="python",
                   record_controller_state=True)  # fmt: skip
    return ctrl, res


def test_certified_lyapunov_function_never_rises_with_exact_data(exact, exact_run):
    """(K3): once the memory term acts (the rows get weight from ~2 s) V falls at every sample.

    Before, the law is the paper's in sampled mode, whose zero-order hold leaves O(Δ²) rises
    (measured: largest 7.1e-8 = 6e-11 of V, at 0.25 s, the same for the paper's law alone on
    this run); after 2 s none (measured: V falls by at least 1.6e-5 of itself a sample).
    """
    _, res = exact_run
    assert res.complete and res.saturated_samples == 0
    V = res.run.to_arrays()["lyapunov"]
    t = res.run.t[1:]
    rise = np.diff(V)
    assert rise.max() <= 1e-10 * V[0]
    assert rise[t > 2.5].max() < 0.0
    assert V[-1] < 0.2 * V[0]  # the memory term acts: the paper's law alone keeps ~99 %
    # the estimate the torque uses has moved towards the truth in its masses
    a_hat, a = res.run.a_hat[-1], exact.a_true
    assert abs(a_hat[10] - a[10]) < 0.1 * a[10] and abs(a_hat[0] - a[0]) < 0.1 * a[0]


def test_the_memory_term_is_consistent_and_its_rates_bounded(exact, exact_run):
    """With exact rows, M a = m (the term vanishes at the truth); M's rates lie in [0, ν]."""
    ctrl, res = exact_run
    states = res.controller_state
    p = ctrl.p
    checked = 0
    for k in (2500, 4000, 5999):
        M = states[k][ctrl._M].reshape(p, p)
        m = states[k][ctrl._m]
        if not np.any(M):
            continue
        checked += 1
        # in Γ^1/2 coordinates M is symmetric with eigenvalues in [0, ν]
        S = ctrl._Gamma_half @ M @ ctrl._Gamma_inv_half
        assert np.allclose(S, S.T, atol=1e-9 * ctrl.rate)
        lam = np.linalg.eigvalsh(0.5 * (S + S.T))
        assert lam.min() >= -1e-9 * ctrl.rate and lam.max() <= ctrl.rate * (1 + 1e-9)
        # the memory term at the truth: round-off of the rows' sums against a rate of 1/s
        # (measured ~1e-7 kg/s on the masses, 1e-4 of the same term at the planned model)
        at_truth = M @ exact.a_true - m
        at_start = M @ exact.a_nominal - m
        assert np.abs(at_truth).max() <= 1e-3 * np.abs(at_start).max()
    assert checked == 3


def test_bad_settings_are_refused(exact):
    settings = RLSSettings(
        control_period=1e-3, velocity_std=(1.0,) * 13, linear_rows="first-moment"
    )
    law = {"regressor": exact.regressor}
    for kwargs, match in [
        ({"rate": 0.0}, "rate"),
        ({"rate": 2000.0}, "rate"),
        ({"epsilon": 1.0}, "epsilon"),
        ({"projection": "yes"}, "projection"),
        ({"reading": "printed"}, "reading"),
    ]:
        with pytest.raises(ConfigError, match=match):
            MemoryCompositeController(exact.robot, exact.gains, exact.a_nominal,
                                      settings=settings, **law, **kwargs)  # fmt: skip
    with pytest.raises(ConfigError, match="linear_rows"):
        MemoryCompositeController(
            exact.robot, exact.gains, exact.a_nominal,
            settings=RLSSettings(control_period=1e-3, velocity_std=(1.0,) * 13), **law,
        )  # fmt: skip


def test_the_cores_torque_law_makes_the_python_laws_run(exact):
    """The exact reading's torque and update (13) evaluated by the core (the default where it
    is built) or by the Python law, the specification: the same 1 s run of exact
    measurements, within ten times the Python law's own deviation under a one-ulp start. The
    law amplifies round-off as the identifying controllers do (tests/test_compiled.py):
    measured, both deviations are 1e-14 in the estimate until 0.2 s, then 4.3e-5 (core) and
    4.7e-5 (one ulp) in a parameter of scale 168, 4e-10 / 2.4e-10 m of position."""
    from ffadapt import _native
    from ffadapt.control.compiled import CompiledTorqueLaw
    from ffadapt.scenarios import simulate

    if _native._core is None:
        pytest.skip("the compiled core is not built")

    def run(backend, scenario=exact):
        ctrl = scenario.make_controller("composite", torque_law_backend=backend)
        assert isinstance(ctrl._compiled_law, CompiledTorqueLaw) == (backend == "compiled")
        res = simulate(scenario, controller=ctrl, duration=1.0, backend="python")
        assert res.complete
        return res.run.to_arrays()

    def deviation(a, b):
        return {
            "position": np.abs(a["ee_pose"][:, :3] - b["ee_pose"][:, :3]).max(),
            "a_hat": np.abs(a["a_hat"] - b["a_hat"]).max(),
            "tau": np.abs(a["tau"] - b["tau"]).max(),
        }

    phi0 = np.array(exact.phi0, dtype=float)
    phi0[3] = np.nextafter(phi0[3], np.inf)  # [rad] one ulp
    py = run("python")
    dev = deviation(run("compiled"), py)
    own = deviation(run("python", exact.replace(phi0=phi0)), py)
    for key, tolerance in (("position", 1e-12), ("a_hat", 1e-12), ("tau", 1e-12)):
        assert dev[key] <= max(tolerance, 10.0 * own[key]), (key, dev, own)
    with pytest.raises(ConfigError, match="torque_law_backend"):
        exact.make_controller("composite", torque_law_backend="fortran")
