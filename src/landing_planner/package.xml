<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>landing_planner</name>
  <version>0.1.0</version>
  <description>
    Autonomous landing planner of the precision-landing paper (Section III-B):
    the 10-step landing procedure as an explicit state machine, approach-angle
    altitude scheduling (eq. (26)-(27)) and an improved chatter-free mode, and
    the horizontal position controller that turns the tracked target into
    roll/pitch setpoints, as a lifecycle node.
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
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>lifecycle_msgs</test_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
