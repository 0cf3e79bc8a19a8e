<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mavros_bridge</name>
  <version>0.1.0</version>
  <description>
    MAVLink (pymavlink) bridge between the precision-landing nodes and a real
    PX4 or ArduPilot flight controller: FCU telemetry to /quad/odom, /quad/imu
    and /quad/range (the simulator's topics and conventions), attitude +
    thrust setpoints to SET_ATTITUDE_TARGET, the tracker's target to
    LANDING_TARGET, heartbeat, link-loss detection, arm/mode services,
    optional MAVLink 2 signing, ENU/FLU to NED/FRD conversion.
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>precland_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pymavlink</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
