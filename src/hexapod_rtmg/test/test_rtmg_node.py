"""rtmg_node over real rclpy/DDS, driven by a simulated /clock so nothing depends on load.

Each test starts the node and a probe node in a context of their own, in a namespace of
their own, and steps ``/clock`` in 5 ms increments, waiting after each step until the
node has seen the time and run any timer that fell due.
"""

from __future__ import annotations

import math
import os
import pathlib
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES, TRIPOD_A, TRIPOD_B
from hexapod_rtmg import rtmg_node
from hexapod_rtmg.rtmg_node import RtmgNode, twist_to_command

STEP = 0.005
WAIT = 5.0  # s of wall time allowed for any single DDS round trip (generous on 2 cores)
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)


def _wait_for(predicate, what: str, timeout: float = WAIT) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.0005)


def _twist(vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> Twist:
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
    return msg


class Harness:
    """The node under test, a probe node, a background executor and a simulated clock."""

    def __init__(self, **overrides) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        ns = f'/rtmg_test_{uuid.uuid4().hex[:8]}'
        params = [Parameter('use_sim_time', value=True)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = RtmgNode(context=self.ctx, namespace=ns, parameter_overrides=params)
        self.probe = Node('rtmg_probe', context=self.ctx, namespace=ns)
        self.refs: list[JointState] = []
        self.diags: list[DiagnosticStatus] = []
        self.probe.create_subscription(JointState, 'joint_position_cmd', self.refs.append,
                                       RELIABLE)
        # /diagnostics is shared by every node on the domain: keep this node's statuses
        prefix = f'{ns.strip("/")}/rtmg_node: '
        self.probe.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.diags.extend(s for s in m.status if s.name.startswith(prefix)), 10)
        self.cmd_pub = self.probe.create_publisher(Twist, 'cmd_vel', RELIABLE)
        self.clock_pub = self.probe.create_publisher(Clock, '/clock', 10)
        self.services = {name: self.probe.create_client(Trigger, f'{ns}/rtmg_node/{name}')
                         for name in ('enable', 'stop')}
        # Count the reference timer's finished callbacks: the executor marks a timer
        # called (its next call moves on) before it runs the callback, so "not due any
        # more" alone can be seen while the last reference is still being computed.
        self.ticks = 0
        tick = self.node.tick_timer.callback

        def counted_tick() -> None:
            tick()
            self.ticks += 1
        self.node.tick_timer.callback = counted_tick
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        _wait_for(lambda: self.cmd_pub.get_subscription_count() > 0
                  and self.clock_pub.get_subscription_count() > 0
                  and self.probe.count_publishers('joint_position_cmd') > 0, 'discovery')
        self.t_ns = 0

    def close(self) -> None:
        # The spin thread ends before the context goes: a wait set built on a shut-down
        # context raises in that thread (a PytestUnhandledThreadExceptionWarning).
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        self.probe.destroy_node()
        rclpy.shutdown(context=self.ctx)

    # --- driving ----------------------------------------------------------------------------
    def advance(self, seconds: float, cmd: Twist | None = None) -> None:
        """Step the clock; with ``cmd``, send it every step (as a 200 Hz teleop would)."""
        for _ in range(round(seconds / STEP)):
            if cmd is not None:
                self.send(cmd)
            step_ns = round(STEP * 1e9)
            falls_due = self.node.tick_timer.time_until_next_call() <= step_ns
            ticks = self.ticks
            self.t_ns += step_ns
            self.clock_pub.publish(Clock(clock=TimeMsg(sec=self.t_ns // 10 ** 9,
                                                       nanosec=self.t_ns % 10 ** 9)))
            _wait_for(lambda: self.node.get_clock().now().nanoseconds >= self.t_ns,
                      'the node to see the simulated time')
            if falls_due:
                _wait_for(lambda: self.ticks > ticks, 'the reference timer to run')
        self.settle()

    def send(self, cmd: Twist) -> None:
        """Publish ``cmd`` and wait until the node has handled it (accepted or rejected)."""
        seen = (self.node.rejected, self.node.command_stamp)
        self.cmd_pub.publish(cmd)
        _wait_for(lambda: (self.node.rejected, self.node.command_stamp) != seen,
                  'cmd_vel to arrive')

    def settle(self) -> None:
        """Wait until every reference the node published has reached the probe."""
        _wait_for(lambda: len(self.refs) == self.node.published, 'references to arrive')

    def call(self, name: str) -> Trigger.Response:
        client = self.services[name]
        assert client.wait_for_service(timeout_sec=WAIT)
        future = client.call_async(Trigger.Request())
        _wait_for(future.done, f'~/{name}')
        return future.result()

    def positions(self, start: int = 0) -> np.ndarray:
        return np.array([m.position for m in self.refs[start:]])

    def last_diag(self) -> dict[str, str]:
        _wait_for(lambda: self.diags, 'diagnostics')
        return {kv.key: kv.value for kv in self.diags[-1].values}


@pytest.fixture
def harness(request):
    h = Harness(**getattr(request, 'param', {}))
    yield h
    h.close()


def test_references_arrive_at_50_hz_with_all_joints_in_order(harness):
    harness.advance(1.0)
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                       for m in harness.refs])
    # 50 Hz of simulated time: one reference every 20 ms, 1 s gives 50 of them.
    assert len(harness.refs) == 50
    np.testing.assert_allclose(np.diff(stamps), 0.02, atol=1e-6)
    for msg in harness.refs:
        assert tuple(msg.name) == JOINT_NAMES
        assert len(msg.position) == len(msg.velocity) == 18
    # No cmd_vel ever: the zero command, standing on the default pose.
    np.testing.assert_allclose(harness.positions(), np.tile(DEFAULT_JOINT_POS, (50, 1)),
                               atol=1e-12)


