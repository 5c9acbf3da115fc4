"""driver_node (installed executable, real DDS) against the emulator on a pty.

One driver process serves the tests of this module in order; each test leaves the
driver active with no fault injected. Wall-clock figures appear only as generous
timeouts of waits, never as assertions. Timeouts, the error window, the command
timeout and the servo watchdog are widened here so that a loaded 2-core CI machine
(the driver, this process and other suites share it) does not trip them by itself;
the default values are covered with a manual clock in test_driver_core.py and
test_driver_bus.py. The rig lives in its own temporary directory, not pytest's
``tmp_path``, which a concurrent pytest session may prune while the driver runs.
"""

from __future__ import annotations

import math
import pathlib
import tempfile
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from driver_ros_rig import (DriverProcess, Probe, unique_namespace, values_of, wait_for,
                            write_joint_map)
from hexapod_description.constants import JOINT_NAMES
from lifecycle_msgs.msg import Transition
from std_srvs.srv import Trigger

from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator

KT = 4.1 / 2.3  # N m / A (e-Manual, XM430-W350 stall at 12 V)
LSB_A = 2.69e-3
RAD_PER_PULSE = 2 * math.pi / 4096
RAD_S_PER_LSB = 0.229 * 2 * math.pi / 60
DIRECTION = np.array([1, -1] * 9, dtype=float)
OFFSET = np.linspace(-0.2, 0.25, 18)
IDS = range(1, 19)
PARAMS = {'latency_timer_ms': EMULATED_LATENCY_TIMER_MS, 'command_timeout_periods': 25,
          'bus_error_window': 10,
          'bus_watchdog_ms': 2000, 'damping_kd': 0.5, 'damping_duration_s': 0.4,
          'reboot_settle_s': 0.2, 'diagnostics_period_s': 0.25}


class Rig:
    def __init__(self, tmp: pathlib.Path) -> None:
        self.tmp = tmp
        self.link = tmp / 'ttyDXL'
        self.emulator = DxlEmulator(IDS, link=self.link, reboot_time_s=0.05)
        self.emulator.start()
        joint_map = write_joint_map(tmp / 'joint_map.yaml', DIRECTION, OFFSET)
        self.namespace = unique_namespace()
        self.driver = DriverProcess(tmp / 'driver.log', self.namespace, port=self.link,
                                    joint_map_file=joint_map, **PARAMS)
        self.probe = Probe(self.namespace)

    def detail(self) -> str:
        return (f'bus diagnostics: {values_of(self.probe.bus_status())}\n'
                f'driver log:\n{self.driver.log_tail()}')

    def wait(self, predicate, what: str, timeout: float = 10.0):
        return wait_for(predicate, timeout, what, self.detail)

    def bus(self) -> dict[str, str]:
        return values_of(self.probe.bus_status())

    def goal_currents(self) -> np.ndarray:
        return np.array([self.emulator.read_item(i, 'goal_current') for i in IDS])

    def torque(self) -> list[int]:
        return [self.emulator.read_item(i, 'torque_enable') for i in IDS]

    def wait_state(self, state: str, timeout: float = 10.0) -> dict[str, str]:
        return self.wait(lambda: self.bus().get('state') == state and self.bus(),
                         f'state {state}', timeout)

    def rearm(self) -> None:
        """Back to active with a command stream, whatever happened before."""
        self.emulator.clear_faults()
        self.probe.stream([0.0] * 18)
        response = self.probe.set_torque(True)
        assert response.success, response.message
        self.wait_state('active')


@pytest.fixture(scope='module')
def rig():
    with tempfile.TemporaryDirectory(prefix='hexapod_driver_node_') as tmp:
        yield from _rig(pathlib.Path(tmp))


def _rig(tmp: pathlib.Path):
    rig = Rig(tmp)
    try:
        rig.wait(lambda: rig.bus().get('lifecycle') == 'active', 'autostart to active', 30.0)
        yield rig
    finally:
        rig.probe.close()
        code = rig.driver.stop()
        rig.emulator.stop()
        assert code == 0, f'driver_node exited {code}:\n{rig.driver.log_tail()}'


