"""ROS-free core: parameters, time sync, telemetry, commands, FCU state, link robustness and signing."""

import ast
import hashlib
import math
import time
from pathlib import Path

import numpy as np
import pytest
from mavros_bridge.core import commands, frames
from mavros_bridge.core.fcu import ACK_TIMEOUT, CommandTracker, FcuMonitor, mode_command, mode_name
from mavros_bridge.core.link import MavlinkLink, load_signing_key
from mavros_bridge.core.params import BridgeParams
from mavros_bridge.core.telemetry import ImuSample, OdomSample, RangeSample, TelemetryAssembler
from mavros_bridge.core.timesync import FcuClock, OffsetEstimator
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from precland_common.core.validation import ParameterError
from pymavlink.dialects.v20 import ardupilotmega as mavlink

CORE = Path(__file__).resolve().parents[1] / "mavros_bridge" / "core"
KEY = hashlib.sha256(b"precision landing").digest()


NOW_UNIX_S = 1.6e9
SIGNING_TS_NOW = int((NOW_UNIX_S - 1420070400) * 1e5)  # 10 us units since 2015-01-01


def fcu_encoder(key: bytes | None = None, system_id: int = 1, ts_offset: int = 0) -> mavlink.MAVLink:
    enc = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.link_id = 3
        enc.signing.timestamp = SIGNING_TS_NOW + ts_offset
    return enc


def test_core_never_imports_rclpy():
    for path in CORE.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split(".")[0] == "rclpy" for n in names), path


# --- parameters
@pytest.mark.parametrize("field,value", [
    ("connection_url", "http://x"), ("connection_url", "udpin:0.0.0.0:notaport"),
    ("thrust_mode", "throttle"), ("landing_target_frame", "enu"), ("hover_throttle", 1.2),
    ("setpoint_rate_hz", 0.0), ("link_timeout_s", 0.5), ("system_id", 0), ("stream_rate_imu_hz", -1.0),
    ("range_noise_std_m", -0.01), ("frame_prefix", "/uav1"), ("frame_prefix", "uav-1/"),
])
def test_bad_parameters_name_the_parameter(field, value):
    with pytest.raises(ParameterError) as err:
        BridgeParams(**{field: value})
    assert err.value.name == field


def test_default_parameters_valid_and_hover_from_vehicle_model():
    p = BridgeParams()
    assert p.hover_thrust_n == pytest.approx(2.68 * 9.81)


def test_readme_documents_every_parameter():
    from mavros_bridge.core.params import parameter_specs

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    missing = [s.name for s in parameter_specs() if f"`{s.name}`" not in text]
    assert missing == []


def test_config_yaml_lists_every_parameter_with_the_defaults():
    from mavros_bridge.core.params import parameter_specs
    from precland_common.core.params import load_params_file

    path = Path(__file__).resolve().parents[1] / "config" / "mavros_bridge.yaml"
    values = load_params_file(path, "mavros_bridge")  # flat, dotted names (envelope.*)
    defaults = {s.name: s.default for s in parameter_specs()}
    assert set(values) == set(defaults)
    for name, default in defaults.items():
        expected = pytest.approx(default) if isinstance(default, float) else default
        assert values[name] == expected, name


# --- time sync
def test_offset_is_the_minimum_delay_sample():
    est = OffsetEstimator(drift_allowance=0.0)
    true_offset = 1000.0
    delays = [0.004, 0.001, 0.010, 0.0015, 0.020] * 4
    accepted = [est.update(0.1 * i, 0.1 * i + true_offset + d) for i, d in enumerate(delays)]
    assert not any(accepted[:10])  # nothing before the first vote (1 s) confirmed the FCU clock
    assert all(accepted[10:])
    assert est.offset_s == pytest.approx(true_offset + 0.001)


def test_offset_follows_drift_and_a_reboot():
    est = OffsetEstimator(drift_allowance=1e-3)
    # FCU clock runs 1e-4 slow: offset grows 1e-4 s per s; every sample has 1 ms delay.
    for k in range(1001):
        t_ros = 10.0 + k * 0.1
        est.update((t_ros - 10.0) * (1 - 1e-4) + 5.0, t_ros + 0.001)
    expected = 100.0 + 10.0 - (100.0 * (1 - 1e-4) + 5.0) + 0.001
    assert est.offset_s == pytest.approx(expected, abs=2e-4)
    assert est.corrections == 0
    # FCU rebooted (its time restarts at 0.5 s): refused at first, taken after one vote window.
    assert not est.update(0.5, 200.0)
    accepted = [est.update(0.5 + 0.01 * k, 200.0 + 0.01 * k) for k in range(1, 300)]
    assert est.corrections >= 1 and est.offset_s == pytest.approx(199.5, abs=1e-3)
    assert all(accepted[150:])


