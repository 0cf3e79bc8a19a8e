"""FCU telemetry (pymavlink messages, NED/FRD) -> vehicle samples in ENU/FLU.

One :class:`TelemetryAssembler` per link. It keeps the latest attitude and
local position and turns each incoming message into at most one sample:

* ATTITUDE_QUATERNION (preferred) or ATTITUDE -> :class:`OdomSample` (pose in
  ENU 'map', velocity and rates in FLU 'base_link'), using the latest
  LOCAL_POSITION_NED if it is at most ``telemetry_timeout_s`` older (FCU time);
  ATTITUDE is ignored while ATTITUDE_QUATERNION keeps arriving, so an FCU that
  streams both does not publish odometry twice.
* HIGHRES_IMU (preferred) or SCALED_IMU -> :class:`ImuSample` (specific force
  in FLU: +9.81 m/s^2 on z at rest, like the simulator's IMU).
* DISTANCE_SENSOR facing down (orientation 25) -> :class:`RangeSample` (m);
  below the minimum -> the minimum, beyond the maximum -> +inf, like the
  simulator's lidar. A reading the sensor marks invalid (``signal_quality``
  1, "invalid signal" in the MAVLink definition) is dropped.

Malformed values (NaN, a zero quaternion, an unknown distance) and
implausible ones are rejected and counted in ``rejected`` by reason; they never
raise. Finite is not enough: MAVLink floats are float32, so 3e38 is a valid
field, and a broken estimator can send it. Position, speed and body rates must
lie inside the :class:`~precland_common.core.envelope.Envelope`, Euler angles
within +-2 pi, IMU specific force within ``max_accel_mps2`` per axis, gyro
rates within the envelope's body rate, downward ranges within ``max_range_m``
(``*_implausible``). A rejected LOCAL_POSITION_NED is never stored, so the
last good one ages out (``position_stale``).

A message no newer than the last of its type (``duplicate``, ``out_of_order``: a radio link
that repeats or reorders frames) is dropped; one more than ``CLOCK_STEP_S`` older is an FCU
reboot and taken.

The FCU time of a message (:func:`message_time_s`) is checked by the node's
clock sync before the message gets here: one with an outlier time is dropped
without touching the assembler's state.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from precland_common.core.envelope import Envelope
from precland_common.core.rotations import quat_from_euler, rotation_from_quat, unit_quaternion
from precland_common.core.vehicle import GRAVITY_MPS2

from mavros_bridge.core import frames

MAV_SENSOR_ROTATION_PITCH_270 = 25  # facing down
UINT16_MAX = 65535
CLOCK_STEP_S = 1.0  # a message this much older than the last of its type: the FCU clock restarted
SIGNAL_QUALITY_INVALID = 1  # DISTANCE_SENSOR.signal_quality: 0 unknown, 1 invalid, 100 perfect
MAX_EULER_ANGLE_RAD = 2.0 * math.pi  # MAVLink ATTITUDE is in [-pi, pi]; beyond 2 pi is garbage
TIME_BOOT_MS_TYPES = ("ATTITUDE_QUATERNION", "ATTITUDE", "LOCAL_POSITION_NED", "SCALED_IMU",
                      "DISTANCE_SENSOR")


def message_time_s(msg) -> float | None:
    """FCU time (s) of a telemetry message the assembler uses, None for other messages."""
    mtype = msg.get_type()
    if mtype in TIME_BOOT_MS_TYPES:
        return msg.time_boot_ms * 1e-3
    if mtype == "HIGHRES_IMU":
        return msg.time_usec * 1e-6
    return None


def _order_key(msg) -> tuple:
    """Messages whose times must increase: one type, and for DISTANCE_SENSOR one sensor (a forward
    and a downward rangefinder may report at the same time_boot_ms)."""
    if msg.get_type() == "DISTANCE_SENSOR":
        return msg.get_type(), msg.id, msg.orientation
    return (msg.get_type(),)


@dataclass(frozen=True)
class OdomSample:
    t_fcu_s: float  # FCU time of the attitude it was built from
    p_W_m: np.ndarray  # ENU position in the FCU's local frame
    q_WB_xyzw: np.ndarray  # FLU body -> ENU world
    v_B_mps: np.ndarray  # velocity in FLU body axes
    w_B_radps: np.ndarray  # body rates, FLU
    v_W_mps: np.ndarray  # velocity in ENU (kept for the altitude loop)


@dataclass(frozen=True)
class ImuSample:
    t_fcu_s: float
    f_B_mps2: np.ndarray  # specific force (gravity reaction included), FLU
    w_B_radps: np.ndarray
    q_WB_xyzw: np.ndarray | None  # latest attitude, None before the first one


@dataclass(frozen=True)
class RangeSample:
    t_fcu_s: float
    range_m: float
    min_range_m: float
    max_range_m: float
    field_of_view_rad: float


def _finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def _max_abs(*values) -> float:
    return max(abs(float(v)) for v in values)


class TelemetryAssembler:
    def __init__(self, telemetry_timeout_s: float, range_field_of_view_rad: float,
                 envelope: Envelope | None = None, max_accel_mps2: float = 160.0,
                 max_range_m: float = 200.0):
        self._timeout_s = telemetry_timeout_s
        self._fov_rad = range_field_of_view_rad
        self.configure(envelope or Envelope(), max_accel_mps2, max_range_m)
        self.rejected: Counter[str] = Counter()
        self.rejections = 0  # sum of rejected (read per message: a Counter sum would be work per message)
        self.last_rejection: tuple[str, str] | None = None  # (reason, detail) of the latest
        self._q_WB: np.ndarray | None = None
        self._t_att_quat_s: float | None = None
        self._t_highres_s: float | None = None
        self._position: tuple[float, np.ndarray, np.ndarray] | None = None  # t, p_W, v_W
        self._last_time_s: dict[tuple, float] = {}  # FCU time of the latest used message, by _order_key

    def configure(self, envelope: Envelope, max_accel_mps2: float, max_range_m: float) -> None:
        """(Re)set the plausibility bounds (a run-time parameter change); the state is kept."""
        self._envelope = envelope
        self._max_accel = max_accel_mps2
        self._max_range_m = max_range_m

    @property
    def q_WB_xyzw(self) -> np.ndarray | None:
        return self._q_WB

    @property
    def latest_position(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(FCU time s, p_W_m, v_W_mps) of the latest LOCAL_POSITION_NED."""
        return self._position

    def _reject(self, reason: str, detail: str = "") -> None:
        self.rejected[reason] += 1
        self.rejections += 1
        self.last_rejection = (reason, detail)

    def handle(self, msg) -> OdomSample | ImuSample | RangeSample | None:
        """Process one pymavlink message; returns the sample it completes, if any."""
        handler = getattr(self, "_on_" + msg.get_type().lower(), None)
        if handler is None or not self._in_order(msg):
            return None
        rejected = self.rejections
        sample = handler(msg)
        t = message_time_s(msg)
        if t is not None and self.rejections == rejected:
            self._last_time_s[_order_key(msg)] = t  # only a message that was used sets the order
        return sample

    def _in_order(self, msg) -> bool:
        """False (counted) for a repeated or late copy of a message of its type: a duplicated or
        reordered frame on a radio link would otherwise go out again, or with an older stamp after
        a newer one. A time more than ``CLOCK_STEP_S`` back is an FCU reboot: taken (the clock sync
        has already vetted it)."""
        mtype = msg.get_type()
        t = message_time_s(msg)
        last = self._last_time_s.get(_order_key(msg))
        if t is not None and last is not None and last - CLOCK_STEP_S < t <= last:
            self._reject("duplicate" if t == last else "out_of_order", f"{mtype} at FCU time {t:.3f} s, "
                         f"last {last:.3f} s")
            return False
        return True

    # --- attitude and position -> odometry
    def _on_attitude_quaternion(self, m):
        t = m.time_boot_ms * 1e-3
        if not _finite(m.q1, m.q2, m.q3, m.q4, m.rollspeed, m.pitchspeed, m.yawspeed):
            return self._reject("attitude_not_finite")
        q_NF = unit_quaternion(frames.quat_xyzw_from_wxyz([m.q1, m.q2, m.q3, m.q4]))
        if q_NF is None:  # the workspace's one tolerance (precland_common.core.rotations)
            return self._reject("attitude_not_unit")
        if _max_abs(m.rollspeed, m.pitchspeed, m.yawspeed) > self._envelope.max_body_rate_radps:
            return self._reject("attitude_implausible", f"body rates beyond "
                                f"{self._envelope.max_body_rate_radps:g} rad/s")
        self._t_att_quat_s = t
        return self._attitude(t, q_NF, (m.rollspeed, m.pitchspeed, m.yawspeed))

    def _on_attitude(self, m):
        t = m.time_boot_ms * 1e-3
        if self._t_att_quat_s is not None and abs(t - self._t_att_quat_s) <= self._timeout_s:
            return None  # ATTITUDE_QUATERNION is streaming: use it only
        if not _finite(m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed):
            return self._reject("attitude_not_finite")
        if _max_abs(m.roll, m.pitch, m.yaw) > MAX_EULER_ANGLE_RAD:
            return self._reject("attitude_implausible", "Euler angle beyond 2 pi")
        if _max_abs(m.rollspeed, m.pitchspeed, m.yawspeed) > self._envelope.max_body_rate_radps:
            return self._reject("attitude_implausible", f"body rates beyond "
                                f"{self._envelope.max_body_rate_radps:g} rad/s")
        return self._attitude(t, quat_from_euler(m.roll, m.pitch, m.yaw),
                              (m.rollspeed, m.pitchspeed, m.yawspeed))

    def _attitude(self, t_s: float, q_NF_xyzw, rates_frd) -> OdomSample | None:
        q_WB = frames.quat_enu_flu_from_ned_frd(q_NF_xyzw)
        self._q_WB = q_WB
        if self._position is None:
            return None  # start-up: attitude before the first position
        if abs(t_s - self._position[0]) > self._timeout_s:
            return self._reject("position_stale")
        _, p_W, v_W = self._position
        v_B = rotation_from_quat(q_WB).T @ v_W
        return OdomSample(t_s, p_W, q_WB, v_B, frames.flu_from_frd(rates_frd), v_W)

    def _on_local_position_ned(self, m):
        if not _finite(m.x, m.y, m.z, m.vx, m.vy, m.vz):
            return self._reject("position_not_finite")
        p_W, v_W = frames.enu_from_ned([m.x, m.y, m.z]), frames.enu_from_ned([m.vx, m.vy, m.vz])
        why = self._envelope.state_violation(p_W, v_W, np.zeros(3))
        if why is not None:
            return self._reject("position_implausible", why)
        self._position = (m.time_boot_ms * 1e-3, p_W, v_W)
        return None

    # --- IMU
    def _on_highres_imu(self, m):
        if not _finite(m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro):
            return self._reject("imu_not_finite")
        if not self._imu_plausible((m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro)):
            return None
        t = m.time_usec * 1e-6
        self._t_highres_s = t
        return ImuSample(t, frames.flu_from_frd([m.xacc, m.yacc, m.zacc]),
                         frames.flu_from_frd([m.xgyro, m.ygyro, m.zgyro]), self._q_WB)

    def _imu_plausible(self, f_frd, w_frd) -> bool:
        if _max_abs(*f_frd) > self._max_accel:
            self._reject("imu_implausible", f"specific force beyond {self._max_accel:g} m/s^2")
            return False
        if _max_abs(*w_frd) > self._envelope.max_body_rate_radps:
            self._reject("imu_implausible", f"gyro beyond {self._envelope.max_body_rate_radps:g} rad/s")
            return False
        return True

    def _on_scaled_imu(self, m):
        t = m.time_boot_ms * 1e-3
        if self._t_highres_s is not None and abs(t - self._t_highres_s) <= self._timeout_s:
            return None  # HIGHRES_IMU is streaming: use it only
        milli_g = 1e-3 * GRAVITY_MPS2
        f_frd = np.array([m.xacc, m.yacc, m.zacc], dtype=float) * milli_g
        w_frd = np.array([m.xgyro, m.ygyro, m.zgyro], dtype=float) * 1e-3
        if not self._imu_plausible(f_frd, w_frd):
            return None
        return ImuSample(t, frames.flu_from_frd(f_frd), frames.flu_from_frd(w_frd), self._q_WB)

    # --- range
    def _on_distance_sensor(self, m):
        if m.orientation != MAV_SENSOR_ROTATION_PITCH_270:
            return None  # another rangefinder (obstacle sensing): not ours
        if m.current_distance == UINT16_MAX or m.min_distance >= m.max_distance:
            return self._reject("range_invalid")  # "unknown" reading, or nonsense limits
        if int(getattr(m, "signal_quality", 0) or 0) == SIGNAL_QUALITY_INVALID:
            return self._reject("range_invalid_signal", "DISTANCE_SENSOR signal_quality 1 (invalid)")
        # As the simulator's lidar: a reading below the minimum saturates at the
        # minimum (touchdown), one beyond the maximum is +inf (REP 117: no return).
        if m.current_distance > m.max_distance:
            range_m = math.inf
        else:
            range_m = max(m.current_distance, m.min_distance) * 1e-2
            if range_m > self._max_range_m:
                return self._reject("range_implausible", f"{range_m:g} m beyond {self._max_range_m:g} m")
        fov = m.horizontal_fov
        if not (_finite(fov) and 0.0 < fov <= math.pi):
            fov = self._fov_rad  # none, or nonsense (a field of view is at most pi)
        return RangeSample(m.time_boot_ms * 1e-3, range_m, m.min_distance * 1e-2, m.max_distance * 1e-2,
                           float(fov))
