"""Command-quality figures on series with a known answer."""

import math

import numpy as np
import pytest
from precland_bringup.quality import rms_above_hz, total_variation_per_s


def test_rms_above_the_cutoff_keeps_only_the_fast_part():
    t = np.arange(0.0, 4.0, 1.0 / 400.0)
    slow, fast = 3.0 * np.sin(2 * math.pi * 1.0 * t), 0.5 * np.sin(2 * math.pi * 40.0 * t)
    assert rms_above_hz(26.0 + slow + fast, 400.0) == pytest.approx(0.5 / math.sqrt(2), rel=1e-3)
    assert rms_above_hz(26.0 + slow, 400.0) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(rms_above_hz([1.0, 2.0], 400.0))


def test_total_variation_is_per_second():
    assert total_variation_per_s([0.0, 1.0, 0.0, 1.0, 0.0], 4.0) == pytest.approx(4.0)