def test_fcu_clock_separates_boot_and_unix_time_bases():
    clock = FcuClock(drift_allowance=0.0)
    assert clock.to_ros(12.0) is None and clock.boot_time_of(1000.0) is None  # nothing confirmed yet
    unix = 1.7e9
    for k in range(12):  # boot time 2 ms behind ROS time + 1000 s; UNIX time 3 ms behind ROS time
        clock.observe(12.0 + 0.1 * k, 1012.002 + 0.1 * k)
        clock.observe(unix + 0.1 * k, 1012.003 + 0.1 * k)
    assert clock.confirmed(12.0) and clock.confirmed(unix)
    assert clock.to_ros(12.0) == pytest.approx(1012.002) and clock.to_ros(unix) == pytest.approx(1012.003)
    assert clock.observe(13.3, 1013.301)  # 1 ms faster: the new minimum, the boot base only
    assert clock.to_ros(13.0) == pytest.approx(1013.001) and clock.to_ros(unix) == pytest.approx(1012.003)
    assert clock.boot_time_of(1013.5) == pytest.approx(13.499)


# --- telemetry
def make_assembler():
    return TelemetryAssembler(telemetry_timeout_s=0.5, range_field_of_view_rad=0.05)


def test_odometry_from_attitude_and_local_position():
    enc, tel = fcu_encoder(), make_assembler()
    roll, pitch, yaw = 0.1, -0.2, 0.3  # NED/FRD Euler angles
    q_NF = quat_from_euler(roll, pitch, yaw)
    assert tel.handle(enc.local_position_ned_encode(1000, 3.0, 1.0, -2.0, 1.0, 0.5, -0.2)) is None
    s = tel.handle(enc.attitude_quaternion_encode(1010, *frames.quat_wxyz_from_xyzw(q_NF), 0.1, 0.2, 0.3))
    assert isinstance(s, OdomSample)
    assert s.t_fcu_s == pytest.approx(1.010)
    assert np.allclose(s.p_W_m, [1.0, 3.0, 2.0])
    assert np.allclose(euler_from_quat(s.q_WB_xyzw), [roll, -pitch, math.pi / 2 - yaw])
    assert np.allclose(s.w_B_radps, [0.1, -0.2, -0.3])
    # Body velocity: v_B = R_WB^T v_W with v_W = (0.5, 1.0, 0.2) ENU; FRD view must agree.
    r_nf = rotation_from_quat(q_NF)
    v_frd = r_nf.T @ np.array([1.0, 0.5, -0.2])
    assert np.allclose(s.v_B_mps, frames.flu_from_frd(v_frd))
    assert np.allclose(s.v_W_mps, [0.5, 1.0, 0.2])


