"""Excitation: the trajectory option that superposes sinusoids on the circle, the
excitation measure of a run and the scaled parameter errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.analysis import (
    excitation_measure,
    parameter_scales,
    scaled_parameter_errors,
    weighted_parameter_error,
)
from ffadapt.exceptions import ConfigError
from ffadapt.sim import Excitation, InclinedCircle

EXCITATION = Excitation(0.05, 0.13, (0.2, 0.15, 0.25), (0.11, 0.17, 0.07), ramp=2.0)


def _circle(excitation: Excitation | None = EXCITATION) -> InclinedCircle:
    q0 = np.array([0.1, 0.2, 0.3, 0.9]) / np.linalg.norm([0.1, 0.2, 0.3, 0.9])
    return InclinedCircle(start=np.zeros(3), quat=q0, period=30.0, excitation=excitation)


@pytest.mark.parametrize("t", [0.5, 1.7, 3.3, 10.0])
def test_excited_reference_has_exact_derivatives(t: float) -> None:
    """Twist and acceleration are the derivatives of pose and twist: central differences
    with h = 1e-5 s agree to ~1e-10 (their truncation error h² x third derivatives ~1e-10,
    round-off 1e-16 / h ~1e-11)."""
    c, h = _circle(), 1e-5
    r, rp, rm = c(t), c(t + h), c(t - h)
    np.testing.assert_allclose((rp.pose[:3] - rm.pose[:3]) / (2 * h), r.twist[:3], atol=1e-9)
    np.testing.assert_allclose((rp.twist - rm.twist) / (2 * h), r.accel, atol=1e-9)
    Rp = pin.Quaternion(rp.pose[6], *rp.pose[3:6]).toRotationMatrix()
    Rm = pin.Quaternion(rm.pose[6], *rm.pose[3:6]).toRotationMatrix()
    np.testing.assert_allclose(pin.log3(Rp @ Rm.T) / (2 * h), r.twist[3:], atol=1e-9)


def test_excitation_starts_at_rest_and_is_off_without_amplitude() -> None:
    r0 = _circle()(0.0)
    np.testing.assert_array_equal(r0.twist, 0.0)
    np.testing.assert_array_equal(r0.accel, 0.0)
    plain, zero = _circle(None), _circle(Excitation())
    for t in (0.3, 5.0, 17.0):
        a, b = plain(t), zero(t)
        np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.twist, a.twist, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [{"radius_amplitude": -0.1}, {"orientation_amplitude": (0.1, 0.1)}, {"ramp": np.nan}],
)
def test_bad_excitation_is_refused(kwargs) -> None:
    with pytest.raises(ConfigError, match="excitation"):
        Excitation(**kwargs)


def test_parameter_scales_and_weighted_error(paper_chaser) -> None:
    """Scales per body: m, m ρ for m c, m ρ² for the inertias (ρ the radius of gyration):
    the truth has error 0; an estimate off by one scale in every entry has error 1."""
    from ffadapt.dynamics import Regressor

    a = Regressor(paper_chaser).parameters_from_urdf()
    s = parameter_scales(a)
    assert s[0] == pytest.approx(134.4) and s[10] == pytest.approx(140.0)
    rho_t = np.sqrt((18.0 + 20.0 + 22.0) / (2 * 140.0))  # [m]
    assert s[11] == pytest.approx(140.0 * rho_t) and s[19] == pytest.approx(140.0 * rho_t**2)
    assert weighted_parameter_error(a, a) == 0.0
    assert weighted_parameter_error(a + s, a) == pytest.approx(1.0)
    np.testing.assert_allclose(scaled_parameter_errors(a - 0.5 * s, a), -0.5)


def test_excitation_measure_sees_which_directions_are_excited() -> None:
    """Synthetic regressors: a constant one excites only the directions in its row space
    (measure 0 for two parameters); independent random ones excite all (measure near 1 for
    many rows); scaling a parameter's column and its scale inversely leaves it unchanged."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 10.0, 0.01)
    constant = np.tile(rng.normal(size=(1, 1, 2)), (t.size, 1, 1))
    assert np.nanmax(excitation_measure(t, constant, np.ones(2), window=2.0)) < 1e-12
    rich = rng.normal(size=(t.size, 6, 2))
    m = excitation_measure(t, rich, np.ones(2), window=2.0)
    assert np.all(np.isnan(m[t < 2.0 - 1e-9])) and np.nanmin(m) > 0.8
    scaled = rich * np.array([10.0, 1.0])
    m2 = excitation_measure(t, scaled, np.array([0.1, 1.0]), window=2.0)
    np.testing.assert_allclose(m2, m, rtol=1e-12, equal_nan=True)


def test_paper_excited_excites_more_than_the_plain_circle() -> None:
    """The excitation of ``paper-excited`` raises the windowed Gram measure of the
    regressor along the run: over 6 s from the same start, its largest value is ten times
    the plain circle's (measured 29 times: 9.7e-5 against 3.4e-6)."""
    from ffadapt.scenarios import get_scenario, simulate

    measures = {
        name: np.nanmax(simulate(get_scenario(name), duration=6.0).run.excitation)
        for name in ("practical", "paper-excited")
    }
    assert measures["paper-excited"] > 10 * measures["practical"], measures
