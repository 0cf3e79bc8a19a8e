"""Short histories of vehicle state, IMU and lidar range, queried at an image's stamp (no ROS).

The image stamp is the exposure time and the image arrives later (camera
latency), so the vehicle attitude, position and velocity at the stamp come
from interpolating the recent /quad/odom samples that bracket it: linear for
position and velocity, normalised linear interpolation (nlerp, within 1e-4 of
slerp between 400 Hz samples) for the attitude. Vehicle states are the shared
:class:`precland_common.core.state.VehicleState` (velocity in ENU axes).

The IMU history integrates the vehicle's acceleration between two instants
(:meth:`ImuHistory.motion`): each sample's specific force is rotated to world
axes with the attitude the IMU message carries (the flight controller's
estimate at the sample's stamp; without one, the odometry's attitude there,
carried forward on its body rates past the newest odometry), gravity added,
and held until the next sample (zero-order hold forward: only samples stamped
before the interval's end count, so the result does not depend on whether
the sample of that very instant has arrived). The message's own attitude
keeps the result independent of how much odometry has arrived.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import quat_multiply, rotation_from_quat, unit_quaternion
from precland_common.core.stamps import IMU_COVER_PERIODS
from precland_common.core.state import VehicleState, vehicle_state_is_valid
from precland_common.core.vehicle import GRAVITY_MPS2

IMU_MAX_SPECIFIC_FORCE_MPS2 = 16.0 * GRAVITY_MPS2  # the usual +-16 g accelerometer range
IMU_ATTITUDE_AHEAD_S = 0.1  # IMU samples this far past the newest odometry: its attitude carried forward


@dataclass(frozen=True)
class ImuSample:
    t_s: float
    f_B_mps2: np.ndarray  # specific force, body FLU (+g up at rest), as sensor_msgs/Imu carries it
    q_WB_xyzw: np.ndarray | None = None  # the attitude the message carries (None: not given)


@dataclass(frozen=True)
class RangeSample:
    t_s: float
    range_m: float


class _TimedBuffer:
    """Samples sorted by time, older than ``span_s`` behind the newest dropped."""

    def __init__(self, span_s: float):
        self.span_s = span_s
        self._t: list[float] = []
        self._items: list = []

    def _insert(self, t_s: float, item) -> None:
        if self._t and t_s <= self._t[-1]:
            i = bisect.bisect_left(self._t, t_s)
            if i < len(self._t) and self._t[i] == t_s:
                self._items[i] = item  # same stamp again: keep the newest message
                return
            self._t.insert(i, t_s)
            self._items.insert(i, item)
        else:
            self._t.append(t_s)
            self._items.append(item)
        cut = bisect.bisect_left(self._t, self._t[-1] - self.span_s)
        if cut:
            del self._t[:cut]
            del self._items[:cut]

    @property
    def latest_t_s(self) -> float | None:
        return self._t[-1] if self._t else None

    @property
    def oldest_t_s(self) -> float | None:
        return self._t[0] if self._t else None

    def samples_between(self, t0_s: float, t1_s: float) -> list:
        """The stored samples that bracket [t0, t1] (one before and one after, where they exist)."""
        i0 = max(bisect.bisect_right(self._t, t0_s) - 1, 0)
        i1 = bisect.bisect_left(self._t, t1_s) + 1
        return self._items[i0:i1]

    def clear(self) -> None:
        self._t.clear()
        self._items.clear()

    def __len__(self) -> int:
        return len(self._t)


class OdomHistory(_TimedBuffer):
    def __init__(self, span_s: float, max_gap_s: float, max_extrapolation_s: float = 0.0):
        super().__init__(span_s)
        self.max_gap_s = max_gap_s
        self.max_extrapolation_s = max_extrapolation_s

    def covers(self, t_s: float) -> bool:
        """True if :meth:`at` can answer for t_s now (or never will: t_s is older than the history)."""
        return bool(self._t) and t_s <= self._t[-1] + self.max_extrapolation_s

    def add(self, sample: VehicleState) -> bool:
        """Store a sample; False (and not stored) if it holds NaN/inf or a non-unit quaternion."""
        if not vehicle_state_is_valid(sample):
            return False
        self._insert(sample.t_s, sample)
        return True

    def at(self, t_s: float) -> VehicleState | None:
        """Interpolated state at t_s, None outside the history or across a gap > max_gap_s.

        Up to ``max_extrapolation_s`` past the newest sample the state is carried forward with
        its velocity and body rates (a lockstep simulator with zero camera latency publishes
        the image before the odometry of the same step)."""
        if self._t and self._t[-1] < t_s <= self._t[-1] + self.max_extrapolation_s:
            last = self._items[-1]
            dt = t_s - last.t_s
            return VehicleState(t_s, last.p_W_m + last.v_W_mps * dt, last.v_W_mps, _rotated(last, dt),
                                 last.w_B_radps)
        if not self._t or t_s < self._t[0] or t_s > self._t[-1]:
            return None
        i = bisect.bisect_left(self._t, t_s)
        if self._t[i] == t_s:
            return self._items[i]
        a, b = self._items[i - 1], self._items[i]
        if b.t_s - a.t_s > self.max_gap_s:
            return None
        f = (t_s - a.t_s) / (b.t_s - a.t_s)
        qb = b.q_WB_xyzw if np.dot(a.q_WB_xyzw, b.q_WB_xyzw) >= 0.0 else -b.q_WB_xyzw
        q = (1.0 - f) * a.q_WB_xyzw + f * qb
        return VehicleState(
            t_s, (1.0 - f) * a.p_W_m + f * b.p_W_m, (1.0 - f) * a.v_W_mps + f * b.v_W_mps,
            q / np.linalg.norm(q), (1.0 - f) * a.w_B_radps + f * b.w_B_radps)

    def attitude_at(self, t_s: float, max_ahead_s: float) -> np.ndarray | None:
        """q_WB at t_s: interpolated, or up to ``max_ahead_s`` past the newest sample carried
        forward with its body rates (the IMU runs ahead of a delayed odometry); else None."""
        if self._t and self._t[-1] < t_s <= self._t[-1] + max_ahead_s:
            return _rotated(self._items[-1], t_s - self._t[-1])
        state = self.at(t_s)
        return None if state is None else state.q_WB_xyzw

    def motion(self, t0_s: float, t1_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(dp_V, dv_V) over [t0, t1], ENU, as :meth:`ImuHistory.motion` gives them, from the
        odometry's velocity: dv_V = v(t1) - v(t0), dp_V = its trapezoid integral over the samples
        minus v(t0) (t1 - t0). None outside the history or across a gap."""
        s0, s1 = self.at(t0_s), self.at(t1_s)
        if s0 is None or s1 is None:
            return None
        i0 = bisect.bisect_right(self._t, t0_s)
        i1 = bisect.bisect_left(self._t, t1_s)
        knots = [s0, *self._items[i0:i1], s1]
        displacement = np.zeros(3)
        for a, b in zip(knots[:-1], knots[1:]):
            displacement += 0.5 * (a.v_W_mps + b.v_W_mps) * (b.t_s - a.t_s)
        return displacement - s0.v_W_mps * (t1_s - t0_s), s1.v_W_mps - s0.v_W_mps