def test_forward_command_walks_a_tripod_gait(harness):
    harness.advance(2.0, cmd=_twist(vx=0.15))
    q = harness.positions().reshape(-1, 6, 3)
    shoulder = q[:, :, 1]
    assert np.ptp(shoulder, axis=0).min() > 0.1  # every leg lifts
    assert np.ptp(q[:, :, 0], axis=0).min() > 0.1  # and strides
    corr = np.corrcoef(shoulder.T)
    for group in (TRIPOD_A, TRIPOD_B):
        for i in group:
            for j in group:
                assert corr[i, j] > 0.9, (i, j, corr[i, j])
    for i in TRIPOD_A:
        for j in TRIPOD_B:
            assert corr[i, j] < -0.5, (i, j, corr[i, j])
    velocities = np.array([m.velocity for m in harness.refs])
    assert np.abs(velocities).max() > 0.5  # feed-forward velocities are filled in


def test_stale_command_settles_to_the_zero_command_pose(harness):
    harness.advance(0.3, cmd=_twist(vx=0.2, wz=0.3))
    assert np.abs(harness.positions()[-5:] - DEFAULT_JOINT_POS).max() > 0.05
    harness.advance(1.0)  # no cmd_vel for 1 s > cmd_timeout (0.5 s)
    last = harness.refs[-1]
    np.testing.assert_allclose(last.position, DEFAULT_JOINT_POS, atol=1e-12)
    np.testing.assert_allclose(last.velocity, 0.0, atol=1e-12)
    diag = harness.last_diag()
    assert diag['command_stale'] == 'true'
    assert float(diag['command_age_s']) > 0.5


def test_nan_twist_is_rejected_counted_and_the_last_good_command_kept(harness):
    harness.advance(0.1, cmd=_twist(vx=0.15))
    bad = _twist(vx=0.1)
    bad.linear.x = math.nan
    harness.send(bad)
    inf = _twist()
    inf.angular.y = math.inf  # unused field, still a malformed message
    harness.send(inf)
    start = len(harness.refs)
    harness.advance(0.3)  # within the 0.5 s timeout of the last good command
    q = harness.positions(start)
    assert np.abs(np.diff(q, axis=0)).max() > 1e-3  # still walking on vx = 0.15
    harness.advance(0.8)  # past a diagnostics period
    diag = harness.last_diag()
    assert diag['rejected_commands'] == '2'
    assert harness.node.rejected == 2
    assert diag['state'] == 'active'


