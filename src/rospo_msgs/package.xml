<?xml version="1.0"?>
<package format="3">
  <name>rospo_msgs</name>
  <version>0.1.0</version>
  <description>Messages of rospo: the load estimate each robot publishes and the exchange message robots send their graph neighbours.</description>
  <maintainer email="rospo@example.org">rospo developers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
