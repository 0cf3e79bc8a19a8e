<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ir_beacon_tracker</name>
  <version>0.1.0</version>
  <description>
    IR beacon detection in a down-looking mono8 camera image (OpenCV), pixel ->
    ray -> relative target position using the vehicle attitude and the lidar
    range, and a Kalman filter of relative position and target velocity with
    chi-square outlier gating, latency-aligned fusion and visibility output.
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>precland_common</exec_depend>
  <exec_depend>precland_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>tf2_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
