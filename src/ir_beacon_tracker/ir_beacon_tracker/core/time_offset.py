"""Online estimate of the camera time offset t_d = image stamp - exposure instant (no ROS).

A Pixy sends no exposure time, so a companion computer stamps its frames on
arrival: 20-60 ms late, +-10 ms of I2C polling jitter, slowly drifting.
Pairing an image with the odometry of the wrong instant back-projects its
pixel with the wrong attitude; while the vehicle turns at w, a 40 ms error
moves the point by ~h |w| 0.04 / cos^2(off-nadir) (1.4 m at 10 m range, 3 m
up and 1 rad/s), and the filter gates the beacon out.

The estimator is the consistency search of visual-inertial calibration
(the offset that makes camera and inertial data agree, as Kalibr and
VINS-Mono estimate t_d), done by brute force on a grid over [min, max]
because the track is not yet trustworthy when it matters (an EKF with t_d
in the state, tried first, learnt a wrong offset from its own start-up
transient). Each detection is back-projected at once for every candidate
offset, with the odometry at stamp - t_d (vectorised), and the vehicle
displacement since the segment's start (the integral of its velocity) is
added: one world point of the beacon per candidate. Detections
close in time form segments (at most ``segment_s`` long, no gap over
``max_gap_s``); a full segment is fitted per candidate with a quadratic in
time (a rover is smooth over 0.4 s), and its weighted residual
J(t_d) = sum |r_i|^2 / sigma_i^2 is added to a running cost. At the true
offset the points lie on the curve; at a wrong one the attitude mismatch
scatters them with the body rates, so J acts as -2 log likelihood. Segments
fitted worse than their sigmas say count less (divided by the reduced
chi-square). The running cost plus the prior's (t_d - t_0)^2 / sigma_0^2 gives
the estimate (parabola-refined minimum) and its variance (2 / curvature);
the random walk fades old segments (the information I becomes
I / (1 + I q^2 dt)). Segments without rotation add a flat J: no information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.camera import CameraMount

from ir_beacon_tracker.core.history import OdomHistory

_GRID_STEP_S = 0.002  # candidate spacing; the parabola refines between candidates
_MIN_DOWN_COMPONENT = 0.05  # as core/geometry.py: a ray must point below the horizon


@dataclass(frozen=True)
class TimeOffsetParams:
    initial_s: float = 0.0
    sigma_s: float = 0.03  # prior sigma
    min_s: float = -0.05
    max_s: float = 0.15
    random_walk_s_per_sqrt_s: float = 0.0005
    segment_s: float = 0.4  # longest segment fitted with one quadratic
    max_gap_s: float = 0.1  # a longer gap between detections ends a segment
    min_detections: int = 8  # a segment with fewer is dropped


def _rotations(q_xyzw: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of (n, 4) unit quaternions [x, y, z, w]."""
    x, y, z, w = q_xyzw.T
    return np.stack((
        np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), -1),
        np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), -1),
        np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), -1)), -2)


def _interpolate(odom: OdomHistory, t_s: np.ndarray, t_ref_s: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Vehicle displacement (n, 3) from t_ref to each time t_s and attitude (n, 4) there; None if
    any time (or t_ref) is outside the history.

    The displacement is the integral of the odometry velocity (trapezoid, exact for velocity
    linear between samples), not a difference of positions: an estimate's position carries
    sample-to-sample noise (2 cm at 400 Hz here), and candidates 2 ms apart would each pick
    other samples of it: a jagged cost with false minima. The velocity is smooth, and the
    constant p(t_ref) is absorbed by each segment's fit."""
    lo, hi = min(float(t_s.min()), t_ref_s), max(float(t_s.max()), t_ref_s)
    samples = odom.samples_between(lo, hi)
    if len(samples) < 2:
        return None
    t = np.array([s.t_s for s in samples])
    if lo < t[0] or hi > t[-1]:
        return None
    v = np.array([s.v_W_mps for s in samples])
    q = np.array([s.q_WB_xyzw for s in samples])
    cum = np.concatenate((np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], axis=0)))

    def integral(tq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(t, tq), 1, len(t) - 1)
        dt = (tq - t[i - 1])[:, None]
        f = dt / (t[i] - t[i - 1])[:, None]
        v_t = (1.0 - f) * v[i - 1] + f * v[i]
        return cum[i - 1] + 0.5 * (v[i - 1] + v_t) * dt, i, f

    d, i, f = integral(t_s)
    d_ref, _, _ = integral(np.array([t_ref_s]))
    qa, qb = q[i - 1], q[i]
    qb = np.where(np.sum(qa * qb, axis=1, keepdims=True) < 0.0, -qb, qb)
    q_t = (1.0 - f) * qa + f * qb
    return d - d_ref, q_t / np.linalg.norm(q_t, axis=1, keepdims=True)


