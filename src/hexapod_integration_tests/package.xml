<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexapod_integration_tests</name>
  <version>0.1.0</version>
  <description>Cross-package and whole-graph tests of the hexapod stack: the ROS graph in simulation (baseline and policy), the ros2 run install layout, training against deployment, the documentation. No code of its own is installed.</description>
  <maintainer email="maintainers@hexapod-torque-rl.org">Hexapod torque-RL maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the tests import. hexapod_driver and hexapod_imu, which the layout test finds
       in the ament index, come with hexapod_bringup (its robot graphs start them). -->
  <test_depend>hexapod_bringup</test_depend>
  <test_depend>hexapod_description</test_depend>
  <test_depend>hexapod_driver</test_depend>
  <test_depend>hexapod_hil</test_depend>
  <test_depend>hexapod_imu</test_depend>
  <test_depend>hexapod_policy</test_depend>
  <test_depend>hexapod_rtmg</test_depend>
  <test_depend>hexapod_sim_bridge</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>lifecycle_msgs</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <test_depend>std_srvs</test_depend>
  <test_depend>mujoco</test_depend>
  <test_depend>onnx</test_depend>
  <test_depend>onnxruntime</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- The repository's training/ package (not a ROS package) is found from the test
       folder (test/conftest.py); the tests that need its torch side (torch, rsl-rl-lib,
       tensordict: requirements-train.txt) skip without torch. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
