"""Helpers of the whole-graph tests: a graph on its own, a probe node, policy files."""

from __future__ import annotations

import contextlib
import pathlib
import time
from typing import Callable, Iterator, Sequence

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState

from hexapod_bringup.graph import GraphRunner, load_graph
from hexapod_bringup.scenario import GAIT_CYCLE_S, Recording, Segment
from hexapod_policy.observation import SLICE_JOINT_POS, SLICE_JOINT_VEL, DEFAULT_SPEC
from hexapod_policy.testing import linear_model, save_model


def standing_policy(path: pathlib.Path, kp: float = 20.0, kd: float = 0.5,
                    saturate_joint: int | None = None) -> str:
    """A linear ONNX policy that is a joint PD about the default pose (it stands).

    ``saturate_joint``: that joint instead gets a constant 10 N m, which the node must
    clip to the torque limit (the joint rests on its stop, the robot keeps standing).
    """
    weight = np.zeros((18, 65))
    bias = np.zeros(18)
    for j in range(18):
        weight[j, SLICE_JOINT_POS.start + j] = -kp / DEFAULT_SPEC.joint_pos_scale
        weight[j, SLICE_JOINT_VEL.start + j] = -kd / DEFAULT_SPEC.joint_vel_scale
    if saturate_joint is not None:
        weight[saturate_joint] = 0.0
        bias[saturate_joint] = 10.0
    return save_model(linear_model(weight, bias), path)


class Probe(Node):
    """Records torque commands, joint states and the policy node's diagnostics."""

    def __init__(self) -> None:
        super().__init__('graph_probe')
        self.efforts: list[tuple[float, np.ndarray]] = []
        self.states: list[float] = []
        self.policy_status: list[tuple[float, str]] = []
        # Deep enough for every command of a test: a probe that shares its process with
        # the suite falls behind at times, and a shallow history then overwrites commands
        # the graph did send (a rate assertion would see them as missed).
        reliable = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointState, 'joint_effort_cmd', self._on_effort, reliable)
        self.create_subscription(JointState, 'joint_states', self._on_state,
                                 qos_profile_sensor_data)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_effort(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.efforts.append((stamp, np.array(msg.effort)))

    def _on_state(self, msg: JointState) -> None:
        self.states.append(time.monotonic())

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith(': policy'):
                self.policy_status.append((time.monotonic(), status.message))

    def state(self) -> str:
        return self.policy_status[-1][1].split(':')[0] if self.policy_status else ''


@contextlib.contextmanager
def running_graph(graph: str, node_overrides: dict, log_dir: pathlib.Path,
                  overrides: dict | None = None) -> Iterator[tuple[GraphRunner, Probe]]:
    """Start ``graph`` and a probe; stop both however the test ends."""
    runner = GraphRunner(load_graph(graph), overrides=overrides or {},
                         node_overrides=node_overrides, log_dir=log_dir)
    rclpy.init()
    probe = Probe()
    try:
        runner.start()
        yield runner, probe
    finally:
        runner.stop()
        probe.destroy_node()
        rclpy.try_shutdown()


def spin_until(probe: Probe, runner: GraphRunner, done: Callable[[], bool],
               limit_s: float, what: str) -> None:
    """Spin the probe until ``done()``; fail naming ``what`` after ``limit_s`` wall seconds."""
    deadline = time.monotonic() + limit_s
    while not done():
        rclpy.spin_once(probe, timeout_sec=0.02)
        reason = runner.poll()
        assert reason is None, f'{reason} while waiting for {what}'
        assert time.monotonic() < deadline, \
            f'no {what} within {limit_s} s; last policy statuses: ' \
            f'{[m for _t, m in probe.policy_status[-5:]]}'


def speeds_as_sent(rec: Recording, profile: Sequence[Segment]) -> list[np.ndarray]:
    """Per segment, the mean measured (vx, vy, wz) over the samples during which the
    operator had sent that segment's command, from two gait cycles after it first did
    (as ``segment_speeds`` skips them after the profile's own switch)."""
    t, cmd, vel = np.array(rec.t), np.array(rec.cmd), np.array(rec.vel)[:, :3]
    out = []
    for segment in profile:
        sent = np.all(np.isclose(cmd, (segment.vx, segment.vy, segment.wz)), axis=1)
        assert sent.any(), f'the operator never sent {segment.name}'
        window = sent & (t >= t[np.argmax(sent)] + 2.0 * GAIT_CYCLE_S)
        assert window.sum() > 50, f'{segment.name}: {window.sum()} samples'
        out.append(vel[window].mean(axis=0))
    return out
