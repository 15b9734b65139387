"""The row filter: causal steps equal sosfilt, unit DC gain of the analog form, bad settings."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ffadapt.control.filters import (
    CausalFilter,
    butterworth_sos,
    continuous_state_space,
    zero_phase,
)
from ffadapt.exceptions import ConfigError


def test_causal_steps_equal_sosfilt_on_the_whole_sequence(rng):
    x = rng.normal(size=(500, 7))
    f = CausalFilter(7, 1.0, 1000.0)
    state = f.initial_state(np.zeros(7))
    out = np.empty_like(x)
    for k in range(len(x)):
        out[k], state = f.step(x[k], state)
    ref = signal.sosfilt(butterworth_sos(1.0, 1000.0), x, axis=0)
    assert np.allclose(out, ref, atol=1e-14)  # the same recursion, sample by sample


def test_filter_at_rest_stays_at_its_input():
    f = CausalFilter(3, 2.0, 1000.0)
    x0 = np.array([1.0, -2.0, 3.0])
    state = f.initial_state(x0)
    y, _ = f.step(x0, state)
    assert np.allclose(y, x0, atol=1e-12)  # sosfilt_zi's steady state


def test_zero_phase_keeps_a_slow_signal(rng):
    t = np.arange(0, 30, 1e-3)
    slow = np.sin(2 * np.pi * 0.1 * t)
    out = zero_phase(slow + 1e-3 * rng.normal(size=t.size), 1.0, 1000.0)
    # 0.1 Hz through a 1 Hz filter twice: |H|^2 = 1 / (1 + (0.1)^4) -> 1e-4 attenuation
    assert np.abs(out - slow)[1000:-1000].max() < 5e-4


def test_continuous_prototype_has_unit_dc_gain():
    A, B, C, D = continuous_state_space(1.0, 2)
    assert np.allclose(-C @ np.linalg.solve(A, B) + D, 1.0, atol=1e-12)
    assert np.all(np.linalg.eigvals(A).real < 0)


@pytest.mark.parametrize(
    ("cutoff", "rate", "order"), [(0.0, 1000.0, 2), (600.0, 1000.0, 2), (1.0, 1000.0, 0)]
)
def test_bad_settings_are_refused(cutoff, rate, order):
    with pytest.raises(ConfigError):
        butterworth_sos(cutoff, rate, order)


def test_one_sample_step_is_scipy_sosfilt(rng):
    """sos_step, the per-sample form of sosfilt the controllers use, gives scipy's numbers."""
    from ffadapt.control.filters import butterworth_sos, sos_step

    sos = butterworth_sos(3.0, 1000.0, order=4)
    x = rng.normal(size=(500, 5))
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    expected, z_expected = signal.sosfilt(sos, x, axis=0, zi=zi)
    z = zi
    for k in range(x.shape[0]):
        y, z = sos_step(sos, z, x[k])
        # the same operations in the same order: equal to round-off of 1e-15
        np.testing.assert_allclose(y, expected[k], rtol=0, atol=1e-14)
    np.testing.assert_allclose(z, z_expected, rtol=0, atol=1e-14)
