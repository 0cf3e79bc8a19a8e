"""Our setpoints and target (ENU/FLU, SI) -> MAVLink command fields (NED/FRD).

SET_ATTITUDE_TARGET (82): ``type_mask`` 7 (ignore the three body rates, use
the quaternion and ``thrust``); quaternion [w, x, y, z] of R_NF (FRD -> NED).
What ``thrust`` means depends on the autopilot (see the README):

* ``normalized`` (PX4; ArduCopter with GUID_OPTIONS bit 3 = 8): collective
  thrust in [0, 1]. We map the controller's u1 linearly through the FCU's
  hover point: ``thrust = hover_throttle * u1 / hover_thrust_n``, clamped
  to [0, 1].
* ``climb_rate`` (ArduCopter's default): 0.5 holds altitude, 1 climbs at
  WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN. The FCU runs its own altitude
  loop; we send the climb rate that closes the altitude error of
  /setpoint/attitude_altitude, ``v = k (z_sp - z)``, clamped to the pilot
  speeds, and u1 is not used.

LANDING_TARGET (149): ``body_frd`` (ArduPilot, MAV_FRAME_BODY_FRD = 12):
x, y, z = target relative to the vehicle in FRD body axes, distance = |r|,
angle_x = atan2(y, z), angle_y = atan2(-x, z) (the IR-LOCK convention that
ArduPilot's AC_PrecLand_Companion inverts as LOS = (-tan(angle_y),
tan(angle_x), 1)). ``local_ned`` (PX4, MAV_FRAME_LOCAL_NED = 1): x, y, z =
absolute target position in the FCU's local NED frame (vehicle position +
relative vector), which is what PX4's landing_target_estimator reads.

Encodability: MAVLink floats are float32. Inputs are checked against the
envelope where they arrive (``conversions``); as a last line, every field
built here is checked once more (:class:`NotEncodable` for a value that is not
finite or beyond float32, which pymavlink would refuse with OverflowError or
send as inf), and ``thrust`` is clamped to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat

from mavros_bridge.core import frames

TYPE_MASK_ATTITUDE_THRUST = 7  # ignore body roll/pitch/yaw rates
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12
LANDING_TARGET_TYPE_LIGHT_BEACON = 0
FLOAT32_MAX = 3.4028234663852886e38


class NotEncodable(ValueError):
    """A command field that MAVLink (float32) cannot carry: never sent."""


def require_encodable(what: str, *values: float) -> None:
    for v in values:
        if not (math.isfinite(v) and abs(v) <= FLOAT32_MAX):
            raise NotEncodable(f"{what} = {v!r} cannot be sent as a MAVLink float32")


def resolve_thrust_mode(thrust_mode: str, autopilot: str) -> str:
    if thrust_mode != "auto":
        return thrust_mode
    return "climb_rate" if autopilot == "ardupilot" else "normalized"


def resolve_landing_target_frame(frame: str, autopilot: str) -> str:
    if frame != "auto":
        return frame
    return "body_frd" if autopilot == "ardupilot" else "local_ned"


def normalized_thrust(u1_n: float, hover_thrust_n: float, hover_throttle: float) -> float:
    return min(1.0, max(0.0, hover_throttle * u1_n / hover_thrust_n))


def climb_rate_thrust(altitude_sp_m: float, altitude_m: float, gain_per_s: float,
                      max_climb_mps: float, max_descent_mps: float) -> float:
    """ArduCopter's climb-rate 'thrust': 0.5 + 0.5 v / v_max (v_max per direction)."""
    v = gain_per_s * (altitude_sp_m - altitude_m)
    if v >= 0.0:
        return 0.5 + 0.5 * min(v, max_climb_mps) / max_climb_mps
    return 0.5 - 0.5 * min(-v, max_descent_mps) / max_descent_mps


@dataclass(frozen=True)
class AttitudeTarget:
    """Fields of SET_ATTITUDE_TARGET (rates zero and ignored)."""

    q_wxyz: list[float]  # R_NF
    thrust: float
    type_mask: int = TYPE_MASK_ATTITUDE_THRUST


def attitude_target(q_WB_xyzw, thrust: float) -> AttitudeTarget:
    """SET_ATTITUDE_TARGET fields; NotEncodable for a non-finite quaternion or thrust."""
    require_encodable("quaternion", *(float(c) for c in q_WB_xyzw))
    require_encodable("thrust", thrust)
    q_wxyz = [float(c) for c in frames.quat_wxyz_from_xyzw(frames.quat_ned_frd_from_enu_flu(q_WB_xyzw))]
    return AttitudeTarget(q_wxyz, min(1.0, max(0.0, float(thrust))))


