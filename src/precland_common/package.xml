<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>precland_common</name>
  <version>0.1.0</version>
  <description>
    What every package of the precision-landing workspace shares. A ROS-free core
    (rotations and quaternion checks, validation and ParameterError, the parameter
    dataclass builder and documentation specs, gravity, the vehicle model and
    eq. (1) mixing, the pinhole camera model, the vehicle state, stamp arithmetic)
    and a thin ROS part (topic names, frames and QoS, the validated odometry
    conversion, stamp helpers, parameter declaration and validation, the node
    start-up tail, node processes as `ros2 run` starts them).
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>rosgraph_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
