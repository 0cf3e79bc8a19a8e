"""Command quality of a landing: would these commands shake a real airframe? (no ROS)

Issue 13/14: a precision figure is worth nothing beside commands a real
airframe would not tolerate. Two figures per command channel over a window
of uniformly sampled values:

* ``rms_above_hz``: RMS of the content above ``cutoff_hz`` (5 Hz: above what
  a 2.7 kg quadrotor's attitude needs to follow a landing path; chattering
  lives there), from the FFT of the de-meaned series;
* ``total_variation_per_s``: sum |u[k+1] - u[k]| / duration.
"""

from __future__ import annotations

import numpy as np


def rms_above_hz(values: np.ndarray, rate_hz: float, cutoff_hz: float = 5.0) -> float:
    """RMS of the part of a uniformly sampled series above cutoff_hz (nan if too short)."""
    x = np.asarray(values, dtype=float)
    if len(x) < 4:
        return float("nan")
    spectrum = np.fft.rfft(x - x.mean())
    freqs = np.fft.rfftfreq(len(x), 1.0 / rate_hz)
    spectrum[freqs <= cutoff_hz] = 0.0
    return float(np.sqrt(np.mean(np.fft.irfft(spectrum, len(x)) ** 2)))


def total_variation_per_s(values: np.ndarray, rate_hz: float) -> float:
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return float("nan")
    return float(np.abs(np.diff(x)).sum() / ((len(x) - 1) / rate_hz))
