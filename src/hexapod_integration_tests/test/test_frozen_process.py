"""A frozen process never leaves torque on (issue 12, defence in depth).

The robot graph's driver_node, imu_node and policy_node run against the Dynamixel and
EBIMU emulators on ptys. The policy commands a constant torque; then:

* the policy is frozen (SIGSTOP, as a process stuck in a DDS call or a debugger is): the
  driver finds ``joint_effort_cmd`` stale, damps, turns every servo's torque off and stays
  ``safe`` after the policy wakes up and commands again (leaving ``safe`` takes
  ``~/torque true``);
* the driver is frozen: no instruction reaches the servos and their own Bus Watchdog
  zeroes every Goal Current (the present current follows).

The driver's stale window is the robot's (``command_timeout_periods`` 3). The policy's
stale window is widened, so that a loaded machine does not send the policy to ``safe``
before the freeze this test is about, and the servos' Bus Watchdog is 500 ms as in the
HIL tests: without real-time scheduling a driver cycle on a shared test host once
stalled 225 ms, and a 100 ms watchdog then zeroes the servos before the freeze. End
states are asserted; how long each took is in the failure message, not asserted.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Callable

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from hexapod_bringup.graph import GraphRunner, parse_graph
from hexapod_description.diagnostics import DIAGNOSTICS_TOPIC, values_of
from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator
from hexapod_imu.emulator import EbimuEmulator
from hexapod_policy import testing

IDS = range(1, 19)
LIMIT_S = 60.0  # wall seconds for any one stage on a loaded 2-core machine
TORQUE_NM = 0.3


class DriverProbe(Node):
    """The driver's bus status, the policy's state, ``~/torque`` and ``~/enable``."""

    def __init__(self, namespace: str) -> None:
        super().__init__('frozen_probe', namespace=namespace)
        self.bus: dict[str, str] = {}
        self.policy: dict[str, str] = {}
        self._prefix = namespace.strip('/')
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag, 50)
        self.torque = self.create_client(SetBool, 'driver_node/torque')
        self.enable = self.create_client(Trigger, 'policy_node/enable')

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == f'{self._prefix}/driver_node: bus':
                self.bus = {**values_of(status), 'message': status.message}
            elif status.name == f'{self._prefix}/policy_node: policy':
                self.policy = values_of(status)


def _wait(probe: DriverProbe, runner: GraphRunner, done: Callable[[], bool], what: str,
          limit_s: float = LIMIT_S) -> float:
    """Spin until ``done()``; returns the wall seconds it took."""
    start = time.monotonic()
    while not done():
        rclpy.spin_once(probe, timeout_sec=0.02)
        reason = runner.poll()
        assert reason is None, f'{reason} while waiting for {what}'
        assert time.monotonic() - start < limit_s, (f'no {what} within {limit_s} s', probe.bus)
    return time.monotonic() - start


def _items(emulator: DxlEmulator, name: str) -> np.ndarray:
    return np.array([emulator.read_item(i, name) for i in IDS])


def _call(probe: DriverProbe, runner: GraphRunner, client, request) -> None:
    _wait(probe, runner, client.service_is_ready, f'the {client.srv_name} service')
    future = client.call_async(request)
    _wait(probe, runner, future.done, f'the {client.srv_name} answer')
    assert future.result().success, future.result().message


def _arm(probe: DriverProbe, runner: GraphRunner) -> None:
    _call(probe, runner, probe.torque, SetBool.Request(data=True))


def _enable_if_safe(probe: DriverProbe, runner: GraphRunner) -> None:
    """Enable the policy if a status it sends from now on says it is safe."""
    probe.policy = {}
    _wait(probe, runner, lambda: probe.policy.get('state') in ('safe', 'active'),
          "the policy's state")
    if probe.policy['state'] == 'safe':
        _call(probe, runner, probe.enable, Trigger.Request())


def _energise(probe: DriverProbe, runner: GraphRunner, dxl: DxlEmulator, what: str,
              tries: int = 3) -> None:
    """Arm and enable until every servo carries the policy's torque. The driver keeps the
    robot's 60 ms stale window without real-time scheduling here, so a loaded host can
    send it ``safe`` between arming and the first torque (a command 66 ms late); an
    operator arms again, and so does this, a bounded number of times: the freeze under
    test comes only after the torque is on."""
    def energised() -> bool:
        return bool(np.all(_items(dxl, 'present_current') != 0))
    for _ in range(tries):
        if probe.bus.get('state') != 'active':
            _arm(probe, runner)
        _enable_if_safe(probe, runner)
        probe.bus = {}
        _wait(probe, runner, lambda: energised() or probe.bus.get('state') == 'safe', what)
        if energised():
            return
    raise AssertionError(f'no {what} after {tries} tries: {probe.bus}')


@pytest.mark.timeout(400)
def test_a_frozen_policy_or_driver_leaves_no_torque_on(tmp_path):
    namespace = f'/frozen_{os.getpid()}'
    bias = np.full(18, TORQUE_NM)
    model = testing.save_model(testing.linear_model(np.zeros((18, 65)), bias),
                               tmp_path / 'constant.onnx')
    with DxlEmulator(IDS, link=tmp_path / 'dxl', reboot_time_s=0.05) as dxl, \
            EbimuEmulator(link=tmp_path / 'imu', seed=5) as imu:
        graph = parse_graph({'name': 'frozen', 'nodes': [
            {'name': 'driver_node', 'package': 'hexapod_driver', 'executable': 'driver_node',
             'params': ['hexapod_driver/driver.yaml'],
             'overrides': {'port': str(tmp_path / 'dxl'),
                           'latency_timer_ms': EMULATED_LATENCY_TIMER_MS,
                           'bus_error_window': 10, 'bus_watchdog_ms': 500}},
            {'name': 'imu_node', 'package': 'hexapod_imu', 'executable': 'imu_node',
             'params': ['hexapod_imu/imu.yaml'], 'overrides': {'port': imu.path}},
            {'name': 'policy_node', 'package': 'hexapod_policy', 'executable': 'policy_node',
             'params': ['hexapod_policy/policy.yaml'],
             'overrides': {'model_path': str(model), 'autostart': True,
                           'stale_periods': 25.0}},
        ]})
        runner = GraphRunner(graph, namespace=namespace, log_dir=tmp_path / 'logs')
        rclpy.init()
        probe = DriverProbe(namespace)
        pids: dict[str, int] = {}
        try:
            runner.start()
            pids = runner.pids()
            # driver.yaml's autostart arms the bus; a driver left in standby is armed here,
            # and so is one that a start-up stall of a loaded host already sent to safe
            # (a stale first command: CI, 2026-12-17), as an operator would.
            _wait(probe, runner,
                  lambda: probe.bus.get('state') in ('standby', 'active', 'safe'),
                  'a configured driver')
            _energise(probe, runner, dxl, "the policy's torque in every servo")
            assert np.all(_items(dxl, 'torque_enable') == 1)

            os.kill(pids['policy_node'], signal.SIGSTOP)
            took = _wait(probe, runner, lambda: not np.any(_items(dxl, 'torque_enable')),
                         'torque off after the policy froze')
            _wait(probe, runner, lambda: probe.bus.get('state') == 'safe',
                  f'safe on /diagnostics (torque off after {took:.2f} s)')
            assert 'joint_effort_cmd stale' in probe.bus.get('reason', ''), probe.bus
            os.kill(pids['policy_node'], signal.SIGCONT)
            # The policy commands again; the driver stays safe, torque off, until re-armed.
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                rclpy.spin_once(probe, timeout_sec=0.05)
            assert probe.bus.get('state') == 'safe', probe.bus
            assert not np.any(_items(dxl, 'torque_enable'))

            # The policy itself went safe on waking if it found its inputs stale: a status
            # it sent seconds after it woke up says.
            _energise(probe, runner, dxl, 'torque again after re-arming')
            os.kill(pids['driver_node'], signal.SIGSTOP)
            took = _wait(probe, runner,
                         lambda: bool(np.all(_items(dxl, 'bus_watchdog') == -1)),
                         "every servo's bus watchdog after the driver froze")
            assert np.all(_items(dxl, 'goal_current') == 0), took
            assert np.all(_items(dxl, 'present_current') == 0), took
        finally:
            for pid in pids.values():
                try:
                    os.kill(pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
            runner.stop()
            probe.destroy_node()
            rclpy.try_shutdown()
