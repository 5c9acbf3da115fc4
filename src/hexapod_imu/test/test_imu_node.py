"""imu_node (the installed executable, its own process) against imu_emulator, over real DDS.

The emulator writes the ground truth of every line it sends into ``history`` (REP-103); a
received message is matched to the line it came from by orientation, then its rates and
acceleration must be that line's, within the sensor's printed precision.
"""

from __future__ import annotations

import subprocess
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from imu_test_helpers import (best_match, diag_values, installed, installed_config,
                              quat_angle, wait_for)

from hexapod_imu import protocol
from hexapod_imu.emulator import EbimuEmulator, Faults
from hexapod_imu.imu_node import PARAMETERS, ParameterError, settings_from_parameters
from hexapod_imu.parser import DropReason
from hexapod_imu.sensor import LinkState

STARTUP = 30.0  # limit for a node process to come up on a loaded 2-core machine


def check_against_truth(messages, history, with_accel: bool = True) -> None:
    assert messages, 'no messages to check'
    for msg in messages:
        q = (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w)
        _, truth = best_match(history, q)
        assert quat_angle(q, truth.orientation) < 1e-3
        w = msg.angular_velocity
        assert (w.x, w.y, w.z) == pytest.approx(truth.angular_velocity, abs=2e-4)
        if with_accel:
            a = msg.linear_acceleration
            assert (a.x, a.y, a.z) == pytest.approx(truth.specific_force, abs=1e-2)


def latest_diag(listener, since: float, predicate=lambda s, v: True):
    for status in reversed(listener.diag_since(since)):
        values = diag_values(status)
        if predicate(status, values):
            return status, values
    return None


def test_node_publishes_rep103_at_the_sensor_rate(emulator, start_node, listener):
    node = start_node({'port': emulator.path}, params_file=installed_config())
    wait_for(lambda: len(listener.imu) >= 20, STARTUP, 'the first imu/data messages')

    # One message per sensor line: count both over a window of streaming that starts and
    # ends in silence (the emulator paused, everything sent delivered), so no line of the
    # window is missed or taken from outside it however late this process is scheduled.
    def quiet() -> int:
        emulator.pause(3600.0)
        count = -1
        while count != len(listener.imu):
            count = len(listener.imu)
            time.sleep(0.3)
        return count

    received_before = quiet()
    sent_before, t0 = emulator.lines_sent, time.monotonic()
    emulator.pause(0.0)
    wait_for(lambda: emulator.lines_sent >= sent_before + 100, 20.0, '100 more lines')
    received_after = quiet()
    sent = emulator.lines_sent - sent_before
    emulator.pause(0.0)
    resumed = time.monotonic()
    received = listener.imu_since(t0)
    # Sensor-data QoS is best effort: a loaded test process may drop a few, never invent.
    assert 0.9 * sent <= received_after - received_before == len(received) <= sent
    # The node set the sensor to quaternion + gyro + accel every 20 ms (50 Hz).
    assert protocol.CMD_STOP in emulator.commands
    for command in protocol.setup_commands(protocol.DEFAULT_FIELDS, 20):
        assert command in emulator.commands
    assert emulator.period_ms == 20 and emulator.outputs['gyro'] == 1
    check_against_truth(received[-40:], list(emulator.history))
    msg = received[-1]
    assert msg.header.frame_id == 'imu_link'
    assert list(msg.orientation_covariance) == pytest.approx(
        [1.0e-4, 0, 0, 0, 1.0e-4, 0, 0, 0, 2.5e-3])
    assert msg.linear_acceleration.z > 8.0  # +g up: the torso is never upside down here

    # The pauses made the data stale for a while: the node must say OK again once the
    # stream is back.
    def is_ok(status, values) -> bool:
        return status.level == DiagnosticStatus.OK

    wait_for(lambda: latest_diag(listener, resumed, is_ok) is not None, 5.0,
             'OK diagnostics once streaming again')
    status, values = latest_diag(listener, resumed, is_ok)
    assert values['state'] == 'streaming'
    assert float(values['rate_hz']) > 0.0 and values['stale'] == 'false'
    assert node.alive()


