"""driver_node start-up variants, each in its own process: the position baseline, a bad
parameter (refused at start, exit 2), a configuration only configure can reject (fixed by
setting parameters while unconfigured), and an adapter that is missing at start and
plugged in later."""

from __future__ import annotations

import math
import pathlib
import tempfile

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from driver_ros_rig import (DriverProcess, Probe, unique_namespace, values_of, wait_for,
                            write_joint_map)
from hexapod_description.constants import JOINT_NAMES
from lifecycle_msgs.msg import Transition

from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator

RAD_PER_PULSE = 2 * math.pi / 4096
IDS = range(1, 19)
ROBUST = {'latency_timer_ms': EMULATED_LATENCY_TIMER_MS, 'command_timeout_periods': 25,
          'bus_error_window': 10,
          'bus_watchdog_ms': 2000, 'diagnostics_period_s': 0.25}


@pytest.fixture
def workdir():
    with tempfile.TemporaryDirectory(prefix='hexapod_driver_modes_') as tmp:
        yield pathlib.Path(tmp)


def _run(workdir: pathlib.Path, command_topic: str = 'joint_effort_cmd', **params):
    namespace = unique_namespace()
    driver = DriverProcess(workdir / 'driver.log', namespace, **{**ROBUST, **params})
    probe = Probe(namespace, command_topic)
    return driver, probe


def _finish(driver: DriverProcess, probe: Probe) -> None:
    probe.close()
    code = driver.stop()
    assert code == 0, f'driver_node exited {code}:\n{driver.log_tail()}'


def test_position_baseline_lands_in_goal_position(workdir: pathlib.Path) -> None:
    direction = np.array([-1, 1, 1] * 6, dtype=float)
    offset = np.linspace(0.1, -0.1, 18)
    joint_map = write_joint_map(workdir / 'map.yaml', direction, offset)
    with DxlEmulator(IDS, link=workdir / 'tty') as emu:
        driver, probe = _run(workdir, 'joint_position_cmd', port=workdir / 'tty',
                             joint_map_file=joint_map, control_mode='position')
        try:
            detail = driver.log_tail
            wait_for(lambda: values_of(probe.bus_status()).get('lifecycle') == 'active', 30,
                     'active', detail)
            assert all(emu.read_item(i, 'operating_mode') == 3 for i in IDS)
            q = np.linspace(-0.6, 0.6, 18)
            probe.stream(q.tolist(), [0.0] * 18)
            expected = (direction * q + offset) / RAD_PER_PULSE + 2048

            def landed() -> bool:
                goal = np.array([emu.read_item(i, 'goal_position') for i in IDS])
                return bool(np.all(np.abs(goal - expected) <= 1.0))

            wait_for(landed, 10, 'Goal Position within 1 LSB', detail)
            # the emulated servos move to the goal, and joint_states report the command
            wait_for(lambda: probe.last_joint_state() is not None and np.allclose(
                probe.last_joint_state().position, q, atol=2 * RAD_PER_PULSE), 10,
                'joint_states at the commanded pose', detail)
        finally:
            _finish(driver, probe)


def test_ctrl_c_under_torque_turns_every_servo_off_and_exits_0(workdir: pathlib.Path) -> None:
    """A plain Ctrl-C is the usual way off the robot: it must leave no servo holding torque
    (the node stops between callbacks, its context still valid for release())."""
    with DxlEmulator(IDS, link=workdir / 'tty') as emu:
        driver, probe = _run(workdir, port=workdir / 'tty')
        try:
            detail = driver.log_tail
            wait_for(lambda: values_of(probe.bus_status()).get('lifecycle') == 'active', 30,
                     'active', detail)
            probe.stream([0.5] * 18)
            wait_for(lambda: all(emu.read_item(i, 'torque_enable') for i in IDS)
                     and all(emu.read_item(i, 'goal_current') != 0 for i in IDS), 10,
                     'torque on under a command', detail)
        finally:
            probe.close()
            code = driver.stop()
        log = (workdir / 'driver.log').read_text()[-3000:]
        assert code == 0, log
        assert not any(emu.read_item(i, 'torque_enable') for i in IDS), log


