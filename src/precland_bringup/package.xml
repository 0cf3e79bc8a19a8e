<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>precland_bringup</name>
  <version>0.1.0</version>
  <description>
    The precision-landing system: the start script that runs one simulated landing with
    every node in its own process (landing_run), the in-process closed loop and the
    landing campaign, the rosbag2 recorder, the report (plots and the Table-5 row), and a
    `ros2 run` stand-in for machines without the ros2 CLI.
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>precland_common</exec_depend>
  <exec_depend>precland_interfaces</exec_depend>
  <exec_depend>dob_controller</exec_depend>
  <exec_depend>ir_beacon_tracker</exec_depend>
  <exec_depend>landing_planner</exec_depend>
  <exec_depend>rover_sim</exec_depend>
  <exec_depend>mavros_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-dask-pip</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>

  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