@dataclass(frozen=True)
class Detection:
    t_stamp_s: float
    n_C: np.ndarray  # undistorted normalised image coordinates (x, y)
    height_m: float  # vehicle above the beacon plane
    sigma_m: float  # horizontal 1-sigma of the back-projected point (pixel + attitude noise)


def world_points(det: Detection, odom: OdomHistory, mount: CameraMount,
                 offsets_s: np.ndarray, t_ref_s: float) -> np.ndarray | None:
    """(m, 2) horizontal world position of the beacon seen in det, paired with the odometry at
    stamp - offset for each candidate offset (NaN where the ray misses the plane), up to the
    vehicle position at t_ref (common to a segment); None when the odometry does not cover
    every candidate instant."""
    pose = _interpolate(odom, det.t_stamp_s - offsets_s, t_ref_s)
    if pose is None:
        return None
    p_V, q = pose
    R_WB = _rotations(q)
    r_W = R_WB @ (mount.R_BC @ np.array([det.n_C[0], det.n_C[1], 1.0]))
    r_W /= np.linalg.norm(r_W, axis=1, keepdims=True)
    c_W = R_WB @ mount.p_BC_B
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (-det.height_m - c_W[:, 2]) / r_W[:, 2]
    ok = (r_W[:, 2] < -_MIN_DOWN_COMPONENT) & (s > 0.0)
    p = p_V[:, :2] + c_W[:, :2] + s[:, None] * r_W[:, :2]
    return np.where(ok[:, None], p, np.nan)


def segment_cost(t_s: np.ndarray, points: np.ndarray, sigma_m: np.ndarray) -> tuple[np.ndarray, float]:
    """(J per candidate, reduced chi-square at the best) of one segment: points (n, m, 2) fitted
    by a quadratic in time, weighted by 1 / sigma^2; J = inf where a point is missing."""
    n = len(t_s)
    tau = t_s - t_s.mean()
    sw = 1.0 / sigma_m
    A = np.column_stack((np.ones(n), tau, tau * tau)) * sw[:, None]
    Q, _ = np.linalg.qr(A)  # weighted least squares: residual = y - Q Q^T y
    y = np.nan_to_num(points) * sw[:, None, None]
    resid = y - np.einsum("ij,jmk->imk", Q, np.einsum("ji,jmk->imk", Q, y))
    J = np.sum(resid * resid, axis=(0, 2))
    J = np.where(np.isnan(points).any(axis=(0, 2)), np.inf, J)
    return J, float(np.min(J)) / (2 * (n - 3))