def test_node_applies_another_remap_and_marks_missing_fields(tmp_path, start_node, listener):
    """A sensor mounted turned 90 deg left (its x is the robot's left) with no accel."""
    remap = ('-y', 'x', 'z')
    with EbimuEmulator(remap=remap, link=tmp_path / 'ebimu', seed=3) as emu:
        start_node({'port': emu.path, 'axis_remap': '[-y, x, z]',
                    'fields': '[quaternion, gyro]'})
        wait_for(lambda: len(listener.imu) >= 30, STARTUP, 'imu/data messages')
        assert emu.outputs['accel'] == 0  # switched off by the set-up
        messages = listener.imu_since(0.0)[-20:]
        check_against_truth(messages, list(emu.history), with_accel=False)
    msg = messages[-1]
    assert msg.linear_acceleration_covariance[0] == -1.0
    assert msg.angular_velocity_covariance[0] > 0.0


def test_bad_lines_are_counted_by_reason_and_never_fatal(emulator, start_node, listener):
    node = start_node({'port': emulator.path})
    wait_for(lambda: len(listener.imu) >= 10, STARTUP, 'imu/data before the faults')
    before = dict(emulator.injected)
    emulator.faults = Faults(garbage_probability=0.3, truncate_probability=0.1,
                             corrupt_probability=0.3)
    faults_on = time.monotonic()
    wait_for(lambda: emulator.lines_sent > 0 and
             sum(emulator.injected.values()) - sum(before.values()) >= 60, 20.0, '60 faults')
    emulator.faults = Faults()
    time.sleep(0.2)  # a cut line is closed by the next good one
    faults_off = time.monotonic()
    during = [m for m in listener.imu_since(faults_on)]
    assert len(during) >= 20  # good lines kept coming out among the bad ones
    injected = {r.value: emulator.injected[r] - before.get(r, 0) for r in DropReason}
    wait_for(lambda: latest_diag(listener, faults_off + 0.1) is not None, 5.0,
             'diagnostics after the faults')
    _, values = latest_diag(listener, faults_off + 0.1)
    counted = {r.value: int(values[f'drops_{r.value}']) for r in DropReason}
    assert counted == injected
    assert values['connects'] == '1' and values['state'] == 'streaming'
    # The WARN that names the drops (the latest WARN may be a later window's staleness
    # alone, on a loaded machine).
    warned = latest_diag(listener, faults_on, lambda s, v: s.level == DiagnosticStatus.WARN
                         and 'drops against' in s.message)
    assert warned is not None, [s.message for s in listener.diag_since(faults_on)]
    check_against_truth(during[-10:], list(emulator.history))
    assert node.alive()


def test_unplug_and_replug_are_survived(emulator, start_node, listener):
    node = start_node({'port': emulator.path, 'reconnect_period_s': 0.2})
    wait_for(lambda: len(listener.imu) >= 10, STARTUP, 'imu/data before the unplug')
    emulator.unplug()
    unplugged = time.monotonic()

    # The first ERROR may come within the 60 ms stale window of the last sample (the
    # unplug is seen at once): wait for the one that also says the data went stale.
    def unplugged_and_stale(s, v) -> bool:
        return s.level == DiagnosticStatus.ERROR and v['stale'] == 'true'

    wait_for(lambda: latest_diag(listener, unplugged, unplugged_and_stale) is not None, 10.0,
             'a stale ERROR diagnostic while unplugged')
    status, values = latest_diag(listener, unplugged, unplugged_and_stale)
    assert values['state'] == LinkState.DISCONNECTED.value and values['last_error']
    quiet = time.monotonic()
    time.sleep(0.3)
    assert listener.imu_since(quiet) == []
    emulator.replug()
    replugged = time.monotonic()
    wait_for(lambda: len(listener.imu_since(replugged)) >= 20, 20.0, 'imu/data after replug')
    wait_for(lambda: latest_diag(listener, replugged, lambda s, v: s.level ==
                                 DiagnosticStatus.OK) is not None, 10.0, 'OK diagnostics again')
    _, values = latest_diag(listener, replugged, lambda s, v: s.level == DiagnosticStatus.OK)
    assert int(values['connects']) >= 2 and int(values['disconnects']) >= 1
    check_against_truth(listener.imu_since(replugged)[-10:], list(emulator.history))
    assert node.alive()
    assert node.stop() == 0  # SIGINT: a clean exit


