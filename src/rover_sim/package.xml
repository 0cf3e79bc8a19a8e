<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rover_sim</name>
  <version>0.1.0</version>
  <description>
    Quadcopter (6-DOF rigid body, motors, disturbances, contact) and rover
    (car-like kinematics, landing platform, IR beacon) simulator with the
    vehicle's sensors (ideal and reality profiles), and lockstep /clock. The
    scripts that start the whole loop live in precland_bringup.
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>precland_common</exec_depend>
  <exec_depend>precland_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-opencv</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>tf2_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
