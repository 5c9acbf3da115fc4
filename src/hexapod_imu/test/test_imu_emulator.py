"""The emulator's ground truth, wire format, command handling and faults, through a real pty."""

from __future__ import annotations

import errno
import math
import os
import subprocess
import time
from typing import Callable

import numpy as np
import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st
from imu_test_helpers import all_rotation_remaps, installed, quat_angle, quat_matrix, wait_for

from hexapod_imu import protocol
from hexapod_imu.emulator import EbimuEmulator, Faults, encode_line, format_values
from hexapod_imu.motion import (MotionFile, ScriptedMotion, euler_from_quat, euler_state,
                                quat_from_euler)
from hexapod_imu.parser import (DEG_TO_RAD, STANDARD_GRAVITY, AxisRemap, DropReason,
                                LineAssembler, LineParser, ParserConfig)

ALL_ON = {b.name: b.on for b in protocol.BLOCKS}


def body_rate(motion, t: float, h: float = 1e-5) -> np.ndarray:
    """Body angular velocity from the orientation alone: vec(2 q* dq/dt), central difference."""
    q0 = np.array(motion.state(t - h).orientation)
    q1 = np.array(motion.state(t + h).orientation)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    dq = (q1 - q0) / (2 * h)
    x, y, z, w = motion.state(t).orientation
    # q* (x) dq, vector part, for quaternions stored (x, y, z, w).
    cx, cy, cz = -x, -y, -z
    dx, dy, dz, dw = dq
    vec = np.array([w * dx + cx * dw + cy * dz - cz * dy,
                    w * dy + cy * dw + cz * dx - cx * dz,
                    w * dz + cz * dw + cx * dy - cy * dx])
    return 2.0 * vec


# --- ground truth ------------------------------------------------------------------------
@pytest.mark.parametrize('t', [0.0, 0.37, 1.9, 4.25, 11.0])
def test_scripted_motion_rate_and_force_agree_with_its_orientation(t):
    motion = ScriptedMotion()
    state = motion.state(t)
    assert state.angular_velocity == pytest.approx(tuple(body_rate(motion, t)), abs=1e-6)
    r = quat_matrix(state.orientation)
    assert state.specific_force == pytest.approx(
        tuple(r.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])), abs=1e-9)


def test_euler_round_trip():
    for angles in [(0.1, -0.2, 0.3), (-1.2, 0.7, 3.0), (0.0, 0.0, -2.5)]:
        assert euler_from_quat(quat_from_euler(*angles)) == pytest.approx(angles)


def test_motion_file_replays_angles_with_consistent_rates(tmp_path):
    path = tmp_path / 'motion.csv'
    times = np.linspace(0.0, 4.0, 81)
    rows = ['t,roll,pitch,yaw'] + [
        f'{t},{0.2 * math.sin(t)},{0.1 * math.cos(2 * t)},{math.remainder(1.5 * t, 2 * math.pi)}'
        for t in times]
    path.write_text('\n'.join(rows) + '\n')
    motion = MotionFile(path)
    at = euler_from_quat(motion.state(1.0).orientation)
    assert at == pytest.approx((0.2 * math.sin(1.0), 0.1 * math.cos(2.0),
                                math.remainder(1.5, 2 * math.pi)), abs=1e-9)
    mid = 1.025  # inside a segment: the rate is the segment's slope, as the orientation says
    assert motion.state(mid).angular_velocity == pytest.approx(
        tuple(body_rate(motion, mid, h=1e-4)), abs=1e-6)
    assert quat_angle(motion.state(5.0).orientation, motion.state(1.0).orientation) < 1e-9


@pytest.mark.parametrize('text, words', [
    ('a,b\n1,2\n', 'header'),
    ('t,roll,pitch,yaw\n0,0,0,0\n', 'two rows'),
    ('t,roll,pitch,yaw\n0,0,0,0\n1,x,0,0\n', 'number'),
    ('t,roll,pitch,yaw\n0,0,0,0\n0,0,0,0\n', 'increase'),
    ('t,roll,pitch,yaw\n0,0,0,0\n1,nan,0,0\n', 'finite'),
])
def test_motion_file_errors_say_what_is_wrong(tmp_path, text, words):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(ValueError, match=words):
        MotionFile(path)


# --- wire format -------------------------------------------------------------------------
FRD = AxisRemap(('x', '-y', '-z'))  # the default: a forward-right-down sensor


def test_line_of_a_known_state_in_the_default_sensor_frame():
    """Yawed 90 deg left, turning left at 1 rad/s: in forward-right-down axes the turn is
    about -z and the quaternion's z part is negative; at rest the sensor reads -1 g on z."""
    state = euler_state(0.0, 0.0, math.pi / 2, 0.0, 0.0, 1.0)
    outputs = {**ALL_ON, 'magnetometer': 0, 'temperature': 0, 'timestamp': 0}
    values = [float(v) for v in format_values(state, outputs, FRD, 0)]
    s = math.sqrt(0.5)
    assert values == pytest.approx([-s, 0.0, 0.0, s, 0.0, 0.0, -1.0 / DEG_TO_RAD,
                                    0.0, 0.0, -1.0], abs=6e-3)


