<?xml version="1.0"?>
<package format="3">
  <name>rospo_bringup</name>
  <version>0.1.0</version>
  <description>Launch files, parameters and the platform and graph files of rospo.</description>
  <maintainer email="rospo@example.org">rospo developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rospo_estimator</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