@dataclass(frozen=True)
class TimedValue:
    received_s: float  # steady time it arrived
    value: object


@dataclass(frozen=True)
class StreamDecision:
    target: AttitudeTarget | None
    reason: str  # 'ok' or why nothing is sent


class SetpointStream:
    """Holds the latest inputs; each period decides whether a SET_ATTITUDE_TARGET goes out.

    Any input the active thrust mode needs being older than ``timeout_s`` stops
    the stream: the FCU then sees no setpoints and its offboard-loss failsafe
    (PX4 COM_OF_LOSS_T, ArduCopter GUID_TIMEOUT) takes over. A NaN input is
    refused where it arrives (the node never stores it), so it ages out the
    same way.
    """

    def __init__(self, timeout_s: float, hover_thrust_n: float, hover_throttle: float,
                 climb_gain_per_s: float, max_climb_mps: float, max_descent_mps: float):
        self.configure(timeout_s, hover_thrust_n, hover_throttle, climb_gain_per_s, max_climb_mps,
                       max_descent_mps)
        self.setpoint: TimedValue | None = None  # (q_WB_xyzw, altitude_sp_m)
        self.thrust: TimedValue | None = None  # u1_n
        self.altitude: TimedValue | None = None  # measured altitude (m, ENU z)

    def configure(self, timeout_s: float, hover_thrust_n: float, hover_throttle: float,
                  climb_gain_per_s: float, max_climb_mps: float, max_descent_mps: float) -> None:
        """(Re)set the tuning; the latest inputs are kept (a run-time parameter change)."""
        self._timeout_s = timeout_s
        self._hover_n, self._hover_thr = hover_thrust_n, hover_throttle
        self._gain, self._up, self._down = climb_gain_per_s, max_climb_mps, max_descent_mps

    def set_setpoint(self, q_WB_xyzw, altitude_sp_m: float, now_s: float) -> None:
        self.setpoint = TimedValue(now_s, (np.asarray(q_WB_xyzw, dtype=float), float(altitude_sp_m)))

    def set_thrust(self, u1_n: float, now_s: float) -> None:
        self.thrust = TimedValue(now_s, float(u1_n))

    def set_altitude(self, altitude_m: float, now_s: float) -> None:
        self.altitude = TimedValue(now_s, float(altitude_m))

    def _fresh(self, item: TimedValue | None, now_s: float) -> bool:
        return item is not None and 0.0 <= now_s - item.received_s <= self._timeout_s

    def decide(self, mode: str, now_s: float) -> StreamDecision:
        if not self._fresh(self.setpoint, now_s):
            return StreamDecision(None, "setpoint_stale")
        q_WB, altitude_sp = self.setpoint.value
        if mode == "normalized":
            if not self._fresh(self.thrust, now_s):
                return StreamDecision(None, "thrust_stale")
            thrust = normalized_thrust(self.thrust.value, self._hover_n, self._hover_thr)
        else:
            if not self._fresh(self.altitude, now_s):
                return StreamDecision(None, "altitude_stale")
            thrust = climb_rate_thrust(altitude_sp, self.altitude.value, self._gain, self._up, self._down)
        try:
            return StreamDecision(attitude_target(q_WB, thrust), "ok")
        except NotEncodable:
            return StreamDecision(None, "not_encodable")


FAILSAFE_ACTIONS = ("hold", "land", "level", "none")
# The mode role (fcu.DEFAULT_MODES) each failsafe action asks the FCU for.
FAILSAFE_MODE_ROLE = {"hold": "hold", "land": "land", "level": None, "none": None}


def level_attitude(q_WB_xyzw) -> np.ndarray:
    """The attitude with the same yaw and zero roll and pitch (ENU/FLU, [x, y, z, w])."""
    return quat_from_euler(0.0, 0.0, float(euler_from_quat(np.asarray(q_WB_xyzw, dtype=float))[2]))


