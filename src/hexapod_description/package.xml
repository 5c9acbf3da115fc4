<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_description</name>
  <version>0.1.0</version>
  <description>Hexapod robot constants, URDF, MJCF robot and terrain scenes.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>mujoco</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <!-- the node toolkit: parameter descriptors, /diagnostics statuses -->
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