class TimeOffsetEstimator:
    """Scalar estimate of t_d from segments of detections (module docstring)."""

    def __init__(self, params: TimeOffsetParams, enabled: bool = True):
        self.enabled = enabled
        self._set(params)
        self.value_s = params.initial_s
        self.var_s2 = params.sigma_s ** 2 if enabled else 0.0
        self.segments_used = 0

    def _set(self, params: TimeOffsetParams) -> None:
        self.params = params
        self.offsets_s = np.arange(params.min_s, params.max_s + 0.5 * _GRID_STEP_S, _GRID_STEP_S)
        self._cost = np.zeros(len(self.offsets_s))  # running -2 log likelihood over the grid
        self._t_cost_s = -math.inf
        self._waiting: list[Detection] = []  # for the odometry of their latest candidate instant
        self._segment: list[tuple[float, np.ndarray, float]] = []  # (stamp, (m, 2) points, sigma)
        self._t_ref_s = math.nan  # the segment's reference instant (world_points)

    @property
    def sigma_s(self) -> float:
        return math.sqrt(self.var_s2)

    def reconfigure(self, params: TimeOffsetParams, enabled: bool) -> None:
        """New parameters: the evidence is dropped when the grid changes, the estimate kept (moved
        into the bounds; switching the estimation off pins it to the initial value)."""
        if params != self.params:
            self._set(params)
        self.enabled = enabled
        if not enabled:
            self.value_s, self.var_s2 = params.initial_s, 0.0
        else:
            self.value_s = min(max(self.value_s, params.min_s), params.max_s)
            self.var_s2 = params.sigma_s ** 2 if self.var_s2 <= 0.0 else min(self.var_s2, params.sigma_s ** 2)

    def add(self, det: Detection | None, odom: OdomHistory, mount: CameraMount,
            t_frame_s: float | None = None) -> bool:
        """Take one detection, or None for a frame stamped t_frame_s without one; True if the
        estimate changed (a segment was completed).

        A frame without a detection more than ``max_gap_s`` after the segment's last one
        completes the segment now: the beacon leaving the view is when the offset matters
        most (the next detection, which would close it otherwise, may come seconds later)."""
        if not self.enabled:
            return False
        if det is not None:
            self._waiting.append(det)
        changed = self._take_waiting(odom, mount)
        if det is None and not self._waiting and self._segment and t_frame_s is not None \
                and t_frame_s - self._segment[-1][0] > self.params.max_gap_s:
            changed = self._close_segment() or changed
        return changed

    def _take_waiting(self, odom: OdomHistory, mount: CameraMount) -> bool:
        changed = False
        while self._waiting:
            t_stamp = self._waiting[0].t_stamp_s
            # The segment's reference instant: the latest candidate instant of its first detection.
            t_ref = t_stamp - self.params.min_s if self._starts_segment(t_stamp) else self._t_ref_s
            points = world_points(self._waiting[0], odom, mount, self.offsets_s, t_ref)
            if points is None:
                if odom.latest_t_s is not None and \
                        self._waiting[0].t_stamp_s - self.params.min_s > odom.latest_t_s:
                    break  # its odometry is still to come
                self._waiting.pop(0)  # fell out of the history: dropped
                continue
            d = self._waiting.pop(0)
            changed = self._extend(d.t_stamp_s, points, d.sigma_m, t_ref) or changed
        return changed

    def _starts_segment(self, t_s: float) -> bool:
        seg, p = self._segment, self.params
        return not seg or t_s - seg[-1][0] > p.max_gap_s or t_s - seg[0][0] > p.segment_s

    def _extend(self, t_s: float, points: np.ndarray, sigma_m: float, t_ref_s: float) -> bool:
        changed = False
        if self._starts_segment(t_s):
            changed = self._close_segment()
            self._t_ref_s = t_ref_s
        self._segment.append((t_s, points, sigma_m))
        return changed

    def _close_segment(self) -> bool:
        seg, self._segment = self._segment, []
        if len(seg) < self.params.min_detections:
            return False
        t = np.array([s[0] for s in seg])
        J, chi2 = segment_cost(t, np.stack([s[1] for s in seg]), np.array([s[2] for s in seg]))
        if not np.isfinite(J).any():
            return False
        self._fade(t[-1])
        self._cost += np.where(np.isfinite(J), J, np.max(J[np.isfinite(J)])) / max(1.0, chi2)
        self.segments_used += 1
        self._solve()
        return True

    def _fade(self, t_s: float) -> None:
        """The random walk: information I -> I / (1 + I q^2 dt), applied to the running cost."""
        q = self.params.random_walk_s_per_sqrt_s
        if math.isfinite(self._t_cost_s) and q > 0.0 and self.var_s2 > 0.0:
            info = 1.0 / self.var_s2
            self._cost *= 1.0 / (1.0 + info * q * q * (t_s - self._t_cost_s))
        self._t_cost_s = t_s

    def _solve(self) -> None:
        p = self.params
        total = self._cost - self._cost.min() + ((self.offsets_s - p.initial_s) / p.sigma_s) ** 2
        k = int(np.argmin(total))
        if 0 < k < len(total) - 1:
            curv = (total[k - 1] - 2.0 * total[k] + total[k + 1]) / _GRID_STEP_S ** 2
            shift = 0.5 * (total[k - 1] - total[k + 1]) / (total[k - 1] - 2.0 * total[k] + total[k + 1])
            value = float(self.offsets_s[k]) + shift * _GRID_STEP_S
        else:  # on a bound: the one-sided difference
            j = 1 if k == 0 else k - 1
            curv = 2.0 * abs(total[j] - total[k]) / _GRID_STEP_S ** 2
            value = float(self.offsets_s[k])
        if curv > 0.0:
            self.value_s = min(max(value, p.min_s), p.max_s)
            self.var_s2 = min(2.0 / curv, p.sigma_s ** 2)