@pytest.mark.parametrize('name, value, says', [
    ('control_mode', 'banana', "must be one of ['torque', 'position', 'current_position']"),
    ('rate_hz', 0.5, 'out of range Min: 1.0, Max: 1000.0'),  # refused by the descriptor
    ('shutdown_bits', 2, 'must combine the bits'),  # the table allows it; DriverSettings not
])
def test_a_bad_parameter_at_start_refuses_to_start_with_exit_2(
        workdir: pathlib.Path, name: str, value: object, says: str) -> None:
    driver = DriverProcess(workdir / 'driver.log', unique_namespace(), **{name: value})
    try:
        code = driver.wait_exit(60)
    finally:
        driver.stop()
    log = (workdir / 'driver.log').read_text()
    assert code == 2, log
    assert 'refusing to start' in log and name in log and says in log, log


def test_a_bad_configuration_fails_configure_and_is_fixed_by_setting_parameters(
        workdir: pathlib.Path) -> None:
    """What only configure can check (here an unknown servo model) leaves the node
    unconfigured, alive and saying why; parameters set then are read by the next
    configure, and refused once configured."""
    link = workdir / 'tty'
    with DxlEmulator(IDS, link=link) as emu:
        driver, probe = _run(workdir, port=workdir / 'nothing_here', servo_model='XM999-W0')
        try:
            status = wait_for(lambda: probe.bus_status(), 30, 'diagnostics', driver.log_tail)
            assert status.level == DiagnosticStatus.ERROR
            assert "unknown servo model 'XM999-W0'" in status.message
            assert probe.lifecycle_state() == 'unconfigured' and driver.alive()
            # unconfigured: a valid value is accepted, a bad one refused with the reason
            refused = probe.set_parameter('control_mode', 'banana')
            assert not refused.successful and 'control_mode' in refused.reason
            refused = probe.set_parameter('bus_watchdog_ms', 30)
            assert not refused.successful and 'multiple of 20' in refused.reason
            refused = probe.set_parameter('rate_hz', 0.5)  # the driver's own limit
            assert not refused.successful and 'rate_hz' in refused.reason
            assert probe.set_parameter('servo_model', 'XM430-W350').successful
            assert not probe.transition(Transition.TRANSITION_CONFIGURE)  # the port now
            status = wait_for(lambda: 'cannot start the bus' in probe.bus_status().message
                              and probe.bus_status(), 10, 'the port named', driver.log_tail)
            assert 'nothing_here' in status.message and driver.alive()
            assert probe.set_parameter('port', str(link)).successful
            assert probe.set_parameter('control_mode', 'position').successful
            assert probe.transition(Transition.TRANSITION_CONFIGURE)
            assert all(emu.read_item(i, 'operating_mode') == 3 for i in IDS)
            status = wait_for(lambda: probe.bus_status().hardware_id == f'dynamixel:{link}'
                              and probe.bus_status(), 10, 'the new port', driver.log_tail)
            assert values_of(status)['control_mode'] == 'position'
            refused = probe.set_parameter('control_mode', 'torque')
            assert refused.reason == ('control_mode is read at configure; '
                                      'clean up the node first')
            assert probe.transition(Transition.TRANSITION_CLEANUP)
            assert probe.set_parameter('control_mode', 'torque').successful
        finally:
            _finish(driver, probe)


def test_missing_adapter_at_start_then_configure_on_request(workdir: pathlib.Path) -> None:
    link = workdir / 'ttyUSB_later'
    driver, probe = _run(workdir, port=link)
    try:
        status = wait_for(lambda: probe.bus_status(), 30, 'diagnostics', driver.log_tail)
        assert status.level == DiagnosticStatus.ERROR and 'cannot start the bus' in status.message
        assert str(link) in status.message
        with DxlEmulator(IDS, link=link) as emu:
            assert probe.transition(Transition.TRANSITION_CONFIGURE)
            assert probe.transition(Transition.TRANSITION_ACTIVATE)
            wait_for(lambda: probe.joint_state_count() > 10, 10, 'joint_states',
                     driver.log_tail)
            assert all(emu.read_item(i, 'torque_enable') == 1 for i in IDS)
            names = tuple(probe.last_joint_state().name)
            assert names == JOINT_NAMES
            # deactivate turns the torque off, as the lifecycle contract says
            assert probe.transition(Transition.TRANSITION_DEACTIVATE)
            assert not any(emu.read_item(i, 'torque_enable') for i in IDS)
    finally:
        _finish(driver, probe)
