"""Topic and service names, frames and QoS profiles of the whole package set (DESIGN.md topic table).

One definition that every node imports, so a publisher and its subscribers
can never disagree on a name or on QoS compatibility:

* SENSOR_QOS: measurements from the simulator or the MAVLink bridge
  (best effort, keep last 5, like rclpy's qos_profile_sensor_data). Publishers
  and subscribers of these topics both use it.
* COMMAND_QOS: outputs our nodes compute and another node acts on (reliable,
  keep last 1): a late or repeated command is worse than none.
* STATE_QOS: slow status topics (reliable, transient local, keep last 1) so a
  late `ros2 topic echo` still sees the current state.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from precland_common.core import frames

# Names are relative, so a node started with ``-r __ns:=/uav1`` moves its whole interface under
# /uav1 (/uav1/quad/odom, /uav1/landing_planner/state), as every ROS driver allows; a node in the
# root namespace sees /quad/odom. Absolute only where the ROS convention is one name per domain:
# /diagnostics (the status names carry the node's namespace), /tf and /tf_static (the frame names
# carry the vehicle's frame_prefix) and /clock; each simulated world has its own clock, so the
# start script remaps a namespaced vehicle's /clock to <namespace>/clock (CLOCK_IN_NAMESPACE).


def relative_to(topic: str, namespace: str = "/") -> str:
    """The inverse of rclpy's expand_topic_name for a topic of this interface: "/uav1/quad/odom" ->
    "quad/odom" in /uav1; a global name (/clock, /diagnostics) or one outside the namespace is
    returned as is."""
    prefix = "/" + namespace.strip("/")
    prefix = prefix.rstrip("/") + "/"
    if topic in GLOBAL_NAMES or not topic.startswith(prefix):
        return topic
    name = topic[len(prefix):]
    return CLOCK if name == CLOCK_IN_NAMESPACE else name  # the world's clock, remapped

SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
# For a subscriber that keeps a history of a sensor stream (the tracker's odometry and lidar
# histories, matched to image stamps): the same best effort, a deeper queue, so a busy node
# takes every sample instead of whichever five were last. Not for a node that checks each
# sample's age against its clock (the planner): a backlog would arrive stale.
SENSOR_HISTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# COMMAND_QOS's match with a deep queue, for a subscriber that must take every message of a
# burst: the simulator takes every answer of the tracker, and the planner gets the estimates of frames
# answered together (keep-last-1 would keep whichever came last before its executor ran).
COMMAND_QUEUE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Vehicle (simulator or bridge -> everyone), SENSOR_QOS.
QUAD_ODOM = "quad/odom"  # nav_msgs/Odometry: pose in map (ENU), twist in base_link (FLU)
# The same estimate as the companion computer gets it (MAVLink rate, latency, EKF errors); same
# frames and covariance conventions. The start script remaps the tracker's and planner's
# /quad/odom to it.
QUAD_ODOM_COMPANION = "quad/odom_companion"
# Lockstep: the simulator waits for the tracker's answer to an image once the companion odometry
# it published reaches the image stamp minus this, and the start script makes the tracker hold
# its answer until then (its lockstep_answer_slack_s), so the answer comes at one sim step.
LOCKSTEP_IMAGE_ANSWER_SLACK_NS = 4_000_000
QUAD_IMU = "quad/imu"  # sensor_msgs/Imu
QUAD_RANGE = "quad/range"  # sensor_msgs/Range, downward lidar
CAMERA_IMAGE = "camera/image_raw"  # sensor_msgs/Image, mono8
CAMERA_INFO = "camera/camera_info"  # sensor_msgs/CameraInfo
ROVER_GPS = "rover/gps"  # geometry_msgs/PointStamped, coarse landing-area position (map)
SIM_QUAD_TRUTH = "sim/quad/ground_truth"  # nav_msgs/Odometry, evaluation only
SIM_ROVER_TRUTH = "sim/rover/ground_truth"  # nav_msgs/Odometry, evaluation only
CLOCK = "/clock"  # rosgraph_msgs/Clock (lockstep)
CLOCK_IN_NAMESPACE = "clock"  # where a namespaced world's /clock is remapped to (-r /clock:=clock)

# Computed by our nodes, COMMAND_QOS.
LANDING_TARGET_ODOM = "landing_target/odom"  # nav_msgs/Odometry, target relative to vehicle
LANDING_TARGET_VISIBLE = "landing_target/visible"  # precland_interfaces/TargetVisibility (stamped)
SETPOINT_ATT_ALT = "setpoint/attitude_altitude"  # geometry_msgs/PoseStamped: z + orientation
WRENCH_CMD = "quad/wrench_cmd"  # geometry_msgs/WrenchStamped: force.z = u1, torque = u2..u4
DISTURBANCE_ESTIMATE = "dob/disturbance_estimate"  # geometry_msgs/AccelStamped

# STATE_QOS: std_msgs/String, JSON.
PLANNER_STATE = "landing_planner/state"
CONTROLLER_STATUS = "dob_controller/status"
TRACKER_STATUS = "ir_beacon_tracker/status"  # rejection counts by reason, filter phase
SIM_EVENTS = "sim/events"  # the simulator's touchdowns, crash, lockstep timeouts, rejected inputs

# diagnostic_msgs/DiagnosticArray, 1 Hz per node (the ROS diagnostics convention: rqt_robot_monitor,
# Foxglove, diagnostic_aggregator read it). Reliable, keep last 10, volatile: what diagnostic_updater
# publishes with, so any of those subscribers matches.
DIAGNOSTICS = "/diagnostics"
TF = "/tf"  # tf2_msgs/TFMessage where tf2_msgs is importable (precland_common.ros.frames)
TF_STATIC = "/tf_static"
GLOBAL_NAMES = frozenset({CLOCK, DIAGNOSTICS, TF, TF_STATIC, "/rosout", "/parameter_events"})
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# Services (std_srvs/Trigger) and the planner's lifecycle (lifecycle_msgs).
START_LANDING_SRV = "landing_planner/start_landing"
ABORT_SRV = "landing_planner/abort"
PLANNER_CHANGE_STATE_SRV = "landing_planner/change_state"
PLANNER_GET_STATE_SRV = "landing_planner/get_state"
SIM_RESUME_SRV = "sim/resume"  # std_srvs/Trigger: the lockstep simulator goes on after lockstep_pause_at_s

# Frame ids without a frame_prefix (precland_common.core.frames: a node with frame_prefix
# 'uav1/' uses FrameNames, e.g. 'uav1/base_link'; map is never prefixed).
WORLD_FRAME = frames.WORLD
BODY_FRAME = frames.BODY
CAMERA_OPTICAL_FRAME = frames.CAMERA_OPTICAL
LIDAR_FRAME = frames.LIDAR  # x along the downward beam (REP 117: Range measures along x)
ROVER_TRUTH_FRAME = frames.ROVER_TRUTH  # platform centre, x along the rover's heading, z up (truth)
# /landing_target/odom: header.frame_id = TARGET_RELATIVE_FRAME, a frame whose
# origin is the vehicle and whose axes are those of map (ENU); pose.position
# is p_target - p_vehicle, twist.linear is v_target - v_vehicle (both ENU
# axes, m and m/s), child_frame_id = TARGET_FRAME. twist.angular.z is the rate
# at which the target's own velocity turns (a rover's yaw rate in a turn, rad/s)
# when covariance[35] is below UNKNOWN_VARIANCE; orientation and the other
# angular rates carry UNKNOWN_VARIANCE (not estimated).
TARGET_RELATIVE_FRAME = frames.TARGET_RELATIVE
TARGET_FRAME = frames.TARGET
UNKNOWN_VARIANCE = 1.0e6