def test_attitude_euler_fallback_and_dedup():
    enc, tel = fcu_encoder(), make_assembler()
    tel.handle(enc.local_position_ned_encode(1000, 0, 0, -1, 0, 0, 0))
    s = tel.handle(enc.attitude_encode(1000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert isinstance(s, OdomSample)
    assert np.allclose(euler_from_quat(s.q_WB_xyzw), [0, 0, math.pi / 2])
    assert isinstance(tel.handle(enc.attitude_quaternion_encode(1005, 1, 0, 0, 0, 0, 0, 0)), OdomSample)
    assert tel.handle(enc.attitude_encode(1010, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) is None  # quaternion wins


def test_odometry_needs_recent_position_and_valid_attitude():
    enc, tel = fcu_encoder(), make_assembler()
    assert tel.handle(enc.attitude_quaternion_encode(1000, 1, 0, 0, 0, 0, 0, 0)) is None  # no position yet
    tel.handle(enc.local_position_ned_encode(1000, 0, 0, -1, 0, 0, 0))
    assert tel.handle(enc.attitude_quaternion_encode(1600, 1, 0, 0, 0, 0, 0, 0)) is None
    assert tel.rejected["position_stale"] == 1
    tel.handle(enc.local_position_ned_encode(1600, 0, 0, -1, 0, 0, 0))
    assert tel.handle(enc.attitude_quaternion_encode(1600, float("nan"), 0, 0, 0, 0, 0, 0)) is None
    assert tel.handle(enc.attitude_quaternion_encode(1600, 0.5, 0, 0, 0, 0, 0, 0)) is None
    assert tel.rejected["attitude_not_finite"] == 1 and tel.rejected["attitude_not_unit"] == 1
    assert tel.handle(enc.local_position_ned_encode(1700, float("inf"), 0, 0, 0, 0, 0)) is None
    assert tel.rejected["position_not_finite"] == 1


def test_imu_at_rest_reads_plus_g_in_flu():
    enc, tel = fcu_encoder(), make_assembler()
    s = tel.handle(enc.highres_imu_encode(2_000_000, 0.1, 0.2, -9.81, 0.01, 0.02, 0.03,
                                          0, 0, 0, 0, 0, 0, 0, 0x3F))
    assert isinstance(s, ImuSample) and s.t_fcu_s == pytest.approx(2.0)
    assert np.allclose(s.f_B_mps2, [0.1, -0.2, 9.81]) and np.allclose(s.w_B_radps, [0.01, -0.02, -0.03])
    assert s.q_WB_xyzw is None
    # SCALED_IMU (mg, mrad/s) ignored while HIGHRES_IMU streams, used otherwise.
    assert tel.handle(enc.scaled_imu_encode(2100, 0, 0, -1000, 0, 0, 0, 0, 0, 0)) is None
    s2 = tel.handle(enc.scaled_imu_encode(9000, 0, 0, -1000, 100, 0, 0, 0, 0, 0))
    assert np.allclose(s2.f_B_mps2, [0, 0, 9.81]) and np.allclose(s2.w_B_radps, [0.1, 0, 0])


def test_distance_sensor_down_only_cm_to_m():
    enc, tel = fcu_encoder(), make_assembler()
    s = tel.handle(enc.distance_sensor_encode(501, 10, 1200, 153, 0, 0, 25, 0))
    assert isinstance(s, RangeSample)
    limits = (s.range_m, s.min_range_m, s.max_range_m, s.field_of_view_rad)
    assert limits == pytest.approx((1.53, 0.1, 12.0, 0.05))
    assert tel.handle(enc.distance_sensor_encode(502, 10, 1200, 153, 0, 0, 0, 0)) is None  # forward
    # Like the simulator's lidar: saturates at the minimum, +inf beyond the maximum (REP 117).
    assert tel.handle(enc.distance_sensor_encode(503, 10, 1200, 5, 0, 0, 25, 0)).range_m == pytest.approx(0.1)
    assert tel.handle(enc.distance_sensor_encode(504, 10, 1200, 1300, 0, 0, 25, 0)).range_m == math.inf
    assert tel.handle(enc.distance_sensor_encode(505, 10, 1200, 65535, 0, 0, 25, 0)) is None  # unknown
    assert tel.handle(enc.distance_sensor_encode(506, 10, 10, 10, 0, 0, 25, 0)) is None  # bad limits
    assert tel.rejected["range_invalid"] == 2
    s = tel.handle(enc.distance_sensor_encode(507, 10, 1200, 153, 0, 0, 25, 0, horizontal_fov=0.04))
    assert s.field_of_view_rad == pytest.approx(0.04)


def test_valid_frames_with_hostile_values_never_raise_and_never_give_non_finite_samples():
    rng = np.random.default_rng(11)
    enc, tel = fcu_encoder(), make_assembler()
    specials = [float("nan"), float("inf"), -float("inf"), 0.0, 1e38, -1e38]

    def f():
        return specials[rng.integers(len(specials))] if rng.random() < 0.3 else float(rng.normal() * 10)

    def u(bits):
        return int(rng.integers(0, 2**bits))

    decoder = mavlink.MAVLink(None)
    for _ in range(3000):
        kind = rng.integers(6)
        if kind == 0:
            m = enc.attitude_quaternion_encode(u(32), f(), f(), f(), f(), f(), f(), f())
        elif kind == 1:
            m = enc.attitude_encode(u(32), f(), f(), f(), f(), f(), f())
        elif kind == 2:
            m = enc.local_position_ned_encode(u(32), f(), f(), f(), f(), f(), f())
        elif kind == 3:
            m = enc.highres_imu_encode(u(63), *[f() for _ in range(13)], u(16))
        elif kind == 4:
            m = enc.scaled_imu_encode(u(32), *[int(rng.integers(-32768, 32768)) for _ in range(9)])
        else:
            orientation = int(rng.choice([25, 0, 24]))
            m = enc.distance_sensor_encode(u(32), u(16), u(16), u(16), u(8), u(8), orientation, u(8),
                                           horizontal_fov=f())
        sample = tel.handle(decoder.decode(bytearray(m.pack(enc))))  # through the wire format
        if sample is not None:
            values = [v for k, v in vars(sample).items() if v is not None and k != "range_m"]
            assert not math.isnan(getattr(sample, "range_m", 0.0))  # +inf is REP 117's "no return"
            assert all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in values), sample
    assert sum(tel.rejected.values()) > 100


# --- commands
def test_normalized_thrust_through_hover_point_and_clamped():
    assert commands.normalized_thrust(26.29, 26.29, 0.42) == pytest.approx(0.42)
    assert commands.normalized_thrust(2 * 26.29, 26.29, 0.42) == pytest.approx(0.84)
    assert commands.normalized_thrust(100.0, 26.29, 0.42) == 1.0
    assert commands.normalized_thrust(0.0, 26.29, 0.42) == 0.0


def test_climb_rate_thrust_matches_arducopter_mapping():
    # 1 m below the setpoint, gain 1/s -> climb 1 m/s of WPNAV_SPEED_UP 2.5 -> 0.5 + 0.2.
    assert commands.climb_rate_thrust(3.0, 2.0, 1.0, 2.5, 1.5) == pytest.approx(0.7)
    assert commands.climb_rate_thrust(2.0, 3.0, 1.0, 2.5, 1.5) == pytest.approx(0.5 - 0.5 / 1.5)
    assert commands.climb_rate_thrust(2.0, 2.0, 1.0, 2.5, 1.5) == pytest.approx(0.5)
    assert commands.climb_rate_thrust(100.0, 0.0, 1.0, 2.5, 1.5) == pytest.approx(1.0)
    assert commands.climb_rate_thrust(-100.0, 0.0, 1.0, 2.5, 1.5) == pytest.approx(0.0)


def test_attitude_target_quaternion_in_ned_frd():
    # Level, nose east (ENU yaw 0) = NED yaw +90 deg; 10 deg roll right (FLU roll +0.17) stays roll.
    q_WB = quat_from_euler(0.17, 0.0, 0.0)
    t = commands.attitude_target(q_WB, 0.5)
    q_NF = frames.quat_xyzw_from_wxyz(t.q_wxyz)
    assert np.allclose(euler_from_quat(q_NF), [0.17, 0.0, math.pi / 2])
    assert t.type_mask == 7 and t.q_wxyz[0] > 0 and abs(np.linalg.norm(t.q_wxyz) - 1) < 1e-12


def test_setpoint_stream_stops_on_stale_inputs():
    st = commands.SetpointStream(0.2, 26.29, 0.5, 1.0, 2.5, 2.5)
    assert st.decide("normalized", 0.0).reason == "setpoint_stale"
    st.set_setpoint([0, 0, 0, 1], 2.0, 0.0)
    assert st.decide("normalized", 0.1).reason == "thrust_stale"
    st.set_thrust(26.29, 0.05)
    d = st.decide("normalized", 0.1)
    assert d.reason == "ok" and d.target.thrust == pytest.approx(0.5)
    assert st.decide("normalized", 0.21).reason == "setpoint_stale"
    assert st.decide("climb_rate", 0.1).reason == "altitude_stale"
    st.set_altitude(1.0, 0.1)
    assert st.decide("climb_rate", 0.15).target.thrust == pytest.approx(0.5 + 0.5 / 2.5)


def test_auto_modes_follow_the_autopilot():
    assert commands.resolve_thrust_mode("auto", "px4") == "normalized"
    assert commands.resolve_thrust_mode("auto", "ardupilot") == "climb_rate"
    assert commands.resolve_thrust_mode("normalized", "ardupilot") == "normalized"
    assert commands.resolve_landing_target_frame("auto", "px4") == "local_ned"
    assert commands.resolve_landing_target_frame("auto", "ardupilot") == "body_frd"


def test_landing_target_body_frd_and_local_ned():
    # Vehicle level, nose north (ENU yaw 90 deg); target 1 m north, 0.5 m east, 2 m below.
    q_WB = quat_from_euler(0.0, 0.0, math.pi / 2)
    r_W = np.array([0.5, 1.0, -2.0])
    body = commands.landing_target("body_frd", r_W, q_WB)
    assert body.frame == 12
    assert (body.x_m, body.y_m, body.z_m) == pytest.approx((1.0, 0.5, 2.0))
    assert body.distance_m == pytest.approx(math.sqrt(5.25))
    # ArduPilot rebuilds the line of sight as (-tan(angle_y), tan(angle_x), 1) * z.
    los = np.array([-math.tan(body.angle_y_rad), math.tan(body.angle_x_rad), 1.0]) * body.z_m
    assert np.allclose(los, [1.0, 0.5, 2.0])
    local = commands.landing_target("local_ned", r_W, q_WB, p_vehicle_W_m=[10.0, 20.0, 5.0])
    assert local.frame == 1
    assert (local.x_m, local.y_m, local.z_m) == pytest.approx((21.0, 10.5, -3.0))
    with pytest.raises(ValueError):
        commands.landing_target("local_ned", r_W, q_WB)


# --- FCU state, modes, commands
def heartbeat(enc, autopilot=mavlink.MAV_AUTOPILOT_PX4, armed=False, custom_mode=0, mav_type=2):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    msg = enc.heartbeat_encode(mav_type, autopilot, base, custom_mode, mavlink.MAV_STATE_ACTIVE)
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(enc)))


