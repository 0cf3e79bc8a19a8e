"""Frame names with a vehicle's frame_prefix, and the rotation-to-quaternion the transforms use."""

import numpy as np
import pytest
from precland_common.core.frames import FrameNames, normalized_prefix
from precland_common.core.rotations import quat_from_rotation, rotation_from_quat
from precland_common.core.validation import ParameterError


def test_no_prefix_gives_the_plain_names():
    f = FrameNames()
    assert (f.world, f.body, f.camera_optical, f.lidar, f.target_relative, f.target, f.rover_truth) == (
        "map", "base_link", "camera_optical", "lidar_link", "quad_enu", "landing_target", "rover_truth")


@pytest.mark.parametrize("given", ["uav1", "uav1/", " uav1/ "])
def test_a_prefix_names_every_vehicle_frame_but_the_shared_map(given):
    f = FrameNames.from_parameter(given)
    assert f.prefix == "uav1/"
    assert f.world == "map"
    assert f.body == "uav1/base_link" and f.camera_optical == "uav1/camera_optical"
    assert f.lidar == "uav1/lidar_link" and f.rover_truth == "uav1/rover_truth"


@pytest.mark.parametrize("bad", ["/uav1", "1uav/", "uav 1", "uav1//", "uav-1"])
def test_a_prefix_tf_would_not_take_is_refused_naming_the_parameter(bad):
    with pytest.raises(ParameterError) as err:
        normalized_prefix(bad)
    assert err.value.name == "frame_prefix"


def test_quaternion_of_a_rotation_inverts_rotation_from_quat_everywhere():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        q = rng.normal(size=4)
        q = q / np.linalg.norm(q) * (1 if q[3] >= 0 else -1)
        assert np.allclose(quat_from_rotation(rotation_from_quat(q)), q, atol=1e-12)
    for R in (np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        assert np.allclose(rotation_from_quat(quat_from_rotation(R)), R, atol=1e-12)  # 180 deg turns