def expected_current(tau: np.ndarray) -> np.ndarray:
    return DIRECTION * np.clip(tau, -3.8, 3.8) / KT / LSB_A


def test_startup_configuration_is_what_the_servos_hold(rig: Rig) -> None:
    expected_limit = math.ceil(3.8 / KT / LSB_A)
    for dxl_id in IDS:
        held = {name: rig.emulator.read_item(dxl_id, name) for name in (
            'operating_mode', 'return_delay_time', 'current_limit', 'shutdown',
            'bus_watchdog', 'torque_enable')}
        assert held == {'operating_mode': 0, 'return_delay_time': 0,
                        'current_limit': expected_limit, 'shutdown': 52, 'bus_watchdog': 100,
                        'torque_enable': 1}, f'ID {dxl_id}'
    assert rig.bus()['fast_sync_read'] == 'true'


def test_diagnostics_on_the_absolute_topic_named_and_identified(rig: Rig) -> None:
    """/diagnostics statuses carry the namespace in their names and the bus / servo in
    their hardware_id (the probe only sees statuses of its own namespace's driver)."""
    prefix = f'{rig.namespace.strip("/")}/driver_node: '
    bus = rig.probe.bus_status()
    assert bus.name == prefix + 'bus'
    assert bus.hardware_id == f'dynamixel:{rig.link}'
    rig.wait(lambda: rig.probe.servo_status('lm_shoulder'), 'per-servo status')
    for k, joint in enumerate(JOINT_NAMES):
        servo = rig.probe.servo_status(joint)
        assert servo.name == prefix + joint
        assert servo.hardware_id == f'dynamixel:{rig.link}#{k + 1}'
        assert values_of(servo)['id'] == str(k + 1)
    keys = set(rig.bus())
    assert {'lifecycle', 'state', 'reason', 'cycle_time_ms_p99', 'command_age_ms',
            'usb_latency_timer_ms'} <= keys
    assert all(key == key.lower() and ' ' not in key for key in keys)


def test_parameters_are_refused_while_configured_except_autostart(rig: Rig) -> None:
    result = rig.probe.set_parameter('rate_hz', 100.0)
    assert not result.successful
    assert result.reason == 'rate_hz is read at configure; clean up the node first'
    result = rig.probe.set_parameter('control_mode', 'banana')  # the range comes first
    assert not result.successful and 'control_mode' in result.reason
    assert 'banana' in result.reason
    assert rig.probe.set_parameter('autostart', False).successful
    assert rig.probe.set_parameter('autostart', True).successful
    assert rig.bus()['lifecycle'] == 'active'


def test_emulator_positions_appear_in_joint_states_in_rad(rig: Rig) -> None:
    raw_pos = 2048 + (np.arange(18) - 9) * 97
    raw_vel = np.arange(18) * 3 - 20
    for k, dxl_id in enumerate(IDS):
        rig.emulator.set_item(dxl_id, 'present_position', int(raw_pos[k]))
        rig.emulator.set_item(dxl_id, 'present_velocity', int(raw_vel[k]))
    position = DIRECTION * ((raw_pos - 2048) * RAD_PER_PULSE - OFFSET)
    velocity = DIRECTION * raw_vel * RAD_S_PER_LSB

    def matches():
        msg = rig.probe.last_joint_state()
        return (msg is not None and np.allclose(msg.position, position, atol=1e-9)
                and np.allclose(msg.velocity, velocity, atol=1e-9) and msg)

    msg = rig.wait(matches, 'joint_states with the emulator positions')
    assert tuple(msg.name) == JOINT_NAMES
    assert len(msg.effort) == 18
    for dxl_id in IDS:
        rig.emulator.set_item(dxl_id, 'present_velocity', 0)


def test_torque_command_lands_in_goal_current_with_sign(rig: Rig) -> None:
    tau = np.linspace(-3.2, 3.6, 18)
    tau[5] = -7.0  # clipped to -3.8 N m
    rig.probe.stream(tau.tolist())
    expected = expected_current(tau)
    rig.wait(lambda: np.all(np.abs(rig.goal_currents() - expected) <= 1.0),
             'Goal Current within 1 LSB of the command')
    assert rig.bus()['state'] == 'active'