def test_emulator_and_node_executables_work_together(tmp_path, start_node, listener):
    """Both as ros2 run would start them, with the emulator's own scripted faults."""
    path_file = tmp_path / 'port'
    emu = subprocess.Popen([str(installed('imu_emulator')), '--path-file', str(path_file),
                            '--link', str(tmp_path / 'ebimu'), '--garbage-prob', '0.2',
                            '--unplug-every', '2.5', '--unplug-for', '0.5', '--duration', '60'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for(path_file.exists, 10.0, 'the emulator path file')
        start_node({'port': path_file.read_text().strip(), 'reconnect_period_s': 0.2})
        wait_for(lambda: latest_diag(listener, 0.0, lambda s, v: int(v['connects']) >= 2 and
                                     s.level != DiagnosticStatus.ERROR
                                     and int(v['drops_garbage']) > 0) is not None,
                 STARTUP, 'a reconnect after the scripted unplug, with garbage counted')
        replugged = time.monotonic()
        wait_for(lambda: len(listener.imu_since(replugged)) >= 10, 10.0, 'data after it')
    finally:
        emu.terminate()
        assert emu.wait(timeout=10) == 0


def test_help_exits_without_starting_ros():
    done = subprocess.run([str(installed('imu_node')), '--help'], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0
    for p in PARAMETERS:
        assert p.name in done.stdout


@pytest.mark.parametrize('param, value, words', [
    ('axis_remap', "['x', 'y', '-z']", 'reflection'),
    ('axis_remap', '[x, y, -z]', 'quote such strings'),
    ('baudrate', 'fast', 'baudrate'),
])
def test_bad_parameters_stop_the_node_with_a_reason(param, value, words):
    done = subprocess.run([str(installed('imu_node')), '--ros-args', '-p', f'{param}:={value}'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert words in done.stdout + done.stderr


def test_shipped_config_declares_exactly_the_node_defaults():
    config = yaml.safe_load(installed_config().read_text())
    params = config['/**']['ros__parameters']
    assert list(params) == [p.name for p in PARAMETERS]
    for p in PARAMETERS:
        assert params[p.name] == pytest.approx(p.default) if isinstance(p.default, float) \
            else params[p.name] == p.default, p.name


DEFAULTS = {p.name: p.default for p in PARAMETERS}


def test_default_parameters_are_valid():
    settings = settings_from_parameters(DEFAULTS)
    assert settings.parser.fields == protocol.DEFAULT_FIELDS
    assert settings.session.output_period_ms == 20 and settings.frame_id == 'imu_link'


@pytest.mark.parametrize('param, value, words', [
    ('fields', ['gyro', 'quaternion'], 'fields: '),
    ('axis_remap', ['x', 'y', 'y'], 'axis_remap: '),
    ('orientation_covariance', [1.0, 2.0], 'orientation_covariance must be 9'),
    ('angular_velocity_covariance', [1.0, 1.0, 0, 0, 1.0, 0, 0, 0, 1.0], 'not symmetric'),
    ('linear_acceleration_covariance', [-1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], 'negative'),
    ('output_period_ms', 0, 'output_period_ms: '),
    ('baudrate', 12345, 'baudrate'),
    ('port', '', 'port'),
    ('frame_id', '', 'frame_id'),
    ('quaternion_tolerance', 0.9, 'quaternion_tolerance'),
    ('stale_after_s', -1.0, 'stale_after_s'),
    ('diagnostics_period_s', float('inf'), 'diagnostics_period_s'),
    ('warn_drop_fraction', 1.5, 'warn_drop_fraction'),
    ('silence_timeout_s', 0.01, 'silence_timeout_s'),
])
def test_each_bad_parameter_is_named(param, value, words):
    with pytest.raises(ParameterError, match=words):
        settings_from_parameters({**DEFAULTS, param: value})