def test_fcu_monitor_tracks_heartbeat_and_detects_link_loss():
    mon, enc = FcuMonitor(link_timeout_s=1.5), fcu_encoder()
    gcs = enc.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert not mon.on_heartbeat(mavlink.MAVLink(None).decode(bytearray(gcs.pack(enc))), 0.0)
    assert mon.on_heartbeat(heartbeat(enc, custom_mode=6 << 16), 0.0)  # PX4 OFFBOARD
    s = mon.state
    assert (s.connected, s.autopilot, s.mode, s.armed, s.system_id) == (True, "px4", "OFFBOARD", False, 1)
    assert not mon.on_heartbeat(heartbeat(enc, custom_mode=6 << 16), 1.0)  # nothing changed
    assert mon.on_heartbeat(heartbeat(enc, armed=True, custom_mode=6 << 16), 1.0)
    assert not mon.update(2.5)
    assert mon.update(2.51) and not mon.state.connected and mon.state.link_losses == 1
    assert not mon.on_heartbeat(heartbeat(fcu_encoder(system_id=7)), 3.0)  # other system ignored
    assert mon.on_heartbeat(heartbeat(enc, armed=True), 3.0) and mon.state.connected


def test_mode_commands_px4_and_arducopter():
    assert mode_command("px4", 2, "OFFBOARD")[1:] == (6.0, 0.0)
    assert mode_command("px4", 2, "PRECLAND")[1:] == (4.0, 9.0)
    assert mode_command("ardupilot", 2, "GUIDED_NOGPS") == (1.0, 20.0, 0.0)
    assert mode_command("ardupilot", 2, "LAND")[1] == 9.0
    with pytest.raises(KeyError):
        mode_command("ardupilot", 2, "OFFBOARD")
    enc = fcu_encoder()
    assert mode_name(heartbeat(enc, custom_mode=(4 << 16) | (9 << 24))) == "PRECLAND"
    assert mode_name(heartbeat(enc, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=20)) == \
        "GUIDED_NOGPS"


