"""NED/FRD <-> ENU/FLU: analytic cases and round trips (positions, velocities, quaternions, rates, yaw)."""

import math

import numpy as np
import pytest
from mavros_bridge.core import frames
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat

T_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
S_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def test_world_vectors_analytic():
    # 3 m north, 1 m east, 2 m below the origin.
    assert np.allclose(frames.enu_from_ned([3.0, 1.0, 2.0]), [1.0, 3.0, -2.0])
    assert np.allclose(frames.ned_from_enu([1.0, 3.0, -2.0]), [3.0, 1.0, 2.0])


def test_body_vectors_analytic():
    # IMU at rest: FRD specific force points up = -z; FLU +z.
    assert np.allclose(frames.flu_from_frd([0.0, 0.0, -9.81]), [0.0, 0.0, 9.81])
    # Roll rate right-wing-down (FRD +x) is FLU +x; yaw rate clockwise (FRD +z) is FLU -z.
    assert np.allclose(frames.flu_from_frd([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])


def test_level_heading_north_is_enu_yaw_90_deg():
    q_WB = frames.quat_enu_flu_from_ned_frd([0.0, 0.0, 0.0, 1.0])  # identity in NED/FRD
    assert np.allclose(euler_from_quat(q_WB), [0.0, 0.0, math.pi / 2], atol=1e-12)


def test_yaw_maps():
    assert frames.yaw_enu_from_ned(0.0) == pytest.approx(math.pi / 2)  # north
    assert frames.yaw_enu_from_ned(math.pi / 2) == pytest.approx(0.0)  # east
    assert frames.yaw_ned_from_enu(math.pi / 2) == pytest.approx(0.0)
    assert frames.yaw_ned_from_enu(-math.pi / 2) == pytest.approx(-math.pi)  # south, wrapped


def test_round_trips_random():
    rng = np.random.default_rng(7)
    for _ in range(200):
        v = rng.normal(size=3) * 10.0
        assert np.allclose(frames.ned_from_enu(frames.enu_from_ned(v)), v)
        assert np.allclose(frames.frd_from_flu(frames.flu_from_frd(v)), v)
        roll, pitch, yaw = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi)
        q_NF = quat_from_euler(roll, pitch, yaw)
        q_WB = frames.quat_enu_flu_from_ned_frd(q_NF)
        # Definition: R_WB = T R_NF S.
        assert np.allclose(rotation_from_quat(q_WB), T_ENU_NED @ rotation_from_quat(q_NF) @ S_FLU_FRD)
        back = frames.quat_ned_frd_from_enu_flu(q_WB)
        assert np.allclose(rotation_from_quat(back), rotation_from_quat(q_NF), atol=1e-12)
        # Euler angle map agrees with the quaternion map.
        assert np.allclose(euler_from_quat(q_WB), frames.euler_flu_from_frd(roll, pitch, yaw), atol=1e-9)
        assert frames.yaw_ned_from_enu(frames.yaw_enu_from_ned(yaw)) == pytest.approx(
            math.remainder(yaw, 2 * math.pi), abs=1e-12)
        # A body vector rotated to the world agrees in both conventions.
        v_frd = rng.normal(size=3)
        assert np.allclose(rotation_from_quat(q_WB) @ frames.flu_from_frd(v_frd),
                           frames.enu_from_ned(rotation_from_quat(q_NF) @ v_frd))


def test_wxyz_order_round_trip():
    q = np.array([0.1, 0.2, 0.3, 0.9])
    assert frames.quat_wxyz_from_xyzw(q) == pytest.approx([0.9, 0.1, 0.2, 0.3])
    assert np.allclose(frames.quat_xyzw_from_wxyz(frames.quat_wxyz_from_xyzw(q)), q)


def test_zero_quaternion_refused():
    with pytest.raises(ValueError):
        frames.quat_enu_flu_from_ned_frd([0.0, 0.0, 0.0, 0.0])
