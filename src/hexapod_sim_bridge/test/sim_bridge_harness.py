"""ROS harness of the sim bridge tests: a private rclpy context and a probe node per test.

Everything runs over real rclpy and DDS on this machine (the workspace conftest sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID). The bridge and the probe
share one single-threaded executor spun by the test itself, so a test is a sequence of
"publish, then spin until the expected message arrived" with no sleeps. The deadline of
``spin_until`` only turns a hang into a failure; no test asserts a wall-clock time.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from hexapod_sim_bridge.sim_bridge_node import SimBridgeNode

COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: Status names of the bridge the harness starts (root namespace, default node name).
DIAGNOSTICS_PREFIX = 'sim_bridge: '


class RosHarness:
    """A context, an executor and a probe node that records what the bridge publishes."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self.probe = self.add(rclpy.create_node('probe', context=self.context))
        self.received: dict[str, list] = defaultdict(list)
        for topic, kind, qos in (('joint_states', JointState, qos_profile_sensor_data),
                                 ('imu/data', Imu, qos_profile_sensor_data),
                                 ('sim/odom', Odometry, 10),
                                 ('/clock', Clock, 10)):
            self.probe.create_subscription(kind, topic, self._recorder(topic), qos)
        # /diagnostics is shared by every node on the domain: keep the bridge's statuses
        # (received['/diagnostics'] holds DiagnosticStatus, not arrays).
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.effort_pub = self.probe.create_publisher(JointState, 'joint_effort_cmd',
                                                      COMMAND_QOS)
        self.position_pub = self.probe.create_publisher(JointState, 'joint_position_cmd',
                                                        COMMAND_QOS)

    def _recorder(self, topic: str) -> Callable:
        return lambda msg: self.received[topic].append(msg)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.received['/diagnostics'].extend(
            s for s in msg.status if s.name.startswith(DIAGNOSTICS_PREFIX))

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def bridge(self, **params) -> SimBridgeNode:
        """Start a sim bridge with the given parameter overrides."""
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        return self.add(SimBridgeNode(context=self.context, parameter_overrides=overrides))

    def spin_until(self, predicate: Callable[[], bool], deadline_s: float = 20.0) -> None:
        """Spin until ``predicate()``; fail (not a timing assertion) if it never holds."""
        end = time.monotonic() + deadline_s
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError('condition not reached before the deadline')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_commands_matched(self) -> None:
        self.spin_until(lambda: self.effort_pub.get_subscription_count() > 0
                        and self.position_pub.get_subscription_count() > 0)

    def call(self, client, request):
        """Call a service and spin until the response."""
        self.spin_until(lambda: client.service_is_ready())
        future = client.call_async(request)
        self.spin_until(future.done)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        for node in reversed(self.nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def stamp_s(msg) -> float:
    """Header stamp (or Clock) in seconds."""
    stamp = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9
