<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>precland_interfaces</name>
  <version>0.1.0</version>
  <description>
    The workspace's own message types, where no standard ROS 2 message says it with a stamp:
    precland_interfaces/msg/TargetVisibility, the tracker's per-frame answer on
    /landing_target/visible (the frame's stamp and whether the beacon was in it). The only
    CMake package of the workspace: rosidl generates the type support.
  </description>
  <maintainer email="maintainers@precision-landing.invalid">Precision landing maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