class Failsafe:
    """What the stream does when its inputs go stale while the FCU is flying them.

    Stopping the stream is not safe by itself: ArduCopter holds the last attitude and climb
    rate for ``GUID_TIMEOUT`` (3 s by default: at 5 deg of roll ~4 m of travel), PX4 flies the
    last setpoint until ``COM_OF_LOSS_T``. So when an input the stream needs goes stale while
    the FCU is armed in a setpoint mode (OFFBOARD, GUIDED, GUIDED_NOGPS) and we were streaming,
    the stream first sends a level attitude (the last setpoint's yaw) with a zero climb rate
    (``climb_rate``: 0.5) or the hover throttle (``normalized``) for up to ``level_s``, and
    the node asks for the ``action``'s mode at once (``hold``: BRAKE / AUTO.LOITER, ``land``:
    LAND / the land role's mode). The stream stops when the FCU has left the setpoint mode or
    ``level_s`` has passed. ``level``: the level setpoint only, then stop (the FCU's own
    failsafe follows); ``none``: stop at once (the behaviour before). Fresh inputs end it
    (streaming resumes; a mode the FCU switched to stays until the user engages offboard again).
    """

    def __init__(self, action: str, level_s: float):
        self.configure(action, level_s)
        self.engaged_s: float | None = None
        self.engagements = 0

    def configure(self, action: str, level_s: float) -> None:
        if action not in FAILSAFE_ACTIONS:
            raise ValueError(f"failsafe action must be one of {FAILSAFE_ACTIONS}, got {action!r}")
        self.action, self._level_s = action, level_s

    def step(self, decision: StreamDecision, flying_our_setpoints: bool, last_setpoint_q_WB,
             level_thrust: float, now_s: float) -> tuple[StreamDecision, str | None]:
        """This period's stream decision and the mode role to ask for now (None: none).

        ``flying_our_setpoints``: the FCU is armed in a setpoint mode and the previous period
        sent a setpoint (at engagement), or is still in that mode (while engaged)."""
        if decision.target is not None:
            self.engaged_s = None
            return decision, None
        mode_role = None
        if self.engaged_s is None:
            if self.action == "none" or not flying_our_setpoints or last_setpoint_q_WB is None:
                return decision, None
            self.engaged_s, self.engagements = now_s, self.engagements + 1
            mode_role = FAILSAFE_MODE_ROLE[self.action]
        if not flying_our_setpoints or now_s - self.engaged_s > self._level_s:
            return StreamDecision(None, f"failsafe_done.{decision.reason}"), mode_role
        target = attitude_target(level_attitude(last_setpoint_q_WB), level_thrust)
        return StreamDecision(target, f"failsafe_level.{decision.reason}"), mode_role


@dataclass(frozen=True)
class LandingTarget:
    """Fields of LANDING_TARGET."""

    frame: int
    x_m: float
    y_m: float
    z_m: float
    angle_x_rad: float
    angle_y_rad: float
    distance_m: float
    position_valid: int = 1
    target_type: int = LANDING_TARGET_TYPE_LIGHT_BEACON


def landing_target(frame: str, r_W_m, q_WB_xyzw, p_vehicle_W_m=None) -> LandingTarget:
    """LANDING_TARGET from the target position relative to the vehicle, r_W (ENU axes).

    ``q_WB_xyzw`` (the vehicle's attitude) gives the body-frame vector and the
    angles; ``p_vehicle_W_m`` is required for ``local_ned``. NotEncodable if a
    field would not fit a MAVLink float32.
    """
    r_W = np.asarray(r_W_m, dtype=float)
    require_encodable("target position", *r_W)
    if p_vehicle_W_m is not None:
        require_encodable("vehicle position", *np.asarray(p_vehicle_W_m, dtype=float))
    r_frd = frames.frd_from_flu(rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float)).T @ r_W)
    distance = float(np.linalg.norm(r_W))
    angle_x = math.atan2(r_frd[1], r_frd[2])
    angle_y = math.atan2(-r_frd[0], r_frd[2])
    if frame == "body_frd":
        x, y, z = r_frd
        mav_frame = MAV_FRAME_BODY_FRD
    elif frame == "local_ned":
        if p_vehicle_W_m is None:
            raise ValueError("local_ned needs the vehicle position")
        x, y, z = frames.ned_from_enu(np.asarray(p_vehicle_W_m, dtype=float) + r_W)
        mav_frame = MAV_FRAME_LOCAL_NED
    else:
        raise ValueError(f"unknown landing target frame {frame!r}")
    target = LandingTarget(mav_frame, float(x), float(y), float(z), angle_x, angle_y, distance)
    require_encodable("LANDING_TARGET", target.x_m, target.y_m, target.z_m, target.angle_x_rad,
                      target.angle_y_rad, target.distance_m)
    return target
