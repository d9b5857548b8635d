<?xml version="1.0"?>
<package format="3">
  <name>rospo_estimator</name>
  <version>0.1.0</version>
  <description>Decentralized estimator of an unknown planar load (mass, inertia, CoM, rate, CoM velocity): a core free of ROS, one agent node per robot, the hardware bridge and bag tools.</description>
  <maintainer email="rospo@example.org">rospo developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rospo_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
