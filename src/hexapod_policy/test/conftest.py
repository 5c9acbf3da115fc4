"""Fixtures for the policy_node tests: a fake robot that drives the node in sim time.

The fake robot stands where the sim bridge or the driver + IMU nodes would: over real
rclpy/DDS it publishes ``clock``, ``joint_states``, ``imu/data`` and ``cmd_vel``, and
records every ``joint_effort_cmd``. It runs in lockstep: after each clock tick that
crosses a control period it waits for the node's next control step, so the node
sees exactly one timer tick per control period however loaded the machine is, and the
tests can reason about ages and periods in sim time without asserting wall-clock times.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Iterator, Sequence

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES
from hexapod_policy import testing
from hexapod_policy.policy_node import PolicyNode

from policy_test_support import (  # noqa: F401 (re-exported to the fixtures below)
    CLOCK_NS, CONTROL_NS, LOCKSTEP_TIMEOUT_S, PATIENCE_S, quat_from_rpy, wait_for)


class FakeRobot(Node):
    """Lockstep stand-in for the sim bridge; the test sets what it publishes."""

    def __init__(self) -> None:
        super().__init__('fake_robot')
        self.sim_ns = 0
        self.names: list[str] = list(JOINT_NAMES)
        self.q = DEFAULT_JOINT_POS.copy()
        self.qd = np.zeros(len(JOINT_NAMES))
        self.gyro = np.zeros(3)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.cmd: Sequence[float] | None = None
        self.joint_states_on = True
        self.imu_on = True
        self.last_joint_states_ns: int | None = None
        self.last_imu_ns: int | None = None
        self.commands: list[tuple[int, np.ndarray]] = []
        #: Control steps the node under test has taken (set by the harness).
        self.steps: Callable[[], int] = lambda: 0
        self._seen = 0  # steps taken up to the last control tick
        #: Control ticks at which no command came within LOCKSTEP_TIMEOUT_S (wall).
        self.lockstep_timeouts = 0
        self._jump: int | None = None
        self.diagnostics: list[DiagnosticArray] = []
        self._lock = threading.Lock()
        self._running = False
        self._thread: threading.Thread | None = None
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.js_pub = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.imu_pub = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self.cmd_pub = self.create_publisher(
            Twist, 'cmd_vel', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(
            JointState, 'joint_effort_cmd', self._on_command,
            QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)

    # --- what the test sees ----------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert list(msg.name) == list(JOINT_NAMES)
        with self._lock:
            self.commands.append((stamp, np.array(msg.effort)))

    def efforts_after(self, stamp_ns: int) -> list[tuple[int, np.ndarray]]:
        with self._lock:
            return [c for c in self.commands if c[0] > stamp_ns]

    def latest(self) -> tuple[int, np.ndarray]:
        with self._lock:
            return self.commands[-1]

    # --- what the robot publishes -----------------------------------------------------
    def joint_state_msg(self) -> JointState:
        """A JointState in ``self.names`` order from ``q``/``qd`` (JOINT_NAMES order)."""
        msg = JointState()
        msg.header.stamp = self._stamp()
        msg.name = list(self.names)
        index = [JOINT_NAMES.index(n) if n in JOINT_NAMES else 0 for n in self.names]
        msg.position = [float(self.q[i]) for i in index]
        msg.velocity = [float(self.qd[i]) for i in index]
        return msg

    def imu_msg(self) -> Imu:
        msg = Imu()
        msg.header.stamp = self._stamp()
        msg.header.frame_id = 'imu_link'
        (msg.orientation.w, msg.orientation.x, msg.orientation.y,
         msg.orientation.z) = (float(v) for v in self.quat)
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (
            float(v) for v in self.gyro)
        msg.linear_acceleration.z = 9.81
        msg.linear_acceleration_covariance[0] = -1.0
        return msg

    def _stamp(self):
        return Time(nanoseconds=self.sim_ns).to_msg()

    def jump_to(self, sim_ns: int) -> None:
        """Set the sim clock back (or forward) at the next tick, as a sim reset would."""
        self._jump = sim_ns

    def _tick(self) -> None:
        if self._jump is not None:
            self.sim_ns, self._jump = self._jump, None
        self.sim_ns += CLOCK_NS
        clock = Clock()
        clock.clock = self._stamp()
        self.clock_pub.publish(clock)
        if self.joint_states_on:
            self.js_pub.publish(self.joint_state_msg())
            self.last_joint_states_ns = self.sim_ns
        if self.imu_on:
            self.imu_pub.publish(self.imu_msg())
            self.last_imu_ns = self.sim_ns
        if self.cmd is not None and self.sim_ns % CONTROL_NS == 0:
            msg = Twist()
            msg.linear.x, msg.linear.y, msg.angular.z = (float(v) for v in self.cmd)
            self.cmd_pub.publish(msg)
        if self.sim_ns % CONTROL_NS == 0:
            deadline = time.monotonic() + LOCKSTEP_TIMEOUT_S
            while self.steps() <= self._seen and self._running:
                if time.monotonic() > deadline:
                    self.lockstep_timeouts += 1
                    break
                time.sleep(0.0002)  # the step counter is polled: standby publishes nothing
            self._seen = self.steps()

    def _loop(self) -> None:
        while self._running:
            self._tick()
            time.sleep(0.0005)

    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def advance(self, seconds: float) -> None:
        """Block until sim time has moved on by ``seconds``."""
        target = self.sim_ns + int(round(seconds * 1e9))
        wait_for(lambda: self.sim_ns >= target, f'sim time {target * 1e-9:.2f} s')


class Harness:
    """An executor thread spinning the fake robot and the policy node under test."""

    def __init__(self, tmp_path) -> None:
        self.tmp_path = tmp_path
        self.robot = FakeRobot()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.robot)
        self.node: PolicyNode | None = None
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self.client_node = Node('policy_test_client')
        self.executor.add_node(self.client_node)

    def start_policy(self, model, **params) -> PolicyNode:
        """Save ``model``, start a PolicyNode on it in sim time, start the robot."""
        path = testing.save_model(model, self.tmp_path / 'policy.onnx')
        overrides = [Parameter('use_sim_time', value=True), Parameter('model_path', value=path)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        node = self.node = PolicyNode(parameter_overrides=overrides)
        self.executor.add_node(node)
        wait_for(lambda: self.robot.count_subscribers('/clock') >= 1
                 and self.robot.count_publishers('joint_effort_cmd') >= 1,
                 'the policy node to be discovered')
        self.robot.steps = lambda: node.steps
        self.robot.start()
        wait_for(lambda: node.steps >= 3, 'the first control steps')
        return node

    def call(self, service: str) -> Trigger.Response:
        client = self.client_node.create_client(Trigger, f'policy_node/{service}')
        assert client.wait_for_service(timeout_sec=PATIENCE_S)
        future = client.call_async(Trigger.Request())
        wait_for(future.done, f'the {service} service')
        self.client_node.destroy_client(client)
        return future.result()

    def close(self) -> None:
        self.robot.stop()
        self.executor.shutdown(timeout_sec=5.0)
        self._thread.join(timeout=5.0)
        for node in (self.node, self.robot, self.client_node):
            if node is not None:
                node.destroy_node()


@pytest.fixture(scope='module')
def ros() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def harness(ros, tmp_path) -> Iterator[Harness]:
    h = Harness(tmp_path)
    yield h
    h.close()