def _rotated(state: VehicleState, dt_s: float) -> np.ndarray:
    """The attitude of ``state`` turned on at its body rates for dt_s."""
    rot = state.w_B_radps * dt_s
    angle = float(np.linalg.norm(rot))
    axis = rot / angle if angle > 0.0 else np.zeros(3)
    dq = np.array([*(axis * np.sin(0.5 * angle)), np.cos(0.5 * angle)])
    q = quat_multiply(state.q_WB_xyzw, dq)
    return q / np.linalg.norm(q)


def _world_acceleration(q_WB_xyzw: np.ndarray, f_B_mps2: np.ndarray) -> np.ndarray:
    """a_W = R_WB f_B + g_W: the specific force rotated to ENU, gravity added."""
    return rotation_from_quat(q_WB_xyzw) @ f_B_mps2 + np.array([0.0, 0.0, -GRAVITY_MPS2])


class ImuHistory(_TimedBuffer):
    def __init__(self, span_s: float, max_gap_s: float):
        super().__init__(span_s)
        self.max_gap_s = max_gap_s

    def add(self, sample: ImuSample) -> bool:
        """Store a sample; False (and not stored) if not finite, beyond an accelerometer's range or
        with a non-unit attitude. With its attitude it is stored as the world acceleration, rotated
        once here (every interval that holds it reuses it); without, as the specific force."""
        f = np.asarray(sample.f_B_mps2, dtype=float)
        if not (np.isfinite(sample.t_s) and f.shape == (3,) and np.all(np.isfinite(f))
                and float(np.linalg.norm(f)) <= IMU_MAX_SPECIFIC_FORCE_MPS2):
            return False
        if sample.q_WB_xyzw is None:
            self._insert(sample.t_s, (None, f))
            return True
        q = unit_quaternion(sample.q_WB_xyzw)
        if q is None:
            return False
        self._insert(sample.t_s, (_world_acceleration(q, f), f))
        return True

    def covers(self, t_s: float, newest_odom_t_s: float | None) -> bool:
        """True if every sample :meth:`motion` up to t_s would use has arrived, or none is coming:
        the newest sample is within IMU_COVER_PERIODS sample periods of t_s (samples arrive in order, so the
        ones before it are here), or the IMU is not alive (its newest sample more than max_gap_s
        behind the newest odometry, or none yet): then the odometry serves instead."""
        if len(self._t) < 2 or newest_odom_t_s is None or self._t[-1] < newest_odom_t_s - self.max_gap_s:
            return True
        period = self._t[-1] - self._t[-2]
        return self._t[-1] >= t_s - IMU_COVER_PERIODS * period

    def motion(self, t0_s: float, t1_s: float, odom: OdomHistory) -> tuple[np.ndarray, np.ndarray] | None:
        """(dp_V, dv_V) over [t0, t1], ENU: the velocity change and the displacement beyond the
        velocity at t0 (kalman.input_vector), from the samples held forward; None when a sample
        gap exceeds max_gap_s (the first sample at or before t0, the last within max_gap_s of
        t1) or the odometry has no attitude for a sample (:meth:`OdomHistory.attitude_at`)."""
        dt = t1_s - t0_s
        if dt <= 0.0:
            return (np.zeros(3), np.zeros(3)) if dt == 0.0 else None
        i = bisect.bisect_right(self._t, t0_s) - 1
        if i < 0:
            return None
        dp, dv = np.zeros(3), np.zeros(3)
        while i < len(self._t) and self._t[i] < t1_s:
            t_next = self._t[i + 1] if i + 1 < len(self._t) else t1_s
            if t_next - self._t[i] > self.max_gap_s:
                return None
            t_a, t_b = max(self._t[i], t0_s), min(t_next, t1_s)
            a_W, f_B = self._items[i]
            if a_W is None:
                q_WB = odom.attitude_at(t_a, IMU_ATTITUDE_AHEAD_S)
                if q_WB is None:
                    return None
                a_W = _world_acceleration(q_WB, f_B)
            h = t_b - t_a
            dp += dv * h + 0.5 * a_W * h * h
            dv += a_W * h
            i += 1
        return dp, dv


class RangeHistory(_TimedBuffer):
    def add(self, sample: RangeSample, min_range_m: float, max_range_m: float) -> bool:
        """Store a lidar sample; False if it is NaN/inf or outside [min, max]."""
        r = sample.range_m
        if not (np.isfinite(sample.t_s) and np.isfinite(r) and min_range_m <= r <= max_range_m):
            return False
        self._insert(sample.t_s, sample)
        return True

    def nearest(self, t_s: float, max_age_s: float) -> RangeSample | None:
        """The sample closest in time to t_s if within max_age_s (no interpolation: the
        range jumps by the platform height at the platform edge)."""
        if not self._t:
            return None
        i = bisect.bisect_left(self._t, t_s)
        best = min((j for j in (i - 1, i) if 0 <= j < len(self._t)), key=lambda j: abs(self._t[j] - t_s))
        return self._items[best] if abs(self._t[best] - t_s) <= max_age_s else None
