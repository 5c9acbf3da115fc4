"""imu_node (the installed executable, its own process) against imu_emulator, over real DDS.

The emulator writes the ground truth of every line it sends into ``history`` (REP-103); a
received message is matched to the line it came from by orientation, then its rates and
acceleration must be that line's, within the sensor's printed precision. The parameter
table, its descriptors and the status naming are also checked in-process.
"""

from __future__ import annotations

import subprocess
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from imu_test_helpers import (best_match, diag_values, installed, installed_config,
                              quat_angle, wait_for)

from hexapod_description.diagnostics import hardware_kind
from hexapod_description.params import ParameterError
from hexapod_imu import protocol
from hexapod_imu.emulator import EbimuEmulator, Faults
from hexapod_imu.imu_node import DIAGNOSTICS_CONCERN, PARAMETERS, ImuNode, \
    settings_from_parameters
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
    received = listener.imu_since(t0)  # before the stream resumes: the window's alone
    emulator.pause(0.0)
    resumed = time.monotonic()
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
    # On /diagnostics, one status named after the node, the hardware kind then the port.
    assert status.name == f'imu_node: {DIAGNOSTICS_CONCERN}'
    assert status.hardware_id == f'ebimu:{emulator.path}' and values['port'] == emulator.path
    assert set(values) == DIAGNOSTIC_KEYS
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

    def counted_since(t: float) -> dict[str, int] | None:
        found = latest_diag(listener, t)
        return None if found is None else {
            r.value: int(found[1][f'drops_{r.value}']) for r in DropReason}
    # The node may still be parsing the last bad lines when the first status after the
    # faults leaves (a loaded host): give the counts up to 10 s to catch up,
    # then compare: a count that never reaches the injected one still fails.
    wait_for(lambda: counted_since(faults_off + 0.1) is not None, 5.0,
             'diagnostics after the faults')
    catch_up = time.monotonic() + 10.0
    while counted_since(faults_off + 0.1) != injected and time.monotonic() < catch_up:
        time.sleep(0.05)
    assert counted_since(faults_off + 0.1) == injected
    _, values = latest_diag(listener, faults_off + 0.1)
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
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('usage: ros2 run hexapod_imu imu_node')
    for name in PARAMETERS.names:
        assert f'  {name} (' in done.stdout
    assert 'exit status: 0' in done.stdout


