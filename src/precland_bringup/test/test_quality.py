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


def test_command_effort_on_a_known_setpoint_step_and_tilt():
    from precland_bringup.quality import EFFORT_KEYS, command_effort, tilt_from_quat

    sp = np.zeros((100, 2))
    sp[50:, 1] = math.radians(10.0)  # one 10 deg pitch step at 100 Hz
    u = np.tile([26.0, 0.0, 0.0, 0.0], (400, 1))
    q = np.array([[math.sin(math.radians(15.0) / 2), 0.0, 0.0, math.cos(math.radians(15.0) / 2)]] * 400)
    e = command_effort(u, 400.0, sp, 100.0, tilt_from_quat(q))
    assert list(e) == list(EFFORT_KEYS)
    assert e["att_sp_max_step_deg"] == pytest.approx(10.0)
    assert e["att_sp_peak_rate_deg_per_s"] == pytest.approx(1000.0)
    assert e["att_sp_tv_deg_per_s"] == pytest.approx(10.0 / (99 / 100.0))
    assert e["u1_hf_rms_n"] == pytest.approx(0.0, abs=1e-9) and e["u1_tv_n_per_s"] == 0.0
    assert e["peak_tilt_deg"] == pytest.approx(15.0)
    assert math.isnan(command_effort(u, 400.0, sp[:1], 100.0, tilt_from_quat(q))["att_sp_max_step_deg"])
