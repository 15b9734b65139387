"""The low-pass filter of the regression rows: one Butterworth design, three ways to apply it.

The momentum rows (``W0``, ``A``; :mod:`ffadapt.dynamics.momentum`) are evaluated on the raw
measured ``(q, v)`` and then *both* filtered with the same linear low-pass filter: a linear
filter applied to every entry of a linear relation keeps it (``W0 + A a = h`` with ``a``
and ``h`` constant gives ``W0_f + A_f a = h`` once the filter has settled, exactly), while it
removes the measurement noise above the cut-off. Filtering ``v`` alone and evaluating the
rows on raw ``q`` would not keep the relation (the rows are not linear in ``(q, v)``).

All three forms come from ``scipy.signal.butter`` (no hand-written filter):

* :func:`zero_phase` — ``sosfiltfilt`` over a whole run (offline; squared magnitude, zero
  phase);
* :class:`CausalFilter` — ``sosfilt`` one sample at a time with its ``zi`` state kept by the
  caller (online, in a controller's state vector);
* :func:`continuous_state_space` — the analog prototype ``(A, B, C, D)``, for a filter whose
  state a continuous-time controller integrates with the plant (inside RK4).

Cut-off: the circle's content is below 0.3 Hz (one revolution in 30 s, the excitation
of ``paper-excited`` up to 0.23 Hz), so 1 Hz keeps the signal and removes the noise of a
1 kHz sensor by its bandwidth ratio; the tests and the report measure 0.5-2 Hz.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ConfigError

#: default cut-off [Hz] and order of the row filter
DEFAULT_CUTOFF = 1.0
DEFAULT_ORDER = 2


def check_filter(cutoff: float, sample_rate: float | None, order: int) -> None:
    """Refuse a cut-off that is not positive and below Nyquist, or an order below 1.

    Raises:
        ConfigError: naming the bad setting.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ConfigError(f"order: {order!r} must be a whole number >= 1")
    if isinstance(cutoff, (bool, np.bool_)) or not isinstance(cutoff, (int, float, np.number)):
        raise ConfigError(f"cutoff: {cutoff!r} Hz must be a positive number")
    cutoff = float(cutoff)
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise ConfigError(f"cutoff: {cutoff!r} Hz must be a positive number")
    if sample_rate is not None:
        if not (math.isfinite(sample_rate) and sample_rate > 0):
            raise ConfigError(f"sample_rate: {sample_rate!r} Hz must be a positive number")
        if cutoff >= 0.5 * sample_rate:
            raise ConfigError(
                f"cutoff: {cutoff} Hz is not below the Nyquist frequency {0.5 * sample_rate} Hz"
            )


