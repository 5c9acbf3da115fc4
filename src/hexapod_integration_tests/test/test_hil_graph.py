"""The robot graph through ``bringup hil``: MuJoCo behind the emulated bus and EBIMU.

Each test starts ``config/hil.yaml`` (hil_sim + driver_node + imu_node + policy_node with
the robot's parameter files; only the two port links differ, per test, with a namespace
of its own) and a probe over real DDS, and checks an end state of docs/design.md §7:
the emulated servos' Torque Enable, Goal Current and Bus Watchdog come from hil_sim's
diagnostics (what the emulator's control table holds). No wall-clock time is asserted;
every wait is a condition with a generous limit.

The nodes run with normal scheduling here (the robot's SCHED_FIFO priorities on a 2-core
test machine would starve the probe and the rest of the suite); ``make sim SIM_ARGS=--hil``
and ``benchmarks/bench_hil.py`` run them with the graph's real-time settings.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pathlib
import signal
import time
import uuid
from typing import Callable, Iterator

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hexapod_bringup.graph import GraphRunner, load_graph
from hexapod_description.diagnostics import Level, values_of
from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS

#: Wall-clock limits of the waits: a loaded 2-core machine starts four processes slowly.
START_S = 90.0
STEP_S = 45.0


class HilProbe(Node):
    """Latest statuses of the graph's nodes, the torso's ground truth, the last command."""

    def __init__(self, namespace: str) -> None:
        super().__init__('hil_probe', namespace=namespace)
        self.prefix = namespace.strip('/') + '/'
        self.status: dict[str, tuple[int, str, dict[str, str]]] = {}
        self.position = np.zeros(3)
        self.last_effort: np.ndarray | None = None
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(Odometry, 'sim/odom', self._on_odom, reliable)
        self.create_subscription(JointState, 'joint_effort_cmd', self._on_effort, reliable)
        self.cmd = self.create_publisher(Twist, 'cmd_vel', reliable)
        self.enable_client = self.create_client(Trigger, 'policy_node/enable')
        self.params_client = self.create_client(SetParameters, 'hil_sim/set_parameters')
        self.lifecycle_client = self.create_client(ChangeState, 'driver_node/change_state')

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.startswith(self.prefix):
                self.status[s.name[len(self.prefix):]] = (
                    int(Level.of(s.level)), s.message, values_of(s))

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self.position = np.array([p.x, p.y, p.z])

    def _on_effort(self, msg: JointState) -> None:
        self.last_effort = np.array(msg.effort)

    def hil(self, key: str) -> str:
        return self.status.get('hil_sim: simulation', (0, '', {}))[2].get(key, '')

    def policy_state(self) -> str:
        return self.status.get('policy_node: policy', (0, '', {}))[1].split(':')[0]

    def level(self, name: str) -> int:
        return self.status.get(name, (-1, '', {}))[0]


@dataclasses.dataclass
class Rig:
    runner: GraphRunner
    probe: HilProbe

    def spin_until(self, done: Callable[[], bool], limit_s: float, what: str,
                   graph_must_live: bool = True) -> None:
        deadline = time.monotonic() + limit_s
        while not done():
            rclpy.spin_once(self.probe, timeout_sec=0.05)
            if graph_must_live:
                reason = self.runner.poll()
                assert reason is None, f'{reason} while waiting for {what}'
            # done() first: one spin of a stalled host may itself outlast the deadline
            assert done() or time.monotonic() < deadline, \
                f'no {what} within {limit_s} s; statuses {self.probe.status}'

    def call(self, client, request, what: str):
        self.spin_until(client.service_is_ready, START_S, f'{what} service')
        future = client.call_async(request)
        self.spin_until(future.done, STEP_S, f'{what} answer')
        return future.result()

    def enable(self) -> None:
        """``policy_node/enable`` as an operator: again while it refuses (inputs not fresh)."""
        deadline = time.monotonic() + START_S
        while True:
            result = self.call(self.probe.enable_client, Trigger.Request(), 'enable')
            if result.success:
                return
            assert time.monotonic() < deadline, f'enable refused: {result.message}'
            again = time.monotonic() + 0.5
            self.spin_until(lambda: time.monotonic() > again, 5.0, 'the next try')

    def set_fault(self, name: str, value: str | bool) -> None:
        if isinstance(value, bool):
            pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        result = self.call(self.probe.params_client, SetParameters.Request(
            parameters=[Parameter(name=f'faults.{name}', value=pv)]), 'set_parameters')
        assert result.results[0].successful, result.results[0].reason

    def armed(self) -> None:
        """Wait until the driver armed all 18 servos and the robot lies limp.

        A configure that failed (the emulated servos answered a ping late on a loaded
        machine: see the README's known issues) is repeated as an operator repeats it,
        with the lifecycle's configure and activate transitions.
        """
        bus = 'driver_node: bus'
        self.spin_until(lambda: self.probe.hil('torque_enabled') == '18'
                        and self.probe.level(bus) == int(Level.OK)
                        or self.probe.status.get(bus, (0, '', {}))[2].get('lifecycle')
                        == 'unconfigured', START_S, 'driver armed or unconfigured')
        for _ in range(3):
            if self.probe.status[bus][2].get('lifecycle') != 'unconfigured':
                break
            for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
                if not self.call(self.probe.lifecycle_client,
                                 ChangeState.Request(transition=Transition(id=transition)),
                                 'driver_node/change_state').success:
                    break  # configure failed again: the next round configures
            self.probe.status.pop(bus)
            self.spin_until(lambda: bus in self.probe.status, STEP_S, 'a driver status')
        self.spin_until(lambda: self.probe.hil('torque_enabled') == '18'
                        and self.probe.level(bus) == int(Level.OK), START_S,
                        'driver armed, bus OK')


@contextlib.contextmanager
def hil_graph(tmp_path: pathlib.Path, driver_required: bool = True) -> Iterator[Rig]:
    namespace = f'/hil_{uuid.uuid4().hex[:8]}'
    dxl, imu = str(tmp_path / 'dxl'), str(tmp_path / 'ebimu')
    # Normal scheduling: the robot's SCHED_FIFO priorities on a 2-core machine would starve
    # the probe (and the rest of the suite) rather than test the graph. The robot's
    # gc=freeze stays (it costs the host nothing).
    graph = load_graph('hil')
    graph = dataclasses.replace(graph, nodes=tuple(
        dataclasses.replace(n, realtime='gc=freeze', required=n.required and (
            driver_required or n.name != 'driver_node'))
        for n in graph.nodes))
    runner = GraphRunner(graph, namespace=namespace, log_dir=tmp_path / 'logs',
                         node_overrides={
                             'hil_sim': {'dxl_link': dxl, 'imu_link': imu,
                                         'diagnostics_period': 0.2},
                             # The emulated servos answer from a Python process, as late as
                             # a loaded host schedules it: the reply timeout and error
                             # window every emulator test uses, and the stale window of
                             # the real-time sim graph tests.
                             # The servos' Bus Watchdog at 500 ms: without real-time
                             # scheduling a driver cycle on this shared host once stalled
                             # 225 ms (hil_sim's wire side saw the gap; CI, 2026-12-16).
                             # Stale windows and the error window at 25 periods (0.5 s),
                             # as the frozen-process test's: at the robot's 3 periods a
                             # policy step 66 ms late behind a busy core sent the driver
                             # safe mid-walk, and hil_sim itself stalls once at the
                             # stand-up (imu/data 213 ms stale; src/hexapod_hil/README.md,
                             # known issues; CI, 2026-12-17).
                             'driver_node': {'port': dxl,
                                             'latency_timer_ms': EMULATED_LATENCY_TIMER_MS,
                                             'bus_error_window': 25, 'bus_watchdog_ms': 500,
                                             'command_timeout_periods': 25},
                             'imu_node': {'port': imu},
                             'policy_node': {'stale_periods': 25.0}})
    rclpy.init()
    probe = HilProbe(namespace)
    try:
        runner.start()
        yield Rig(runner, probe)
    finally:
        runner.stop()
        probe.destroy_node()
        rclpy.try_shutdown()


def test_limp_start_then_enable_stands_the_robot_up_and_it_walks(tmp_path):
    with hil_graph(tmp_path) as rig:
        probe = rig.probe
        rig.armed()
        # Armed at zero current: the robot lies on its belly (home torso height 0.135 m).
        rig.spin_until(lambda: probe.hil('torso_height_m') != '', STEP_S, 'a torso height')
        assert float(probe.hil('torso_height_m')) < 0.06
        rig.enable()
        rig.spin_until(lambda: float(probe.hil('torso_height_m')) > 0.11, STEP_S,
                       'the policy standing the robot up')
        start = probe.position.copy()
        forward = Twist()
        forward.linear.x = 0.1
        walked = time.monotonic() + STEP_S
        while probe.position[0] - start[0] < 0.15:  # 0.15 m forward (yaw 0 at start)
            probe.cmd.publish(forward)
            end = time.monotonic() + 0.1
            rig.spin_until(lambda: time.monotonic() > end, 1.0, 'the next command')
            assert time.monotonic() < walked, f'walked {probe.position - start} in {STEP_S} s'
        assert probe.policy_state() == 'active'
        assert abs(probe.position[1] - start[1]) < 0.1 and probe.position[2] > 0.09
        # The driver times each policy command from the state read it answers (the
        # newest sample before it: the robot's policy steps on its own timer): the
        # figure bench_hil reports.
        bus = probe.status['driver_node: bus'][2]
        assert int(bus['commands_timed']) > 0, bus
        assert 0.0 < float(bus['state_to_goal_ms_p50']) <= float(bus['state_to_goal_ms_max'])
        # What configure and the wait for sensors built is frozen where the loops start.
        logs = rig.runner.log_dir
        assert 'real-time: gc frozen after activate' in (
            logs / 'driver_node.log').read_text()
        assert 'real-time: gc frozen after enable' in (
            logs / 'policy_node.log').read_text()


def test_silent_servo_ends_in_safe_with_torque_off(tmp_path):
    with hil_graph(tmp_path) as rig:
        rig.armed()
        rig.enable()
        rig.spin_until(lambda: rig.probe.policy_state() == 'active', STEP_S, 'policy active')
        rig.set_fault('missing_ids', '7')
        probe = rig.probe
        rig.spin_until(lambda: probe.level('driver_node: bus') == int(Level.ERROR)
                       and 'id 7' in probe.status['driver_node: bus'][1], STEP_S,
                       'driver ERROR naming id 7')
        rig.spin_until(lambda: probe.policy_state() == 'safe', STEP_S, 'policy safe')
        # Every servo that hears the bus is off; the silent one heard nothing since, so its
        # Bus Watchdog expired and zeroed its goal: nothing is left energised (a servo
        # with torque off may keep its last Goal Current; it drives nothing).
        rig.spin_until(lambda: probe.hil('torque_enabled_ids') == '7'
                       and '7' in probe.hil('watchdog_expired_ids').split(',')
                       and probe.hil('energised_ids') == '', STEP_S,
                       'torque off on 17 servos, watchdog stop on id 7')
        assert 'safe' in probe.status['driver_node: bus'][1]


def test_ctrl_c_parts_with_zero_and_torque_off(tmp_path):
    with hil_graph(tmp_path) as rig:
        rig.armed()
        rig.enable()
        probe = rig.probe
        rig.spin_until(lambda: probe.last_effort is not None
                       and np.abs(probe.last_effort).max() > 0.0, STEP_S, 'policy torques')
        # What bringup does on Ctrl-C, in its order, up to hil_sim (stop_last), which stays
        # up to show what the servos were left with.
        pids = rig.runner.pids()
        for name in ('policy_node', 'imu_node', 'driver_node'):
            os.killpg(pids[name], signal.SIGINT)
        stopped = ('policy_node', 'imu_node', 'driver_node')
        rig.spin_until(lambda: not any(rig.runner.alive()[n] for n in stopped),
                       STEP_S, 'the nodes to exit', graph_must_live=False)
        codes = rig.runner.exit_codes()
        assert [codes[n] for n in ('policy_node', 'driver_node')] == [0, 0]
        # The policy waited until its zero was acknowledged by every reader before it
        # exited; this probe's callback may still be behind it (a loaded host).
        rig.spin_until(lambda: probe.last_effort is not None and not np.any(probe.last_effort),
                       STEP_S, 'the parting zero command', graph_must_live=False)
        # Torque Enable 0 is what leaves nothing energised: Goal Current may keep the last
        # command (the driver writes 0 to it before it arms again).
        rig.spin_until(lambda: probe.hil('torque_enabled') == '0', STEP_S,
                       'torque off on every servo', graph_must_live=False)


def test_killed_driver_servos_stop_on_their_bus_watchdog(tmp_path):
    with hil_graph(tmp_path, driver_required=False) as rig:
        rig.armed()
        rig.enable()
        probe = rig.probe
        rig.spin_until(lambda: probe.hil('goal_current_max_abs') not in ('', '0'), STEP_S,
                       'servos driven')
        os.killpg(rig.runner.pids()['driver_node'], signal.SIGKILL)
        rig.spin_until(lambda: len(probe.hil('watchdog_expired_ids').split(',')) == 18
                       and probe.hil('goal_current_max_abs') == '0', STEP_S,
                       'every servo stopped by its watchdog')


def test_imu_unplug_and_replug_ends_in_safe_until_enable(tmp_path):
    with hil_graph(tmp_path) as rig:
        rig.armed()
        rig.enable()
        probe = rig.probe
        imu = 'imu_node: EBIMU-9DOFV5'
        rig.spin_until(lambda: probe.policy_state() == 'active', STEP_S, 'policy active')
        rig.set_fault('imu_unplugged', True)
        rig.spin_until(lambda: probe.level(imu) == int(Level.ERROR)
                       and probe.status[imu][2].get('state') == 'disconnected', STEP_S,
                       'imu_node ERROR, disconnected')
        rig.spin_until(lambda: probe.policy_state() == 'safe', STEP_S, 'policy safe')
        rig.set_fault('imu_unplugged', False)
        rig.spin_until(lambda: probe.status[imu][2].get('state') == 'streaming', STEP_S,
                       'imu_node streaming again')
        # Latched: the stream is back, the policy stays safe until asked.
        rig.spin_until(lambda: probe.level(imu) == int(Level.OK), STEP_S, 'imu OK')
        assert probe.policy_state() == 'safe'
        rig.enable()
        rig.spin_until(lambda: probe.policy_state() == 'active', STEP_S, 'active after enable')
