<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_bringup</name>
  <version>0.1.0</version>
  <description>Starts and supervises the hexapod graph without ros2 launch (sim and robot), keyboard teleop, and the make-sim scenario with its report.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexapod_description</exec_depend>
  <exec_depend>hexapod_sim_bridge</exec_depend>
  <exec_depend>hexapod_policy</exec_depend>
  <exec_depend>hexapod_rtmg</exec_depend>
  <exec_depend>hexapod_driver</exec_depend>
  <exec_depend>hexapod_imu</exec_depend>
  <exec_depend>hexapod_hil</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- launch/*.launch.py on a Jazzy install (not on PyPI: bringup runs the graphs here) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <!-- record: rosbag2-compatible MCAP files (PyPI, pinned in requirements.txt) -->
  <exec_depend>mcap</exec_depend>
  <!-- plot: decodes a recording with the message definitions it carries -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <!-- the recordings read back by a reader that is not ours (requirements-dev.txt) -->
  <test_depend>rosbags</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