def test_command_tracker_ack_in_progress_and_timeout():
    tr, results = CommandTracker(), []
    enc = fcu_encoder()
    tr.start(400, 0.0, 2.0, results.append)
    assert tr.on_ack(enc.command_ack_encode(400, mavlink.MAV_RESULT_IN_PROGRESS))
    assert results == []
    assert not tr.on_ack(enc.command_ack_encode(176, 0))
    assert tr.on_ack(enc.command_ack_encode(400, mavlink.MAV_RESULT_DENIED))
    assert results == [mavlink.MAV_RESULT_DENIED]
    tr.start(176, 10.0, 2.0, results.append)
    tr.expire(11.9)
    assert len(results) == 1
    tr.expire(12.0)
    assert results[-1] == ACK_TIMEOUT


# --- link robustness and signing
def link_pair_free():
    return MavlinkLink("udpin:127.0.0.1:0", 1, 191)


def telemetry_bytes(enc, n=5) -> bytes:
    return b"".join(enc.attitude_quaternion_encode(i, 1, 0, 0, 0, 0, 0, 0).pack(enc) for i in range(n))


def test_link_survives_fuzzed_truncated_and_bad_crc_bytes():
    link, enc = link_pair_free(), fcu_encoder()
    rng = np.random.default_rng(1)
    try:
        good = telemetry_bytes(enc, 1)
        flipped = bytearray(good)
        flipped[-1] ^= 0xFF  # CRC byte
        assert link.feed(bytes(flipped)) == []
        assert link.stats["bad_data"] == 1
        for _ in range(2000):
            kind = rng.integers(3)
            if kind == 0:
                chunk = rng.bytes(int(rng.integers(1, 300)))
            elif kind == 1:
                chunk = good[: int(rng.integers(1, len(good)))]
            else:
                chunk = bytearray(good)
                chunk[int(rng.integers(len(chunk)))] = int(rng.integers(256))
                chunk = bytes(chunk)
            link.feed(chunk)  # must never raise
        # Flush whatever partial frame the garbage left, then valid frames decode again.
        link.feed(b"\x00" * 300)
        msgs = link.feed(telemetry_bytes(enc, 5))
        assert [m.get_type() for m in msgs][-3:] == ["ATTITUDE_QUATERNION"] * 3
        assert link.stats["bad_data"] > 100
    finally:
        link.close()


def test_signing_accepts_signed_and_rejects_unsigned_and_wrong_key():
    link = link_pair_free()
    try:
        link.enable_signing(KEY, link_id=1, accept_unsigned=False, now_unix_s=NOW_UNIX_S)
        assert len(link.feed(telemetry_bytes(fcu_encoder(KEY), 3))) == 3
        assert link.feed(telemetry_bytes(fcu_encoder(None), 3)) == []
        old = fcu_encoder(KEY, ts_offset=-10**7)  # 100 s behind ours: a replay
        assert link.feed(telemetry_bytes(old, 1)) == []
        wrong = hashlib.sha256(b"other").digest()
        assert link.feed(telemetry_bytes(fcu_encoder(wrong), 3)) == []
        assert link.stats["bad_signature"] == 7
        # Our own output is signed: a receiver with the key accepts it.
        out = link.mav.heartbeat_encode(18, 8, 0, 0, 4).pack(link.mav)
        assert out[2] & mavlink.MAVLINK_IFLAG_SIGNED
    finally:
        link.close()


def test_signing_accept_unsigned_still_refuses_wrong_signatures():
    link = link_pair_free()
    try:
        link.enable_signing(KEY, link_id=1, accept_unsigned=True, now_unix_s=NOW_UNIX_S)
        assert len(link.feed(telemetry_bytes(fcu_encoder(None), 2))) == 2
        assert link.feed(telemetry_bytes(fcu_encoder(hashlib.sha256(b"other").digest()), 2)) == []
        assert len(link.feed(telemetry_bytes(fcu_encoder(KEY), 2))) == 2
    finally:
        link.close()


