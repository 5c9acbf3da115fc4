<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_imu</name>
  <version>0.1.0</version>
  <description>EBIMU-9DOFV5 serial IMU parser, node and serial emulator.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexapod_description</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
