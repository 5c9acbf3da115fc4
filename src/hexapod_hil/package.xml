<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_hil</name>
  <version>0.1.0</version>
  <description>Hardware-in-the-loop simulation: MuJoCo behind the emulated Dynamixel bus and EBIMU serial line, so driver_node and imu_node run with their robot configuration.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexapod_description</exec_depend>
  <exec_depend>hexapod_driver</exec_depend>
  <exec_depend>hexapod_imu</exec_depend>
  <exec_depend>hexapod_sim_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>


  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