def test_a_forged_frame_far_ahead_in_time_cannot_blind_the_signed_link():
    """pymavlink records a stream's timestamp before checking the signature: one forged frame on
    the FCU's link id, 1e4 s ahead, made every genuine frame after it a refused replay."""
    link = link_pair_free()
    try:
        link.enable_signing(KEY, link_id=1, accept_unsigned=False, now_unix_s=NOW_UNIX_S)
        assert len(link.feed(telemetry_bytes(fcu_encoder(KEY), 2))) == 2
        forged = fcu_encoder(hashlib.sha256(b"other").digest(), ts_offset=10**9)
        assert link.feed(telemetry_bytes(forged, 1)) == []
        assert len(link.feed(telemetry_bytes(fcu_encoder(KEY, ts_offset=10), 3))) == 3
        assert link.stats["bad_signature"] == 1
    finally:
        link.close()


def test_tcp_transport_both_ways():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    fcu = MavlinkLink(f"tcpin:127.0.0.1:{port}", 1, 1)
    bridge = MavlinkLink(f"tcp:127.0.0.1:{port}", 1, 191)
    try:
        got_fcu, got_bridge = [], []
        deadline = time.monotonic() + 5.0
        while (not got_fcu or not got_bridge) and time.monotonic() < deadline:
            bridge.send_heartbeat()
            got_fcu += fcu.read()  # tcpin accepts the connection on its first read
            fcu.send(fcu.mav.heartbeat_encode(2, 12, 0, 0, 3))
            got_bridge += bridge.read()
            time.sleep(0.01)  # real sockets: give the kernel a moment
        assert any(m.get_type() == "HEARTBEAT" and m.type == 18 for m in got_fcu)
        assert any(m.get_type() == "HEARTBEAT" and m.autopilot == 12 for m in got_bridge)
    finally:
        bridge.close()
        fcu.close()


def test_tcp_link_reconnects_after_the_fcu_restarts(monkeypatch):
    import socket

    from pymavlink import mavutil

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]

    def exchange(fcu, bridge, timeout_s=5.0):
        got = []
        deadline = time.monotonic() + timeout_s
        while not got and time.monotonic() < deadline:
            bridge.send_heartbeat()
            fcu.read()
            fcu.send(fcu.mav.heartbeat_encode(2, 12, 0, 0, 3))
            got += [m for m in bridge.read() if m.get_type() == "HEARTBEAT"]
            time.sleep(0.01)
        return got

    fcu = MavlinkLink(f"tcpin:127.0.0.1:{port}", 1, 1)
    bridge = MavlinkLink(f"tcp:127.0.0.1:{port}", 1, 191)
    try:
        assert exchange(fcu, bridge)
        fcu.close()  # FCU reboots: the connection drops and nothing listens
        slept = []  # pymavlink's reconnect path sleeps (1 s per retry) inside recv()
        with monkeypatch.context() as m:
            m.setattr(mavutil.time, "sleep", lambda s: slept.append(s))
            for _ in range(60):
                bridge.read()  # EOF, then refused reconnects: counted, never raised, spaced out
        assert slept == []  # pymavlink never entered its retry sleep (a count of calls, no clock)
        assert 1 <= bridge.stats["transport_errors"] <= 3
        fcu = MavlinkLink(f"tcpin:127.0.0.1:{port}", 1, 1)
        assert exchange(fcu, bridge)
        assert bridge.fileno() is not None
    finally:
        bridge.close()
        fcu.close()


def test_serial_url_parsing():
    from mavros_bridge.core.link import device_and_baud

    assert device_and_baud("serial:/dev/ttyACM0:57600", 921600) == ("/dev/ttyACM0", 57600)
    assert device_and_baud("serial:/dev/ttyACM0", 921600) == ("/dev/ttyACM0", 921600)
    assert device_and_baud("udpin:0.0.0.0:14540", 921600) == ("udpin:0.0.0.0:14540", 921600)


def test_load_signing_key_formats(tmp_path):
    hex_file = tmp_path / "hex.key"
    hex_file.write_text(KEY.hex() + "\n")
    raw_file = tmp_path / "raw.key"
    raw_file.write_bytes(KEY)
    phrase = tmp_path / "phrase.key"
    phrase.write_text("precision landing\n")
    assert load_signing_key(hex_file) == KEY
    assert load_signing_key(raw_file) == KEY
    assert load_signing_key(phrase) == KEY
    empty = tmp_path / "empty.key"
    empty.write_text("  \n")
    with pytest.raises(ValueError):
        load_signing_key(empty)


# --- issue 16: hostile input (each of these failed before the hardening)
def test_one_future_fcu_time_cannot_shift_the_offset():
    """One message 0.9 s ahead used to pull the lower envelope down 0.9 s for hours."""
    est = OffsetEstimator()
    true_offset = 1000.0
    for k in range(200):  # 2 s of 100 Hz telemetry, 1 ms transport delay
        est.update(5.0 + 0.01 * k, 5.0 + 0.01 * k + true_offset + 0.001)
    assert est.offset_s == pytest.approx(true_offset + 0.001, abs=1e-4)
    assert not est.update(7.0 + 0.9, 7.0 + true_offset + 0.001)  # FCU time 0.9 s ahead: an outlier
    assert est.offset_s == pytest.approx(true_offset + 0.001, abs=1e-4)
    for k in range(1, 10):
        assert est.update(7.0 + 0.01 * k, 7.0 + 0.01 * k + true_offset + 0.001)
    assert est.offset_s == pytest.approx(true_offset + 0.001, abs=1e-4)
    assert est.outliers == 1 and est.corrections == 0


