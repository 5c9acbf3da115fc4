"""A hardware fault reaches the policy by what the status is, not by the driver's name.

The real driver_node, renamed by the graph to ``left_bus`` (as ``bringup`` may name it),
drives an emulated Dynamixel bus on a pty; the real policy_node runs beside it in the same
namespace. An overload latched on one servo makes the driver report ERROR on
``/diagnostics`` with a ``dynamixel:`` hardware_id, and the policy must go safe naming
that status; before the change the trip matched the name prefix ``driver_node`` and a
renamed driver silently disabled it.
"""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from hexapod_bringup.graph import GraphRunner, parse_graph
from hexapod_description.diagnostics import DIAGNOSTICS_TOPIC, Level, values_of
from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator
from hexapod_policy import testing

OVERLOAD = 0x20
LIMIT_S = 60.0  # wall seconds for any one stage on a loaded 2-core machine


class StatusProbe(Node):
    """Keeps the latest status of each name under one namespace prefix."""

    def __init__(self, prefix: str) -> None:
        super().__init__('trip_probe')
        self.prefix = prefix
        self.latest: dict[str, object] = {}
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag, 50)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith(self.prefix):
                self.latest[status.name] = status


def _wait(probe: StatusProbe, runner: GraphRunner, done, what: str) -> None:
    deadline = time.monotonic() + LIMIT_S
    while not done():
        rclpy.spin_once(probe, timeout_sec=0.05)
        reason = runner.poll()
        assert reason is None, f'{reason} while waiting for {what}'
        assert time.monotonic() < deadline, (f'no {what} within {LIMIT_S} s', {
            name: (status.level, status.message) for name, status in probe.latest.items()})


@pytest.mark.timeout(300)
def test_renamed_driver_fault_sends_the_policy_to_safe(tmp_path):
    namespace = f'/trip_{os.getpid()}'
    model = testing.save_model(testing.slice_copy_model([]), tmp_path / 'policy.onnx')
    with DxlEmulator(range(1, 19), link=tmp_path / 'dxl', reboot_time_s=0.05) as emulator:
        graph = parse_graph({'name': 'trip', 'nodes': [
            {'name': 'left_bus', 'package': 'hexapod_driver', 'executable': 'driver_node',
             'params': ['hexapod_driver/driver.yaml'],
             # The emulator answers from a Python thread of this process, as late as a
             # loaded host schedules it: the reply timeout its own tests use, and no Bus
             # Watchdog (that thread's silences are the host's; a servo watchdog that
             # expires on one, as in a CI run with colcon's load, is not the fault under
             # test: the emulator and driver-core tests cover the watchdog).
             'overrides': {'port': str(tmp_path / 'dxl'),
                           'latency_timer_ms': EMULATED_LATENCY_TIMER_MS,
                           'bus_error_window': 10, 'bus_watchdog_ms': 0}},
            {'name': 'policy_node', 'package': 'hexapod_policy', 'executable': 'policy_node',
             'params': ['hexapod_policy/policy.yaml'],
             'overrides': {'model_path': str(model), 'autostart': False}},
        ]})
        runner = GraphRunner(graph, namespace=namespace, log_dir=tmp_path / 'logs')
        rclpy.init()
        probe = StatusProbe(namespace.strip('/') + '/')
        bus, policy = f'{probe.prefix}left_bus: bus', f'{probe.prefix}policy_node: policy'
        try:
            runner.start()
            _wait(probe, runner, lambda: bus in probe.latest and policy in probe.latest
                  and Level.of(probe.latest[bus].level) is Level.OK, 'a healthy driver')
            assert values_of(probe.latest[policy])['state'] == 'standby'
            assert probe.latest[bus].hardware_id == f'dynamixel:{tmp_path / "dxl"}'
            emulator.inject_hardware_error(7, OVERLOAD)
            _wait(probe, runner, lambda: values_of(probe.latest[policy])['state'] == 'safe',
                  'the policy to go safe')
            reason = values_of(probe.latest[policy])['last_transition_reason']
            assert reason.startswith(f'hardware error: {probe.prefix}left_bus: '), reason
            assert 'hardware error' in reason.split('left_bus: ', 1)[1], reason  # the overload
            assert Level.of(probe.latest[bus].level) is Level.ERROR
        finally:
            codes = runner.stop()
            probe.destroy_node()
            rclpy.try_shutdown()
        assert codes == {'left_bus': 0, 'policy_node': 0}, codes