@pytest.mark.parametrize('param, value, words', [
    ('axis_remap', "['x', 'y', '-z']", 'reflection'),
    ('axis_remap', '[x, y, -z]', 'quote such strings'),
    ('baudrate', 'fast', 'baudrate must be an integer'),
    # Out of the descriptor's range: ROS itself refuses the declaration, in its words.
    ('output_period_ms', '0', 'output_period_ms'),
    ('warn_drop_fraction', '1.5', 'warn_drop_fraction'),
    ('silence_timeout_s', '0.04', 'silence_timeout_s'),
    ('fields', '[quaternion, compass]', 'fields [1] must be one of'),
    ('orientation_covariance', '[1.0, 2.0]', 'orientation_covariance must have 9 elements'),
])
def test_bad_parameters_stop_the_node_with_a_reason(param, value, words):
    done = subprocess.run([str(installed('imu_node')), '--ros-args', '-p', f'{param}:={value}'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2  # EXIT_REFUSED
    output = done.stdout + done.stderr
    assert words in output
    if 'quote such strings' not in output:  # past the argument check: a refusal to start
        assert f'refusing to start: {param}' in output


def test_unexpected_arguments_are_refused():
    done = subprocess.run([str(installed('imu_node')), '--port', '/dev/ttyUSB1'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'unexpected arguments' in done.stdout + done.stderr


def test_shipped_config_declares_exactly_the_node_defaults():
    config = yaml.safe_load(installed_config().read_text())
    params = config['/**']['ros__parameters']
    assert tuple(params) == PARAMETERS.names
    for p in PARAMETERS.params:
        assert params[p.name] == pytest.approx(p.default) if isinstance(p.default, float) \
            else params[p.name] == p.default, p.name
    assert PARAMETERS.validate(params) == PARAMETERS.validate(PARAMETERS.defaults())


DEFAULTS = PARAMETERS.defaults()
#: Every key of the node's status (drops_<reason> for each drop reason).
DIAGNOSTIC_KEYS = {'state', 'port', 'rate_hz', 'samples_published', 'last_sample_age_s',
                   'stale', 'dropped_in_window', 'connects', 'disconnects', 'bytes_read',
                   'last_error'} | {f'drops_{r.value}' for r in DropReason}


def settings(**overrides):
    """The node's settings as start-up makes them: the table's check, then the deeper one."""
    return settings_from_parameters(PARAMETERS.validate(PARAMETERS.defaults(**overrides)))


def test_default_parameters_are_valid():
    s = settings()
    assert s.parser.fields == protocol.DEFAULT_FIELDS
    assert s.session.output_period_ms == 20 and s.frame_id == 'imu_link'
    assert s.session.baudrate == 115200 and s.parser.axis_remap == ('x', '-y', '-z')


@pytest.mark.parametrize('param, value, words', [
    ('fields', ['gyro', 'quaternion'], 'fields .*start with quaternion'),
    ('fields', ['quaternion', 'accel', 'gyro'], "fields .*wire order"),
    ('fields', ['quaternion', 'compass'], r'fields \[1\] must be one of'),
    ('axis_remap', ['x', 'y', 'y'], 'axis_remap axis remap .* each of x, y, z once'),
    ('axis_remap', ['x', 'y'], 'axis_remap must have 3 elements'),
    ('orientation_covariance', [1.0, 2.0], 'orientation_covariance must have 9'),
    ('angular_velocity_covariance', [1.0, 1.0, 0, 0, 1.0, 0, 0, 0, 1.0], 'not symmetric'),
    ('linear_acceleration_covariance', [-1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], 'negative'),
    ('output_period_ms', 0, 'output_period_ms must be in'),
    ('output_period_ms', 1001, 'output_period_ms must be in'),
    ('baudrate', 12345, 'baudrate 12345 is not a standard baud rate'),
    ('baudrate', 0, 'baudrate must be >= 1'),
    ('port', '', 'port must not be empty'),
    ('frame_id', '', 'frame_id must not be empty'),
    ('quaternion_tolerance', 0.9, 'quaternion_tolerance'),
    ('max_gyro_dps', 0.5, 'max_gyro_dps'),
    ('max_accel_g', 2000.0, 'max_accel_g'),
    ('reply_timeout_s', 0.0, 'reply_timeout_s'),
    ('reconnect_period_s', 61.0, 'reconnect_period_s'),
    ('stale_after_s', 0.0, 'stale_after_s must be > 0'),
    ('stale_after_s', -1.0, 'stale_after_s'),
    ('diagnostics_period_s', float('inf'), 'diagnostics_period_s must be a finite'),
    ('warn_drop_fraction', 1.5, 'warn_drop_fraction'),
    ('silence_timeout_s', 0.01, 'silence_timeout_s'),
    ('configure_sensor', 1, 'configure_sensor must be true or false'),
])
def test_each_bad_parameter_is_named(param, value, words):
    with pytest.raises(ParameterError, match=words):
        settings(**{param: value})


def test_settings_check_across_parameters_is_a_parameter_error():
    """In range one by one, but a 1 s silence timeout is two 500 ms output periods."""
    with pytest.raises(ParameterError, match='silence_timeout_s .* two output periods'):
        settings(output_period_ms=500, silence_timeout_s=1.0)
    assert settings(output_period_ms=500, silence_timeout_s=1.5).session.silence_timeout_s == 1.5


def test_ints_are_accepted_for_floats():
    """``-p max_accel_g:=8`` gives an int; the table makes it the float it declares."""
    s = settings(max_accel_g=8, orientation_covariance=[1, 0, 0, 0, 1, 0, 0, 0, 1])
    assert s.parser.max_accel_g == 8.0 and isinstance(s.parser.max_accel_g, float)
    assert all(isinstance(v, float) for v in s.covariance['orientation_covariance'])


@pytest.fixture
def declared(tmp_path):
    """An ImuNode in a context of its own, in a namespace, on a port that does not exist
    (the session keeps reconnecting, which is all these checks need)."""
    import rclpy
    from rclpy.parameter import Parameter

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    port = str(tmp_path / 'absent')
    node = ImuNode(context=ctx, namespace='/robot_a', use_global_arguments=False,
                   parameter_overrides=[Parameter('port', value=port)])
    try:
        yield node, port
    finally:
        node.destroy_node()
        ctx.try_shutdown()


def test_every_parameter_is_described_with_its_range(declared):
    from rclpy.parameter import Parameter

    node, _ = declared
    descriptors = node.describe_parameters(list(PARAMETERS.names))
    for p, desc in zip(PARAMETERS.params, descriptors):
        assert desc.name == p.name
        assert desc.description == p.description and desc.description
        assert desc.read_only, p.name
        assert desc.additional_constraints.startswith(p.type_name), p.name
        if p.element_type is not bool:  # every other one has a range, choices or a check
            assert p.constraints(), f'{p.name} has no valid range'
            assert p.constraints() in desc.additional_constraints, p.name
    ranges = {d.name: d for d in descriptors}
    period = ranges['output_period_ms'].integer_range[0]
    assert (period.from_value, period.to_value) == (1, 1000)
    baud = ranges['baudrate'].integer_range[0]
    assert baud.from_value == 1
    fraction = ranges['warn_drop_fraction'].floating_point_range[0]
    assert (fraction.from_value, fraction.to_value) == (0.0, 1.0)
    assert ranges['stale_after_s'].floating_point_range[0].from_value == 0.0
    silence = ranges['silence_timeout_s'].floating_point_range[0]
    assert (silence.from_value, silence.to_value) == (0.05, 60.0)
    for name in ('fields', 'axis_remap'):
        assert node.get_parameter(name).type_ == Parameter.Type.STRING_ARRAY
    assert ranges['axis_remap'].additional_constraints.startswith('string[]; 3 elements')


def test_parameters_are_read_only_at_run_time(declared):
    from rclpy.parameter import Parameter

    node, _ = declared
    for name, value in (('stale_after_s', 0.1), ('port', '/dev/ttyUSB1')):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and 'read-only' in result.reason, name
    assert node.get_parameter('stale_after_s').value == 0.06


def test_status_is_named_after_the_namespaced_node(declared):
    node, port = declared
    status = node.diagnostic_status()
    assert status.name == f'robot_a/imu_node: {DIAGNOSTICS_CONCERN}'
    assert status.hardware_id == f'ebimu:{port}' and hardware_kind(status.hardware_id) == 'ebimu'
    values = diag_values(status)
    assert set(values) == DIAGNOSTIC_KEYS
    assert values['stale'] == 'true' and values['samples_published'] == '0'
    assert status.level == DiagnosticStatus.ERROR  # never connected