def test_a_small_time_error_moves_the_offset_by_at_most_the_bound_and_is_undone():
    est = OffsetEstimator(outlier_s=0.05, confirm_s=1.0)
    for k in range(100):
        est.update(0.01 * k, 0.01 * k + 1000.001)
    assert est.update(1.0 + 0.04, 1.0 + 1000.001)  # 40 ms ahead: within the bound, taken
    assert est.offset_s == pytest.approx(1000.001 - 0.04, abs=1e-6)
    for k in range(1, 300):  # good samples only: the window minimum lifts the estimate back
        est.update(1.0 + 0.01 * k, 1.0 + 0.01 * k + 1000.001)
    assert est.offset_s == pytest.approx(1000.001, abs=1e-4)


@pytest.mark.parametrize("step_s", [0.5, -0.3, -2.0, 50.0])
def test_a_genuine_fcu_clock_step_is_followed_within_seconds(step_s):
    """FCU time jumps by step_s (ahead > 0, back < 0; -2 s is like a reboot): after at most
    two 1 s vote windows the offset is the new one; until then samples ahead of the old
    offset are refused (never stamped with it)."""
    est = OffsetEstimator()
    rng = np.random.default_rng(2)
    for k in range(250):  # ROS time = FCU time + 50 s, 2 ms delay
        est.update(100.0 + 0.01 * k, 150.002 + 0.01 * k)
    t_step = 152.5
    recovered_at = None
    for k in range(400):  # 4 s after the step; delays 2-12 ms
        t_ros = t_step + 0.01 * k
        accepted = est.update(t_ros - 50.0 + step_s - float(rng.uniform(0.002, 0.012)), t_ros)
        if recovered_at is None and abs(est.offset_s - (50.002 - step_s)) < 0.003:
            recovered_at = t_ros - t_step
        if recovered_at is None and step_s > 0:
            assert not accepted
    assert recovered_at is not None and recovered_at <= 2.0, recovered_at
    assert est.offset_s == pytest.approx(50.002 - step_s, abs=3e-3)


def test_interleaved_hostile_times_never_trigger_a_step():
    """Half the messages with times jumping (also the very first one): after the first vote
    window the offset is right and stays right; good samples are never refused after it."""
    est = OffsetEstimator()
    rng = np.random.default_rng(5)
    for k in range(2000):
        t = 10.0 + 0.005 * k
        if k % 2 == 0:
            jump = float(rng.choice([0.9, 3600.0, -0.5, -10.0, 1e6, 0.2, -0.2]))
            est.update(max(0.0, t + jump), t + 20.001)
        else:
            assert est.update(t, t + 20.001) or t < 11.0
        if t > 11.0:
            assert est.offset_s == pytest.approx(20.001, abs=1e-3), k
    assert est.outliers > 500