def test_euler_output_is_in_the_sensor_frame_in_degrees():
    state = euler_state(math.radians(10), math.radians(20), math.radians(30), 0.0, 0.0, 0.0)
    outputs = dict.fromkeys(ALL_ON, 0) | {'quaternion': 1, 'timestamp': 1}
    values = format_values(state, outputs, FRD, 42)
    assert [float(v) for v in values[:3]] == pytest.approx([10.0, -20.0, -30.0], abs=0.01)
    assert values[3] == '42'


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(all_rotation_remaps()), st.floats(0.0, 100.0))
def test_parser_recovers_the_state_the_emulator_encoded(remap, t):
    """For every mounting, emulator encoding then parser decoding is the identity (up to
    the sensor's printed precision)."""
    motion = ScriptedMotion(yaw_rate=0.9, roll_amplitude=0.6, pitch_amplitude=0.5)
    state = motion.state(t)
    parser = LineParser(ParserConfig(axis_remap=remap))
    outputs = {**ALL_ON, 'magnetometer': 0, 'temperature': 0, 'timestamp': 0}
    line = encode_line(format_values(state, outputs, parser.remap, 0))
    (body,) = LineAssembler().feed(line)
    sample = parser.parse(body)
    assert quat_angle(sample.orientation, state.orientation) < 5e-4
    assert sample.angular_velocity == pytest.approx(state.angular_velocity, abs=1e-4)
    assert sample.linear_acceleration == pytest.approx(state.specific_force, abs=6e-3)


# --- the emulator on its pty ---------------------------------------------------------------
# Every wait below ends on what arrived (a reply, a count of lines), bounded by PATIENCE: a
# loaded machine makes a test slower, never wrong. Silence is shown with a sentinel: the
# emulator answers commands in order, so nothing before the sentinel's reply means nothing
# came for the command sent ahead of it.
PATIENCE = 15.0
SENTINEL = protocol.ASCII_MODE_COMMAND  # already the mode: answered, changes nothing


def open_port(emu: EbimuEmulator) -> serial.Serial:
    port = serial.Serial(emu.path, 115200, timeout=0.05)
    port.reset_input_buffer()
    return port


class Reader:
    """The port's bytes, framed as they arrive, with every body and reply kept."""

    def __init__(self, port: serial.Serial) -> None:
        self.port, self.asm = port, LineAssembler()
        self.bodies: list[bytes] = []
        self.replies: list[str] = []

    def until(self, done: Callable[[], bool], what: str) -> None:
        end = time.monotonic() + PATIENCE
        while not done():
            assert time.monotonic() < end, f'no {what} within {PATIENCE} s'
            self.bodies += self.asm.feed(self.port.read(max(1, self.port.in_waiting)))
            self.replies += self.asm.pop_replies()

    def lines(self, count: int) -> list[bytes]:
        """The next ``count`` line bodies (at least)."""
        first = len(self.bodies)
        self.until(lambda: len(self.bodies) - first >= count, f'{count} lines')
        return self.bodies[first:]

    def command(self, text: str) -> list[str]:
        """Send ``text`` and return the replies up to the first one (the sensor's answer)."""
        first = len(self.replies)
        self.port.write(text.encode())
        self.until(lambda: len(self.replies) > first, f'reply to {text}')
        return self.replies[first:]

    def unanswered(self, text: str) -> list[str]:
        """Send ``text`` then the sentinel; the replies besides the sentinel's ``<ok>``."""
        first = len(self.replies)
        self.port.write(text.encode())
        self.command(SENTINEL)
        return self.replies[first:-1]


def test_emulator_answers_the_setup_and_streams_the_new_format(emulator):
    port = open_port(emulator)
    try:
        rd = Reader(port)
        factory = rd.lines(3)
        assert all(len(b.split(b',')) == 4 for b in factory)  # quaternion only
        for cmd in protocol.setup_commands(protocol.DEFAULT_FIELDS, 20):
            assert rd.command(cmd) == ['<ok>'], cmd
        assert rd.unanswered('<xyz9>') == []  # not a command of this sensor: no reply
        assert rd.unanswered('<sof7>') == []  # no such argument
        assert emulator.period_ms == 20
        assert rd.command('<stop>') == ['<ok>']
        stopped = len(rd.bodies)
        time.sleep(0.2)  # ten periods in which a stream that did not stop would send
        assert rd.unanswered('') == [] and len(rd.bodies) == stopped
        assert rd.command('<start>') == ['<ok>']
        bodies = rd.lines(5)
        assert all(len(b.split(b',')) == 10 for b in bodies)
    finally:
        port.close()


