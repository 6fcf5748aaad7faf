"""
The paper's post-processing of its experimental series: a zero-phase low-pass filter.

Sec. 6 says only that "the experimental results are data filtered by low pass filter". The
filter modelled here is what offline post-processing of a logged series usually is: a
2nd-order Butterworth low-pass (the bilinear transform of the analogue prototype, its cut-off
prewarped), run forward and then backward over the whole series (zero phase, so that the
filtered errors and speeds are not delayed against the time axis), with an odd extension of
PADDING samples at either end and the filter's steady state for the end sample as its initial
state. This is SciPy's ``sosfiltfilt(butter(2, cutoff, fs=..., output='sos'), x)`` with its
default padding (test/test_lowpass.py holds the two equal to 1e-12); it is written out here
so that the nodes' own install, which has no SciPy, reports the same figures. Run twice, the
magnitude response is the square of the Butterworth's: -6 dB at the cut-off, -24 dB an
octave above it.

The cut-off, CUTOFF [Hz], is the analysis's, never the controller's. The paper's filtered
figures still show its errors "go to zero from about 4 seconds" (Sec. 6), so its filter
cannot have smeared the start's transient by more than a fraction of that; the 75 ms
sampling gives a Nyquist frequency of 6.7 Hz. Between those bounds the paper shows nothing
of its choice; docs/floor.md measures each figure against the cut-off (0.1 Hz to 2 Hz) and
gives the reason for the one chosen.
"""

from __future__ import annotations

import math

import numpy as np

CUTOFF = 0.5  # [Hz] the filter's cut-off (-3 dB of one pass, -6 dB forward and backward)
ORDER = 2  # [1] of the Butterworth: one second-order section
PADDING = 3 * (2 * (ORDER // 2) + 1)  # [samples] the odd extension at either end (SciPy's)


def biquad(cutoff: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the 2nd-order Butterworth low-pass's (b, a) for ``cutoff`` [Hz] at ``period`` [s].

    The bilinear transform of 1 / (s^2 + sqrt(2) s + 1) with the cut-off prewarped,
    K = tan(pi fc T); a[0] = 1. ValueError unless 0 < cutoff < the Nyquist frequency.
    """
    nyquist = 0.5 / period  # [Hz]
    if not 0.0 < cutoff < nyquist:
        raise ValueError(
            f"a cut-off of {cutoff:g} Hz is outside (0, {nyquist:g}) Hz, the sampling's range")
    k = math.tan(math.pi * cutoff * period)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    return (np.array([b0, 2.0 * b0, b0]),
            np.array([1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm]))


def _one_pass(x: np.ndarray, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Return the biquad run over ``x`` (transposed direct form II), started at x[0]'s rest."""
    # the state at rest under a constant input x0, which the filter (DC gain 1) passes as x0
    z1, z2 = (1.0 - b[0]) * x[0], (b[2] - a[2]) * x[0]
    y = np.empty_like(x)
    for i, xi in enumerate(x):
        yi = b[0] * xi + z1
        z1 = b[1] * xi - a[1] * yi + z2
        z2 = b[2] * xi - a[2] * yi
        y[i] = yi
    return y


def lowpass(values, period: float, cutoff: float = CUTOFF) -> np.ndarray:
    """
    Return ``values`` (N,) or (N, k) filtered along the time axis, zero phase.

    ``period`` [s] is the series' sampling period, ``cutoff`` [Hz] the filter's. NaN samples
    (periods without a measurement) are bridged by the straight line between their neighbours
    for the filter and stay NaN in the result. ValueError for a series too short to filter
    (PADDING + 1 finite samples) or a cut-off the sampling cannot hold.
    """
    values = np.asarray(values, dtype=float)
    columns = values.reshape(len(values), -1)
    b, a = biquad(cutoff, period)
    out = np.full_like(columns, np.nan)
    for j in range(columns.shape[1]):
        x = columns[:, j]
        finite = np.isfinite(x)
        if finite.sum() <= PADDING:
            raise ValueError(f'a series of {int(finite.sum())} samples is too short to filter '
                             f'(more than {PADDING} needed)')
        index = np.arange(len(x))
        x = np.interp(index, index[finite], x[finite])
        first, last = x[0], x[-1]
        padded = np.concatenate([2.0 * first - x[PADDING:0:-1], x,
                                 2.0 * last - x[-2:-PADDING - 2:-1]])
        forward = _one_pass(padded, b, a)
        backward = _one_pass(forward[::-1], b, a)[::-1]
        out[:, j] = np.where(finite, backward[PADDING:-PADDING], np.nan)
    return out.reshape(values.shape)