def test_stop_silences_the_node_and_enable_resumes(harness):
    harness.advance(0.2)
    response = harness.call('stop')
    assert response.success
    harness.settle()
    count = len(harness.refs)
    harness.advance(1.2)
    assert len(harness.refs) == count  # safe: nothing is published
    assert harness.last_diag()['state'] == 'safe'
    assert harness.diags[-1].level == DiagnosticStatus.WARN
    assert harness.call('stop').success  # stopping twice is harmless
    response = harness.call('enable')
    assert response.success and 'safe' in response.message
    harness.advance(0.2)
    assert len(harness.refs) - count == 10
    assert harness.call('enable').message == 'already active'


@pytest.mark.parametrize('harness', [{'autostart': False}], indirect=True)
def test_without_autostart_it_waits_in_standby(harness):
    harness.advance(1.2)
    assert harness.refs == []
    assert harness.last_diag()['state'] == 'standby'
    assert harness.call('enable').success
    harness.advance(0.1)
    assert len(harness.refs) == 5


def _installed_executable() -> pathlib.Path:
    prefix = pathlib.Path(rtmg_node.__file__).resolve().parents[4]
    return prefix / 'lib' / 'hexapod_rtmg' / 'rtmg_node'


def test_help_exits_zero_without_starting_ros(capsys):
    assert rtmg_node.main(['rtmg_node', '--help']) == 0
    assert not rclpy.ok()
    text = capsys.readouterr().out
    for name in rtmg_node.PARAMETERS.names:
        assert f'  {name} (' in text
    exe = _installed_executable()
    if exe.exists():
        done = subprocess.run([sys.executable, str(exe), '--help'], capture_output=True,
                              text=True, timeout=60, env=os.environ.copy())
        assert done.returncode == 0, done.stderr
        assert 'usage: ros2 run hexapod_rtmg rtmg_node' in done.stdout


@pytest.mark.parametrize('name, value, match', [
    ('gait_period', -1.0, 'gait_period'),
    ('duty_factor', 1.5, 'duty_factor'),
    ('rate_hz', 0.0, 'rate_hz'),
])
def test_invalid_parameters_refuse_to_start(name, value, match):
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(Exception, match=match):
            RtmgNode(context=ctx, parameter_overrides=[Parameter(name, value=value)])
    finally:
        rclpy.shutdown(context=ctx)


def test_main_returns_an_error_for_a_bad_configuration():
    status = rtmg_node.main(['rtmg_node', '--ros-args', '-p', 'swing_height:=-0.1'])
    assert status == 2
    assert not rclpy.ok()


def test_shipped_config_loads_and_matches_the_declared_defaults():
    config = pathlib.Path(rtmg_node.__file__).resolve().parents[4] / 'share' / \
        'hexapod_rtmg' / 'config' / 'rtmg.yaml'
    if not config.exists():  # running from the source tree
        config = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'rtmg.yaml'
    values = yaml.safe_load(config.read_text())['/**/rtmg_node']['ros__parameters']
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '--params-file', str(config)])
    try:
        plain = RtmgNode(context=ctx, use_global_arguments=False)
        loaded = RtmgNode(context=ctx, namespace='/somewhere')
        assert tuple(values) == rtmg_node.PARAMETERS.names
        assert values == {n: plain.get_parameter(n).value for n in values}
        assert {n: loaded.get_parameter(n).value for n in values} == values
        plain.destroy_node()
        loaded.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_twist_to_command_takes_vx_vy_wz_and_rejects_non_finite():
    np.testing.assert_array_equal(twist_to_command(_twist(0.1, -0.05, 0.3)),
                                  [0.1, -0.05, 0.3])
    for field in ('x', 'y', 'z'):
        for part in ('linear', 'angular'):
            msg = _twist()
            setattr(getattr(msg, part), field, math.nan)
            with pytest.raises(ValueError, match='non-finite'):
                twist_to_command(msg)