def test_bad_commands_are_rejected_whole_and_counted(rig: Rig) -> None:
    good = np.full(18, 0.8)
    rig.probe.stream(good.tolist())
    rig.wait(lambda: np.all(np.abs(rig.goal_currents() - expected_current(good)) <= 1.0),
             'the good command applied')
    bad = [(JOINT_NAMES[:17] + ('xx_knee',), [3.0] * 18, 'unknown joint names'),
           (JOINT_NAMES, [3.0] * 17, 'effort has 17 values for 18 names'),
           (JOINT_NAMES, [3.0] * 17 + [float('nan')], 'effort holds non-finite values at [17]')]
    for names, values, reason in bad:
        before = int(rig.bus()['rejected_commands'])

        def rejected() -> bool:
            # depth 1: the 50 Hz good stream may replace a bad message before it is
            # taken, so offer it again (sparingly: the good stream must stay fresh); a
            # copy of the previous bad message may still be in flight: wait for this one's
            rig.probe.publish(names, values)
            time.sleep(0.1)
            bus = rig.bus()
            return int(bus['rejected_commands']) > before and reason in bus['last_rejection']

        rig.wait(rejected, f'rejection of a command with {reason}')
        assert np.all(np.abs(rig.goal_currents() - expected_current(good)) <= 1.0)
    assert rig.bus()['state'] == 'active'


def slowest_cycle(text: str) -> tuple[float, dict[str, float]]:
    """``12.3 ms at 5.000 s (monotonic): lock_wait 0.0, read 11.0, ... ms`` -> ms figures."""
    head, _, parts = text.partition(': ')
    phases = {name: float(ms) for name, ms in
              (part.split() for part in parts.removesuffix(' ms').split(', '))}
    return float(head.split()[0]), phases


def test_tolerated_bus_errors_warn_then_clear(rig: Rig) -> None:
    rig.probe.stream([0.0] * 18)
    rig.emulator.set_faults(drop_rate=0.1)
    status = rig.wait(lambda: rig.probe.bus_status().level == DiagnosticStatus.WARN
                      and 'bus errors' in rig.probe.bus_status().message
                      and rig.probe.bus_status(), 'a WARN for dropped replies')
    assert 'There is no status packet' in status.message
    rig.emulator.clear_faults()
    rig.wait(lambda: rig.probe.bus_status().level == DiagnosticStatus.OK, 'OK again')
    values = rig.bus()
    assert values['state'] == 'active'  # within the window: never safe
    assert int(values['fast_sync_failures']) > 0  # each one fell back to a plain sync read


def test_corrupt_replies_beyond_the_window_go_safe_and_recover(rig: Rig) -> None:
    rig.probe.stream([0.5] * 18)
    rig.emulator.set_faults(corrupt_rate=1.0)
    status = rig.wait_state('safe')
    assert 'bus errors' in status['reason'] and 'Incorrect status packet' in status['reason']
    assert rig.probe.bus_status().level == DiagnosticStatus.ERROR
    rig.wait(lambda: not any(rig.torque()), 'torque off after damping')
    stalled = rig.probe.joint_state_count()
    rig.emulator.clear_faults()
    rig.wait(lambda: rig.probe.joint_state_count() > stalled + 10, 'joint_states resume')
    assert rig.bus()['state'] == 'safe'  # latched until asked
    rig.rearm()
    assert all(rig.torque())


def test_missing_servo_goes_safe_and_names_the_joint(rig: Rig) -> None:
    rig.emulator.set_faults(missing_ids=frozenset({7}))
    status = rig.wait_state('safe')
    assert 'lr_base (id 7)' in status['reason']
    rig.emulator.clear_faults()
    rig.rearm()


def test_delayed_replies_beyond_the_window_go_safe_and_recover(rig: Rig) -> None:
    rig.probe.stream([0.0] * 18)
    rig.emulator.set_faults(delay_s=0.05)
    status = rig.wait_state('safe')
    assert 'bus errors' in status['reason'] and 'There is no status packet' in status['reason']
    # The slowest cycle, split into its parts, names the read that waited for the replies.
    total, phases = slowest_cycle(rig.bus()['slowest_cycle'])
    assert max(phases, key=phases.get) == 'read', phases
    assert sum(phases.values()) == pytest.approx(total, abs=0.35)
    assert 'gen2' in rig.bus()['gc_pauses']
    rig.emulator.clear_faults()
    count = rig.probe.joint_state_count()
    rig.wait(lambda: rig.probe.joint_state_count() > count + 10, 'joint_states resume')
    rig.rearm()


