"""Frame names of one vehicle, with its ``frame_prefix`` (ROS-free).

Two vehicles in one ROS domain publish into one /tf tree, so every frame of a vehicle carries
its prefix ("uav1/base_link", "uav1/camera_optical"), as robot_state_publisher's frame_prefix
does. The world frame ``map`` is not prefixed: it is the one frame all vehicles share (each
simulated world has its origin at the same place, and a real deployment puts both vehicles'
EKF origins in one map). An empty prefix gives today's names.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from precland_common.core.validation import ParameterError

WORLD = "map"
BODY = "base_link"
CAMERA_OPTICAL = "camera_optical"
LIDAR = "lidar_link"  # x along the downward beam (REP 117: a Range measures along x)
TARGET_RELATIVE = "quad_enu"  # origin at the vehicle, axes of map (ENU): /landing_target/odom's frame
TARGET = "landing_target"
# The rover's platform centre from the simulator's ground truth (x along its heading, z up): a
# name that says it is truth, never an estimate a vehicle could have.
ROVER_TRUTH = "rover_truth"
# The DOB controller's channels [z, roll, pitch, yaw]: /dob/disturbance_estimate's frame_id. Not a
# tf frame (its angular part is per attitude channel, not a body vector): a label for the fields.
DOB_CHANNELS = "dob_channels"

# lidar_link in base_link: at the body origin, x (the beam, REP 117) along body -z. What every
# estimator here assumes of the downward rangefinder (none has a lidar mount parameter).
LIDAR_P_B_M = (0.0, 0.0, 0.0)
LIDAR_Q_BL_XYZW = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))  # +90 deg about body y: x_L = -z_B


def prefix_for_namespace(namespace: str) -> str:
    """The frame_prefix a vehicle in ``namespace`` gets from the start script: '/uav1' -> 'uav1/'."""
    ns = namespace.strip("/")
    return f"{ns}/" if ns else ""


_PREFIX = re.compile(r"([A-Za-z_][A-Za-z0-9_]*/)*")


def normalized_prefix(prefix: str, name: str = "frame_prefix") -> str:
    """'uav1/' from 'uav1' or 'uav1/'; '' stays ''. ParameterError naming ``name`` otherwise."""
    p = prefix.strip()
    if p and not p.endswith("/"):
        p += "/"
    if p.startswith("/") or not _PREFIX.fullmatch(p):
        raise ParameterError(name, f"must be empty or like 'uav1/' (letters, digits, '_', parts ending "
                                   f"in '/', no leading '/'), got {prefix!r}")
    return p


@dataclass(frozen=True)
class FrameNames:
    """The frame ids a vehicle's messages and transforms use (``FrameNames()``: no prefix)."""

    prefix: str = ""
    world: str = WORLD
    body: str = BODY
    camera_optical: str = CAMERA_OPTICAL
    lidar: str = LIDAR
    target_relative: str = TARGET_RELATIVE
    target: str = TARGET
    rover_truth: str = ROVER_TRUTH
    dob_channels: str = DOB_CHANNELS

    @classmethod
    def from_parameter(cls, prefix: str, name: str = "frame_prefix") -> FrameNames:
        p = normalized_prefix(prefix, name)
        return cls(prefix=p, body=p + BODY, camera_optical=p + CAMERA_OPTICAL, lidar=p + LIDAR,
                   target_relative=p + TARGET_RELATIVE, target=p + TARGET, rover_truth=p + ROVER_TRUTH,
                   dob_channels=p + DOB_CHANNELS)


PLAIN = FrameNames()  # no prefix: a default argument for conversions