def test_telemetry_beyond_float32_or_physical_limits_is_rejected():
    """The bridge used to forward 3e38 positions, rates and IMU readings."""
    enc, tel = fcu_encoder(), make_assembler()
    assert tel.handle(enc.local_position_ned_encode(1000, 3e38, 0.0, 0.0, 0.0, 0.0, 0.0)) is None
    assert tel.rejected["position_implausible"] == 1 and tel.latest_position is None
    tel.handle(enc.local_position_ned_encode(1000, 0.0, 0.0, -1.0, 100.0, 0.0, 0.0))  # 100 m/s
    assert tel.rejected["position_implausible"] == 2 and tel.latest_position is None
    tel.handle(enc.local_position_ned_encode(1000, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
    assert tel.handle(enc.attitude_quaternion_encode(1000, 1, 0, 0, 0, 3e38, 0, 0)) is None
    assert tel.handle(enc.attitude_encode(1000, 0.0, 0.0, 1e30, 0.0, 0.0, 0.0)) is None
    assert tel.rejected["attitude_implausible"] == 2
    assert tel.handle(enc.highres_imu_encode(2_000_000, 3e38, 0, -9.81, 0, 0, 0,
                                             0, 0, 0, 0, 0, 0, 0, 0x3F)) is None
    assert tel.handle(enc.highres_imu_encode(2_000_000, 0, 0, -9.81, 0, 3e38, 0,
                                             0, 0, 0, 0, 0, 0, 0, 0x3F)) is None
    assert tel.rejected["imu_implausible"] == 2
    # SCALED_IMU at its int16 limits: 32.8 g is beyond any flight (default bound 160 m/s^2).
    assert tel.handle(enc.scaled_imu_encode(9000, 32767, 0, 0, 0, 0, 0, 0, 0, 0)) is None
    assert tel.rejected["imu_implausible"] == 3
    # Range: beyond the plausible maximum -> rejected; a 3e38 field of view -> the parameter's.
    assert tel.handle(enc.distance_sensor_encode(500, 10, 60000, 50000, 0, 0, 25, 0)) is None
    assert tel.rejected["range_implausible"] == 1
    s = tel.handle(enc.distance_sensor_encode(500, 10, 1200, 153, 0, 0, 25, 0, horizontal_fov=3e38))
    assert s.field_of_view_rad == pytest.approx(0.05)
    # Good values still pass.
    assert isinstance(tel.handle(enc.attitude_quaternion_encode(1010, 1, 0, 0, 0, 0.1, 0, 0)), OdomSample)


def test_heartbeat_from_another_component_of_the_fcu_system_is_ignored():
    """A heartbeat from system 1, component 2 used to take over: telemetry of (1, 1) was dropped."""
    mon = FcuMonitor(link_timeout_s=1.5)  # target system 0 (lock on), component 1
    assert mon.on_heartbeat(heartbeat(fcu_encoder()), 0.0)
    assert (mon.state.system_id, mon.state.component_id) == (1, 1)
    other = mavlink.MAVLink(None, srcSystem=1, srcComponent=2)
    assert not mon.on_heartbeat(heartbeat(other, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA), 0.5)
    assert (mon.state.system_id, mon.state.component_id, mon.state.autopilot) == (1, 1, "px4")
    assert mon.ignored_heartbeats == 1
    # Locked on: system AND component are kept, also across a link loss.
    assert mon.update(2.1) and not mon.state.connected
    assert not mon.on_heartbeat(heartbeat(fcu_encoder(system_id=7)), 2.2)
    assert not mon.on_heartbeat(heartbeat(other), 2.3)
    assert mon.on_heartbeat(heartbeat(fcu_encoder()), 2.4) and mon.state.component_id == 1
    # A configured target: only that system and component, from the start.
    mon = FcuMonitor(1.5, target_system_id=3, target_component_id=1)
    assert not mon.on_heartbeat(heartbeat(fcu_encoder(system_id=1)), 0.0)
    assert not mon.on_heartbeat(heartbeat(mavlink.MAVLink(None, srcSystem=3, srcComponent=2)), 0.0)
    assert mon.on_heartbeat(heartbeat(fcu_encoder(system_id=3)), 0.0)


@pytest.mark.parametrize("r", [[1e39, 0.0, -2.0], [math.inf, 0.0, -2.0], [math.nan, 0.0, -2.0],
                               [3e38, 3e38, -3e38]])  # the last: each fits a float32, the distance not
def test_landing_target_that_cannot_be_encoded_is_refused(r):
    """The last line behind the envelope check of the conversion (which refuses 1e30 already)."""
    with pytest.raises(commands.NotEncodable):
        commands.landing_target("body_frd", r, quat_from_euler(0.0, 0.0, 0.0))
    with pytest.raises(commands.NotEncodable):
        commands.landing_target("local_ned", [0.5, 0.0, -2.0], quat_from_euler(0.0, 0.0, 0.0),
                                p_vehicle_W_m=[r[0] * 2.0, 0.0, 0.0])


@pytest.mark.parametrize("q,thrust", [([math.nan, 0.0, 0.0, 1.0], 0.5), ([0.0, 0.0, 0.0, 1.0], math.nan),
                                      ([math.inf, 0.0, 0.0, 1.0], 0.5)])
def test_attitude_target_refuses_non_finite_and_clamps_thrust(q, thrust):
    with pytest.raises(commands.NotEncodable):
        commands.attitude_target(q, thrust)
    assert commands.attitude_target([0.0, 0.0, 0.0, 1.0], 7.0).thrust == 1.0


def test_link_refuses_to_send_what_pymavlink_cannot_pack():
    """pymavlink raised OverflowError inside the callback (1e39 beyond float32): the node died."""
    link = link_pair_free()
    try:
        bad = commands.LandingTarget(12, 1e39, 0.0, 2.0, 0.0, 0.0, 2.0)
        assert link.send_landing_target(bad, 1000) is False  # must not raise
        assert link.stats["encode_errors"] == 1
    finally:
        link.close()


def test_envelope_and_bounds_are_parameters():
    from mavros_bridge.core.params import build, parameter_specs

    by_name = {s.name: s for s in parameter_specs()}
    for name in ("envelope.max_abs_position_m", "envelope.max_speed_mps", "envelope.max_body_rate_radps",
                 "envelope.min_altitude_m", "envelope.max_altitude_m", "envelope.max_target_distance_m",
                 "max_thrust_n", "telemetry_max_accel_mps2", "telemetry_max_range_m"):
        assert by_name[name].doc.runtime, name
    p = build({"envelope.max_target_distance_m": 30.0})
    assert p.envelope.max_target_distance_m == 30.0
    with pytest.raises(ParameterError) as err:
        build({"envelope.min_altitude_m": 600.0})
    assert err.value.name == "envelope.min_altitude_m"
    with pytest.raises(ParameterError) as err:
        build({"max_thrust_n": 10.0})  # below the hover thrust
    assert err.value.name == "max_thrust_n"