def test_hardware_error_goes_safe_with_the_bit_named(rig: Rig) -> None:
    rig.emulator.inject_hardware_error(5, 0x20)
    status = rig.wait_state('safe')
    assert 'lm_shoulder (id 5): overload error' in status['reason']
    servo = rig.wait(lambda: rig.probe.servo_status('lm_shoulder'), 'per-servo status')
    rig.wait(lambda: rig.probe.servo_status('lm_shoulder').level == DiagnosticStatus.ERROR,
             'lm_shoulder status ERROR')
    assert servo is not None
    rig.wait(lambda: not any(rig.torque()), 'torque off after damping')
    response = rig.probe.set_torque(True)
    assert not response.success and 'reboot required' in response.message
    response = rig.probe.call(rig.probe.reboot, Trigger.Request())
    assert response.success, response.message
    assert rig.emulator.read_item(5, 'hardware_error_status') == 0
    rig.wait_state('standby')
    rig.rearm()


def test_stale_command_damps_then_turns_torque_off(rig: Rig) -> None:
    raw_vel = np.full(18, 150)
    for dxl_id in IDS:
        rig.emulator.set_item(dxl_id, 'present_velocity', int(raw_vel[dxl_id - 1]))
    rig.probe.stream([1.0] * 18)
    rig.wait(lambda: np.all(np.abs(rig.goal_currents() - expected_current(np.ones(18))) <= 1),
             'command applied')
    damping = expected_current(-0.5 * DIRECTION * raw_vel * RAD_S_PER_LSB)
    rig.probe.stream(None)
    rig.wait(lambda: np.all(np.abs(rig.goal_currents() - damping) <= 1.0),
             'damping current -Kd qd in Goal Current')
    rig.wait(lambda: not any(rig.torque()), 'torque off after damping')
    assert 'joint_effort_cmd stale' in rig.bus()['reason']
    for dxl_id in IDS:
        rig.emulator.set_item(dxl_id, 'present_velocity', 0)
    rig.rearm()


def test_torque_service_off_is_an_explicit_stop(rig: Rig) -> None:
    response = rig.probe.set_torque(False)
    assert response.success
    status = rig.wait_state('safe')
    assert status['reason'] == 'torque off requested'
    rig.wait(lambda: not any(rig.torque()), 'torque off')
    rig.rearm()


def test_unplugged_adapter_is_an_error_state_and_reconnects_on_request(rig: Rig) -> None:
    rig.emulator.stop()
    rig.wait(lambda: rig.probe.lifecycle_state() == 'unconfigured', 'lifecycle unconfigured')
    status = rig.wait(lambda: 'serial port lost' in rig.probe.bus_status().message
                      and rig.probe.bus_status(), 'diagnostics naming the lost port')
    assert status.level == DiagnosticStatus.ERROR
    assert rig.driver.alive()
    # A transition the state does not have is refused, and the node keeps running
    # (rclpy's own change_state raised inside the executor and killed it).
    assert not rig.probe.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.driver.alive() and rig.probe.lifecycle_state() == 'unconfigured'
    rig.emulator = DxlEmulator(IDS, link=rig.link, reboot_time_s=0.05)
    rig.emulator.start()
    assert rig.probe.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.probe.transition(Transition.TRANSITION_ACTIVATE)
    count = rig.probe.joint_state_count()
    rig.wait(lambda: rig.probe.joint_state_count() > count + 10, 'joint_states after replug')
    assert all(rig.torque()) and rig.emulator.read_item(1, 'operating_mode') == 0
    rig.probe.stream([0.3] * 18)
    rig.wait(lambda: np.all(np.abs(rig.goal_currents() - expected_current(np.full(18, 0.3)))
                            <= 1.0), 'commands reach the new bus')