def test_mute_and_paused_emulator_say_nothing(emulator):
    port = open_port(emulator)
    try:
        rd = Reader(port)
        emulator.faults.mute = True
        port.write(b'<sog1>' + SENTINEL.encode())
        wait_for(lambda: emulator.commands[-2:] == ['<sog1>', SENTINEL], PATIENCE,
                 'the muted commands handled')
        emulator.faults.mute = False
        assert rd.unanswered('') == []  # the two muted commands got no reply
        emulator.pause(3600.0)
        port.write(b'<sog0>')
        wait_for(lambda: emulator.bytes_unheard >= 6, PATIENCE, 'the command at the sensor')
        emulator.pause(0.0)
        assert rd.unanswered('') == []  # unheard while paused: never answered later
        assert '<sog0>' not in emulator.commands
        rd.lines(2)  # streaming again
    finally:
        port.close()


def test_unplug_gives_the_reader_an_error_and_replug_a_new_pty_behind_the_link(emulator):
    port = open_port(emulator)
    emulator.outputs['gyro'] = 1  # a setting, kept in the sensor's memory across power
    emulator.unplug()
    assert not os.path.lexists(emulator.path)
    with pytest.raises((serial.SerialException, OSError)) as info:
        for _ in range(50):
            port.read(max(1, port.in_waiting))
    if isinstance(info.value, OSError) and not isinstance(info.value, serial.SerialException):
        assert info.value.errno == errno.EIO
    port.close()
    emulator.replug()
    assert os.path.lexists(emulator.path)
    port = open_port(emulator)
    try:
        bodies = Reader(port).lines(3)
        assert all(len(b.split(b',')) == 7 for b in bodies)
    finally:
        port.close()


def test_each_injected_fault_is_one_drop_of_its_reason(emulator):
    port = open_port(emulator)
    try:
        rd = Reader(port)
        for cmd in protocol.setup_commands(protocol.DEFAULT_FIELDS, 5):
            assert rd.command(cmd) == ['<ok>'], cmd
        parser = LineParser()
        for body in rd.lines(3):  # the reads may start inside a line
            parser.parse(body)
        asm = rd.asm
        injected_before = dict(emulator.injected)
        seen_before = {r: asm.drops[r] + parser.drops[r] for r in DropReason}
        parsed = len(rd.bodies)
        emulator.faults = Faults(garbage_probability=0.2, truncate_probability=0.1,
                                 corrupt_probability=0.2)
        rd.until(lambda: sum(emulator.injected.values()) - sum(injected_before.values()) > 40
                 and len(rd.bodies) - parsed > 200, '40 faults and 200 lines')
        emulator.faults = Faults()
        # Three clean lines after the last fault close any line it cut open; the stop's
        # reply then comes after every byte the faults wrote.
        sent = emulator.lines_sent
        wait_for(lambda: emulator.lines_sent >= sent + 3, PATIENCE, 'clean lines')
        assert rd.command('<stop>') == ['<ok>']
        samples = [s for b in rd.bodies[parsed:] if (s := parser.parse(b)) is not None]
    finally:
        port.close()
    injected = {r: emulator.injected[r] - injected_before.get(r, 0) for r in DropReason}
    seen = {r: asm.drops[r] + parser.drops[r] - seen_before[r] for r in DropReason}
    assert sum(injected.values()) > 40
    assert seen == injected
    assert len(samples) > 100


def test_emulator_cli_help_and_bad_arguments(tmp_path):
    exe = str(installed('imu_emulator'))
    done = subprocess.run([exe, '--help'], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and '--path-file' in done.stdout
    bad = subprocess.run([exe, '--garbage-prob', '2'], capture_output=True, text=True,
                         timeout=30)
    assert bad.returncode == 2 and 'garbage_probability' in bad.stderr
    motion = tmp_path / 'motion.csv'
    motion.write_text('time,roll\n0,0\n')
    bad = subprocess.run([exe, '--motion-file', str(motion)], capture_output=True, text=True,
                         timeout=30)
    assert bad.returncode == 2 and 'header' in bad.stderr


def test_emulator_cli_writes_its_path_and_streams(tmp_path):
    path_file = tmp_path / 'port'
    proc = subprocess.Popen([str(installed('imu_emulator')), '--path-file', str(path_file),
                             '--duration', '3'], stderr=subprocess.PIPE, text=True)
    try:
        wait_for(path_file.exists, 10.0, 'the emulator path file')
        port = serial.Serial(path_file.read_text().strip(), 115200, timeout=0.05)
        Reader(port).lines(5)
        port.close()
        assert proc.wait(timeout=15) == 0
        assert 'sent' in proc.stderr.read()
    finally:
        proc.kill()
        proc.wait()
