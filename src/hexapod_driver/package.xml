<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_driver</name>
  <version>0.1.0</version>
  <description>Dynamixel Protocol 2.0 bus driver (dynamixel-sdk) and a wire-protocol emulator.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexapod_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>dynamixel_sdk</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the tests read /diagnostics and set parameters; at run time the node reaches
       both through hexapod_description (params, diagnostics) -->
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>rcl_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
