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

import math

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


EFFORT_KEYS = (  # the command-quality columns of a landing record and a campaign row, in table order
    "u1_hf_rms_n", "u1_tv_n_per_s", "torque_hf_rms_nm", "att_sp_hf_rms_deg", "att_sp_tv_deg_per_s",
    "att_sp_peak_rate_deg_per_s", "att_sp_max_step_deg", "peak_tilt_deg")


def command_effort(u: np.ndarray, control_hz: float, attitude_sp_rad: np.ndarray, setpoint_hz: float,
                   tilt_rad: np.ndarray, cutoff_hz: float = 5.0) -> dict:
    """The command-quality figures of one landing (issue 14), each over the same window.

    u: (N, 4) [u1 thrust N, torques about body x, y, z N m], sampled at ``control_hz``;
    attitude_sp_rad: (M, 2) [roll, pitch] setpoints, sampled at ``setpoint_hz`` (the planner's
    rate: one sample per planner step, so a "step" is the change over one 1/setpoint_hz);
    tilt_rad: the vehicle's tilt from vertical at the control rate (truth, for the peak).

    u1_hf_rms_n, torque_hf_rms_nm: RMS above ``cutoff_hz`` (torque: the root-sum-square of the
    three axes); u1_tv_n_per_s: total variation per second; att_sp_hf_rms_deg: RMS above the
    cutoff of the tilt setpoint (root-sum-square of roll and pitch); att_sp_tv_deg_per_s: total
    variation of the (roll, pitch) setpoint vector per second; att_sp_peak_rate_deg_per_s: the
    largest |d(roll, pitch)| / dt of one planner step; att_sp_max_step_deg: the largest change of
    roll or pitch in one planner step; peak_tilt_deg. nan where a window is too short.
    """
    u = np.asarray(u, dtype=float).reshape(-1, 4)
    sp = np.asarray(attitude_sp_rad, dtype=float).reshape(-1, 2)
    tilt = np.asarray(tilt_rad, dtype=float)
    deg = math.degrees(1.0)
    out = {"u1_hf_rms_n": rms_above_hz(u[:, 0], control_hz, cutoff_hz),
           "u1_tv_n_per_s": total_variation_per_s(u[:, 0], control_hz),
           "torque_hf_rms_nm": _root_sum_square(rms_above_hz(u[:, i], control_hz, cutoff_hz)
                                                for i in (1, 2, 3)),
           "att_sp_hf_rms_deg": deg * _root_sum_square(rms_above_hz(sp[:, i], setpoint_hz, cutoff_hz)
                                                       for i in (0, 1)),
           "peak_tilt_deg": float(deg * tilt.max()) if len(tilt) else float("nan")}
    if len(sp) >= 2:
        d = np.diff(sp, axis=0)
        norm = np.hypot(d[:, 0], d[:, 1])
        out["att_sp_tv_deg_per_s"] = float(deg * norm.sum() * setpoint_hz / len(d))
        out["att_sp_peak_rate_deg_per_s"] = float(deg * norm.max() * setpoint_hz)
        out["att_sp_max_step_deg"] = float(deg * np.abs(d).max())
    else:
        out.update(att_sp_tv_deg_per_s=float("nan"), att_sp_peak_rate_deg_per_s=float("nan"),
                   att_sp_max_step_deg=float("nan"))
    return {k: out[k] for k in EFFORT_KEYS}


def tilt_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """Angle between body z and world z (rad) of (N, 4) or (4,) quaternions [x, y, z, w]."""
    q = np.asarray(q_xyzw, dtype=float)
    cos_tilt = 1.0 - 2.0 * (q[..., 0] ** 2 + q[..., 1] ** 2)
    return np.arccos(np.clip(cos_tilt, -1.0, 1.0))


def _root_sum_square(values) -> float:
    return float(math.sqrt(sum(v * v for v in values)))
