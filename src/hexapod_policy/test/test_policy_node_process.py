"""The installed ``policy_node`` executable: --help, start-up refusals, a wall-clock run."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import threading

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState

from policy_test_support import wait_for
from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES, NUM_JOINTS
from hexapod_policy import testing
from hexapod_policy.config import PARAMETERS
from hexapod_policy.contract import KEY_GAIT_PERIOD, KEY_LAYOUT_VERSION, PolicyContract

EXE = os.path.join(get_package_prefix('hexapod_policy'), 'lib', 'hexapod_policy', 'policy_node')
PARAMS_FILE = os.path.join(get_package_share_directory('hexapod_policy'), 'config', 'policy.yaml')


def run_node(*ros_args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, '--ros-args', *ros_args], capture_output=True, text=True,
                          timeout=timeout)


def test_help_prints_every_parameter_and_exits_zero():
    result = subprocess.run([EXE, '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert result.stdout.startswith('usage: ros2 run hexapod_policy policy_node')
    for name in PARAMETERS.names:
        assert name in result.stdout


def swapped_joints() -> PolicyContract:
    names = list(JOINT_NAMES)
    names[0], names[1] = names[1], names[0]
    return dataclasses.replace(PolicyContract(), joint_names=tuple(names))


REFUSALS = {
    'wrong joint order': (
        testing.with_metadata(testing.slice_copy_model([]), swapped_joints()), [],
        "joint order differs ('hexapod.joint_names'): #0: model 'lf_shoulder' != node "
        "'lf_base'"),
    'wrong input shape': (
        testing.linear_model(np.zeros((NUM_JOINTS, 64))), [],
        "input 'obs' has shape [1, 64], expected [1, 65]"),
    'wrong output name': (
        testing.linear_model(np.zeros((NUM_JOINTS, 65)), output_name='torques'), [],
        "output 'actions' missing"),
    'missing metadata key': (
        testing.with_metadata(testing.slice_copy_model([]), drop=[KEY_GAIT_PERIOD]), [],
        "metadata key 'hexapod.gait_period' missing"),
    'wrong layout version': (
        testing.with_metadata(testing.slice_copy_model([]),
                              overrides={KEY_LAYOUT_VERSION: json.dumps('hexapod-obs-v0')}), [],
        "observation layout version is 'hexapod-obs-v0'"),
    'different default pose': (
        testing.slice_copy_model([], contract=dataclasses.replace(
            PolicyContract(), default_joint_pos=tuple(DEFAULT_JOINT_POS + 0.1))), [],
        "default pose differs ('hexapod.default_joint_pos'): lf_base: model 0.1 != node 0"),
    'node control period differs': (
        testing.slice_copy_model([]), ['-p', 'control_period:=0.01'],
        "control period differs ('hexapod.control_period'): model 0.02 != node 0.01"),
    'bad parameter': (
        testing.slice_copy_model([]), ['-p', 'loop_trigger:=sometimes'],
        "loop_trigger must be one of ['timer', 'joint_states'], got 'sometimes'"),
}


@pytest.mark.parametrize('case', list(REFUSALS))
def test_refuses_to_start_naming_the_mismatch(tmp_path, case):
    model, args, message = REFUSALS[case]
    path = testing.save_model(model, tmp_path / 'policy.onnx')
    result = run_node('-p', f'model_path:={path}', *args)
    assert result.returncode == 2  # ros_spin.EXIT_REFUSED
    assert 'refusing to start' in result.stderr
    assert message in result.stderr, result.stderr


def test_refuses_a_missing_model_file(tmp_path):
    result = run_node('-p', f'model_path:={tmp_path / "absent.onnx"}')
    assert result.returncode == 2
    assert 'policy model not found' in result.stderr and 'absent.onnx' in result.stderr


class SensorPublisher(Node):
    """Wall-clock 100 Hz joint_states + imu/data, and a record of what comes back."""

    def __init__(self, q: np.ndarray) -> None:
        super().__init__('policy_process_test')
        self.q = q
        self.commands: list[np.ndarray] = []
        self.states: list[str] = []
        self.js_pub = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.imu_pub = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self.create_subscription(JointState, 'joint_effort_cmd',
                                 lambda m: self.commands.append(np.array(m.effort)),
                                 QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.create_timer(0.01, self._publish)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.states += [kv.value for s in msg.status if s.name.startswith('policy_node')
                        for kv in s.values if kv.key == 'state']

    def _publish(self) -> None:
        js = JointState()
        js.header.stamp = self.get_clock().now().to_msg()
        js.name = list(JOINT_NAMES)
        js.position = [float(v) for v in self.q]
        js.velocity = [0.0] * NUM_JOINTS
        self.js_pub.publish(js)
        imu = Imu()
        imu.header.stamp = js.header.stamp
        imu.orientation.w = 1.0
        self.imu_pub.publish(imu)


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM], ids=['INT', 'TERM'])
def test_installed_node_runs_on_wall_time_and_stops_cleanly(tmp_path, stop_signal):
    """--params-file with the shipped YAML, autostart, torques out, a signal -> exit 0.

    The sensors come from a Python timer in this process: a 60 ms hiccup of it on a loaded
    host would latch the shipped 3-period stale window to ``safe`` before any torque came,
    so the window is widened here (the stale trip itself is tested in sim time)."""
    offsets = np.linspace(-0.2, 0.2, NUM_JOINTS)
    path = testing.save_model(testing.slice_copy_model(range(9, 27)), tmp_path / 'policy.onnx')
    proc = subprocess.Popen(
        [EXE, '--ros-args', '--params-file', PARAMS_FILE, '-p', f'model_path:={path}',
         '-p', 'autostart:=true', '-p', 'stale_periods:=25.0'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rclpy.init()
    node = SensorPublisher(DEFAULT_JOINT_POS + offsets)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        wait_for(lambda: 'active' in node.states, 'the node to report active', timeout=60)
        wait_for(lambda: any(np.allclose(c, offsets, rtol=1e-5) for c in node.commands[-5:]),
                 'policy torques')
        proc.send_signal(stop_signal)
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode == 0, stderr
        wait_for(lambda: np.all(node.commands[-1] == 0.0), 'the parting zero-torque command')
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()
