"""Messages <-> core types: frames, rotation of the body-frame twist, rejection of bad messages."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Phase
from landing_planner.core.types import InputRejected, Setpoint
from nav_msgs.msg import Odometry
from precland_common.core.envelope import ENVELOPE_DOCS, Envelope
from precland_common.core.frames import FrameNames
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from sensor_msgs.msg import Range

from landing_planner import conversions as conv


def odom(frame="map", q=(0.0, 0.0, 0.0, 1.0), v_B=(0.0, 0.0, 0.0), p=(1.0, 2.0, 3.0), stamp_s=12.25,
         child="base_link"):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp_s), int(round((stamp_s % 1) * 1e9))
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = p
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = v_B
    return msg


def test_vehicle_twist_is_rotated_to_map_axes():
    # Yawed 90 deg left and pitched 10 deg nose down, flying forward at 2 m/s in the body frame.
    q = quat_from_euler(0.0, math.radians(10.0), math.radians(90.0))
    state = conv.vehicle_from_odom(odom(q=q, v_B=(2.0, 0.0, 0.0)))
    c, s = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    assert state.v_W_mps == pytest.approx([0.0, 2.0 * c, -2.0 * s], abs=1e-12)
    assert state.yaw_rad == pytest.approx(math.pi / 2)
    assert state.t_s == pytest.approx(12.25)
    assert state.p_W_m == pytest.approx([1.0, 2.0, 3.0])


# The shared conversion's reasons (precland_common), as the planner counts them.
@pytest.mark.parametrize(("msg", "reason"), [
    (odom(frame="odom"), "odom_frame"),
    (odom(p=(math.nan, 0.0, 0.0)), "odom_nonfinite"),
    (odom(v_B=(0.0, math.inf, 0.0)), "odom_nonfinite"),
    (odom(q=(0.0, 0.0, 0.0, 0.0)), "odom_quaternion"),
    (odom(q=(0.0, 0.0, 0.5, 1.0)), "odom_quaternion"),
])
def test_bad_odometry_is_rejected(msg, reason):
    with pytest.raises(InputRejected) as err:
        conv.vehicle_from_odom(msg)
    assert err.value.reason == reason


def test_target_frame_and_nan():
    est = conv.target_from_odom(odom(frame="quad_enu", p=(0.5, -0.2, -1.8), v_B=(1.0, 0.0, 0.0)))
    assert est.p_rel_W_m == pytest.approx([0.5, -0.2, -1.8]) and est.v_rel_W_mps == pytest.approx([1, 0, 0])
    for msg, reason in ((odom(frame="map"), "target_frame"), (odom(frame="quad_enu", v_B=(math.nan, 0, 0)),
                                                              "target_nan")):
        with pytest.raises(InputRejected) as err:
            conv.target_from_odom(msg)
        assert err.value.reason == reason


def test_a_frame_prefix_names_the_vehicle_frames_and_leaves_map_shared():
    frames = FrameNames.from_parameter("uav1/")
    assert conv.vehicle_from_odom(odom(child="uav1/base_link"), frames=frames).p_W_m[2] == 3.0
    assert conv.target_from_odom(odom(frame="uav1/quad_enu"), frames=frames).t_s == 12.25
    for convert, msg, reason in ((conv.vehicle_from_odom, odom(), "odom_frame"),  # plain base_link
                                 (conv.target_from_odom, odom(frame="quad_enu"), "target_frame")):
        with pytest.raises(InputRejected) as err:
            convert(msg, frames=frames)
        assert err.value.reason == reason
    gps = PointStamped()
    gps.header.frame_id = "map"
    assert conv.gps_from_msg(gps, frames=frames).p_W_m == pytest.approx([0.0, 0.0, 0.0])
    sp = Setpoint(1.0, 1.7, 0.0, 0.0, 0.0, np.zeros(2))
    assert conv.setpoint_to_pose(sp, odom().header.stamp, frames).header.frame_id == "map"


def test_range_limits_and_gps():
    msg = Range()
    msg.min_range, msg.max_range = 0.05, 40.0
    msg.range = 1.5
    assert conv.range_from_msg(msg).range_m == 1.5
    # REP 117: +inf is "no return" (nothing within max_range), -inf "closer than min_range":
    # valid readings without a usable distance, not NaN.
    for value, reason in ((math.inf, "range_no_return"), (-math.inf, "range_too_close"),
                          (math.nan, "range_nan"), (0.01, "range_out_of_limits")):
        msg.range = value
        with pytest.raises(InputRejected) as err:
            conv.range_from_msg(msg)
        assert err.value.reason == reason
    gps = PointStamped()
    gps.header.frame_id = "map"
    gps.point.x = 7.0
    assert conv.gps_from_msg(gps).p_W_m == pytest.approx([7.0, 0.0, 0.0])
    gps.header.frame_id = "wgs84"
    with pytest.raises(InputRejected):
        conv.gps_from_msg(gps)


def test_setpoint_message():
    sp = Setpoint(1.0, 1.7, math.radians(-5.0), math.radians(8.0), math.radians(120.0), np.array([3.0, 4.0]))
    msg = conv.setpoint_to_pose(sp, odom().header.stamp)
    assert msg.header.frame_id == "map" and msg.header.stamp.sec == 12
    assert (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) == (3.0, 4.0, 1.7)
    o = msg.pose.orientation
    assert euler_from_quat([o.x, o.y, o.z, o.w]) == pytest.approx(
        [math.radians(-5.0), math.radians(8.0), math.radians(120.0)])


def test_state_json():
    data = json.loads(conv.state_json(Phase.DESCEND, 2, "horizontally close", 12.3456, "improved"))
    assert data == {"phase": "DESCEND", "attempt": 2, "reacquired": 0, "reason": "horizontally close",
                    "t": 12.346, "mode": "improved", "lifecycle": "active"}
    data = json.loads(conv.state_json(None, 0, "configure failed: x", 1.0, None, "unconfigured",
                                      "configure failed: x"))
    assert data["phase"] == "UNCONFIGURED" and data["error"] == "configure failed: x" and data["mode"] is None


def test_shipped_config_is_valid_and_matches_the_defaults():
    path = Path(__file__).resolve().parents[1] / "config" / "landing_planner.yaml"
    values = yaml.safe_load(path.read_text())["/**/landing_planner"]["ros__parameters"]
    assert values.pop("autostart") is False
    assert values.pop("frame_prefix") == ""
    envelope = {k.removeprefix("envelope."): values.pop(k) for k in list(values) if k.startswith("envelope.")}
    assert set(values) == {f.name for f in dataclasses.fields(PlannerParams)}  # none left to its default
    assert PlannerParams(**values) == PlannerParams()
    assert Envelope(**envelope) == Envelope() and set(envelope) == set(ENVELOPE_DOCS)


def _target(p=(0.5, -0.2, -1.8), v=(0.0, 0.0, 0.0), turn_rate=None):
    msg = odom(frame="quad_enu", p=p, v_B=v)
    if turn_rate is not None:
        msg.twist.twist.angular.z, msg.twist.covariance[35] = turn_rate, 0.01
    return msg


@pytest.mark.parametrize(("msg", "reason"), [
    (odom(p=(1e308, 0.0, 0.0)), "odom_implausible"),
    (odom(p=(1e30, 0.0, 0.0)), "odom_implausible"),
    (odom(v_B=(0.0, 0.0, 1e308)), "odom_implausible"),
])
def test_implausible_odometry_is_rejected_by_the_envelope(msg, reason):
    """Issue 16: finite is not enough (x = 1e308 gave NaN roll/pitch, 1e30 a full tilt)."""
    with pytest.raises(InputRejected) as err:
        conv.vehicle_from_odom(msg, Envelope())
    assert err.value.reason == reason


@pytest.mark.parametrize(("msg", "ok"), [
    (_target(), True),
    (_target(p=(1e30, 0.0, -2.0)), False),
    (_target(p=(0.0, 0.0, -150.0)), False),  # beyond max_target_distance_m
    (_target(v=(1e30, 0.0, 0.0)), False),
    (_target(turn_rate=0.5), True),
    (_target(turn_rate=1e308), False),  # a = w x v overflowed to NaN in the planner
])
def test_implausible_target_estimates_are_rejected_by_the_envelope(msg, ok):
    if ok:
        conv.target_from_odom(msg, Envelope())
        return
    with pytest.raises(InputRejected) as err:
        conv.target_from_odom(msg, Envelope())
    assert err.value.reason == "target_implausible"


def test_implausible_gps_is_rejected_by_the_envelope():
    gps = PointStamped()
    gps.header.frame_id = "map"
    gps.point.y = 1e30
    with pytest.raises(InputRejected) as err:
        conv.gps_from_msg(gps, Envelope())
    assert err.value.reason == "gps_implausible"


def test_state_json_carries_the_rejection_counts():
    data = json.loads(conv.state_json(Phase.IDLE, 0, "idle", 1.0, "improved",
                                      rejected={"range_no_return": 3, "odom_frame": 1}))
    assert data["rejected"] == {"odom_frame": 1, "range_no_return": 3}


def test_a_stamp_with_nanosec_of_1e9_or_more_is_malformed_on_every_input():
    """A stamp written as sec - 1 and nanosec + 1e9 sums to a plausible time: refused by name, as
    the odometry's is (precland_common's checked_stamp_ns)."""
    from precland_interfaces.msg import TargetVisibility

    rng = Range()
    rng.min_range, rng.max_range, rng.range = 0.05, 40.0, 1.5
    gps = PointStamped()
    gps.header.frame_id = "map"
    target = odom(frame="quad_enu", p=(0.5, 0.0, -1.0))
    visible = TargetVisibility(visible=True)
    for what, msg, convert in (("range", rng, conv.range_from_msg), ("gps", gps, conv.gps_from_msg),
                               ("target", target, conv.target_from_odom),
                               ("visible", visible, lambda m: conv.stamp_s(m, "visible"))):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 11, 1_250_000_000
        with pytest.raises(InputRejected) as err:
            convert(msg)
        assert err.value.reason == f"{what}_malformed"
        msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 250_000_000
        assert convert(msg) is not None