def butterworth_sos(cutoff: float, sample_rate: float, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Digital Butterworth low-pass in second-order sections (``butter(..., output="sos")``).

    Args:
        cutoff: -3 dB frequency [Hz].
        sample_rate: [Hz].
        order: filter order.

    Returns:
        (ceil(order / 2), 6) second-order sections.
    """
    from scipy import signal  # imported where a filter is designed (1 s)

    check_filter(cutoff, sample_rate, order)
    return signal.butter(order, cutoff, btype="low", output="sos", fs=sample_rate)


def zero_phase(
    x: np.ndarray, cutoff: float, sample_rate: float, order: int = DEFAULT_ORDER, axis: int = 0
) -> np.ndarray:
    """``x`` filtered forwards and backwards (``sosfiltfilt``) along ``axis`` (time).

    The magnitude response is the Butterworth's squared (-6 dB at ``cutoff``), the phase zero.
    The ends are extended by reflection (``padtype="even"``), not by ``sosfiltfilt``'s
    default odd extension ``2 x[0] - x[k]``, which turns the noise of the first sample into
    a step: on a ``paper-noisy`` run (x1) it left a 0.65 kg m/s transient in the first
    second of the filtered momentum residual, against 0.013 kg m/s (1 sigma) elsewhere.
    """
    from scipy import signal  # imported where a filter is designed (1 s)

    sos = butterworth_sos(cutoff, sample_rate, order)
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float), axis=axis, padtype="even")


def sos_step(sos: np.ndarray, zi: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``sosfilt`` (transposed direct form II), for ``channels`` signals at once.

    The same arithmetic as ``scipy.signal.sosfilt(sos, x[None], axis=0, zi=zi)`` — the tests
    hold the two equal to round-off — without its per-call validation, which costs ~0.2 ms a
    call: a controller calls it once per control sample.

    Args:
        sos: (sections, 6) second-order sections ``[b0, b1, b2, 1, a1, a2]``.
        zi: (sections, 2, channels) the filter's memory (not modified).
        x: (channels,) this sample's input.

    Returns:
        ``y`` (channels,) and the new memory (sections, 2, channels).
    """
    zf = np.empty_like(zi)
    y = np.asarray(x, dtype=float)
    for s in range(sos.shape[0]):
        b0, b1, b2, _, a1, a2 = sos[s]
        out = b0 * y + zi[s, 0]
        zf[s, 0] = b1 * y - a1 * out + zi[s, 1]
        zf[s, 1] = b2 * y - a2 * out
        y = out
    return y, zf


def noise_bandwidth(cutoff: float, order: int = DEFAULT_ORDER) -> float:
    """Equivalent noise bandwidth [Hz] of the analog Butterworth: ``f_c (pi / 2n) / sin(pi / 2n)``.

    White noise of two-sided density ``sigma^2 / f_s`` (variance ``sigma^2`` per sample at
    ``f_s``) comes out of the filter with variance ``sigma^2 * 2 B / f_s``.
    """
    check_filter(cutoff, None, order)
    x = math.pi / (2 * order)
    return cutoff * x / math.sin(x)


class CausalFilter:
    """The digital Butterworth applied causally to ``channels`` signals, one sample at a time.

    The filter's memory ``zi`` (``(sections, 2, channels)``, flattened by :meth:`flat_state`)
    is the caller's, so that it can live in a controller's state vector.

    Args:
        channels: number of signals filtered in parallel.
        cutoff, sample_rate, order: as :func:`butterworth_sos`.
    """

    def __init__(
        self, channels: int, cutoff: float, sample_rate: float, order: int = DEFAULT_ORDER
    ) -> None:
        """Design the sections and the steady-state response of a unit step."""
        from scipy import signal  # imported where a filter is designed (1 s)

        if (
            isinstance(channels, bool)
            or not isinstance(channels, (int, np.integer))
            or channels < 1
        ):
            raise ConfigError(f"channels: {channels!r} must be a whole number >= 1")
        self.channels = int(channels)
        self.cutoff = float(cutoff)
        self.sample_rate = float(sample_rate)
        self.order = int(order)
        self.sos = butterworth_sos(cutoff, sample_rate, order)
        self.sections = self.sos.shape[0]
        self._zi_step = signal.sosfilt_zi(self.sos)  # (sections, 2): the state at rest under 1
        self.state_size = 2 * self.sections * self.channels

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """The flat state of a filter at rest under the constant input ``x0`` (channels,)."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape != (self.channels,):
            raise ConfigError(f"x0: shape {x0.shape} but expected ({self.channels},)")
        return (self._zi_step[:, :, None] * x0[None, None, :]).ravel()

    def step(self, x: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample: the filtered output (channels,) and the next flat state."""
        x = np.asarray(x, dtype=float).ravel()
        zi = np.asarray(state, dtype=float).reshape(self.sections, 2, self.channels)
        y, zf = sos_step(self.sos, zi, x)
        return y, zf.ravel()


def continuous_state_space(
    cutoff: float, order: int = DEFAULT_ORDER
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The analog Butterworth low-pass as ``(A, B, C, D)`` (``butter(..., analog=True)``).

    ``z' = A z + B u``, ``y = C z + D u`` for one scalar channel (``A`` (order, order));
    unit DC gain (``-C A^-1 B + D = 1``), ``D = 0``.
    """
    from scipy import signal  # imported where a filter is designed (1 s)

    check_filter(cutoff, None, order)
    z, p, k = signal.butter(order, 2.0 * math.pi * cutoff, btype="low", analog=True, output="zpk")
    A, B, C, D = signal.zpk2ss(z, p, k)
    return np.asarray(A), np.asarray(B), np.asarray(C), np.asarray(D)


class DifferentiatingFilter:
    """The Butterworth low-pass and its derivative, applied causally to ``channels`` signals.

    For a signal ``x`` it gives ``x_f = H x`` and ``xdot_f = s H x`` (``H`` the analog
    Butterworth of ``butter(order, 2 pi cutoff, analog=True)``, both discretised by the
    bilinear transform, ``scipy.signal.bilinear``): the filtered signal and its time derivative
    carry the same lag, so that a regression that pairs them (an acceleration with the
    velocity it comes from, a torque filtered alike) stays consistent. The derivative of a
    noisy signal is band-limited by the filter (gain ``~ 2 pi f`` below the cut-off, falling
    above it).

    Args:
        channels: number of signals filtered in parallel.
        cutoff, sample_rate, order: as :func:`butterworth_sos`.
    """

    def __init__(
        self, channels: int, cutoff: float, sample_rate: float, order: int = DEFAULT_ORDER
    ) -> None:
        """Design the two filters (one denominator, numerators ``b`` and ``s b``)."""
        from scipy import signal  # imported where a filter is designed (1 s)

        check_filter(cutoff, sample_rate, order)
        if (
            isinstance(channels, bool)
            or not isinstance(channels, (int, np.integer))
            or channels < 1
        ):
            raise ConfigError(f"channels: {channels!r} must be a whole number >= 1")
        self.channels = int(channels)
        b, a = signal.butter(order, 2.0 * math.pi * cutoff, btype="low", analog=True)
        self.sos = signal.tf2sos(*signal.bilinear(b, a, fs=sample_rate))
        self.sos_derivative = signal.tf2sos(
            *signal.bilinear(np.polymul(b, [1.0, 0.0]), a, fs=sample_rate)
        )
        self.sections = self.sos.shape[0]
        self._zi_step = signal.sosfilt_zi(self.sos)
        #: size of the flat state (both filters' memories)
        self.state_size = 2 * 2 * self.sections * self.channels

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """The flat state at rest under the constant ``x0`` (channels,): ``x_f = x0``, no rate."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape != (self.channels,):
            raise ConfigError(f"x0: shape {x0.shape} but expected ({self.channels},)")
        low = (self._zi_step[:, :, None] * x0[None, None, :]).ravel()
        return np.concatenate([low, np.zeros_like(low)])

    def step(self, x: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sample: ``x_f`` (channels,), ``xdot_f`` (channels,) and the next flat state."""
        x = np.asarray(x, dtype=float).ravel()
        half = self.state_size // 2
        shape = (self.sections, 2, self.channels)
        y, z1 = sos_step(self.sos, state[:half].reshape(shape), x)
        dy, z2 = sos_step(self.sos_derivative, state[half:].reshape(shape), x)
        return y, dy, np.concatenate([z1.ravel(), z2.ravel()])
