"""Unit tests of the EBIMU protocol vocabulary, the line assembler, the parser and the remap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from imu_test_helpers import all_rotation_remaps, quat_matrix

from hexapod_imu import protocol
from hexapod_imu.motion import quat_from_euler
from hexapod_imu.parser import (DEG_TO_RAD, STANDARD_GRAVITY, AxisRemap, DropReason,
                                LineAssembler, LineParser, ParserConfig, ParserConfigError,
                                RemapError, total_drops)

#: docs/design.md §8 layout: qz, qy, qx, qw, gx, gy, gz (deg/s), ax, ay, az (g).
LINE = b'*-0.0885,0.3304,0.2432,0.9077,1.20,-0.45,0.33,-0.643,0.383,0.663\r\n'
BODY = LINE[1:-2]


def identity_parser(**kw) -> LineParser:
    return LineParser(ParserConfig(axis_remap=('x', 'y', 'z'), **kw))


# --- protocol ------------------------------------------------------------------------------
def test_setup_commands_of_the_design_field_set():
    assert protocol.setup_commands(protocol.DEFAULT_FIELDS, 20) == [
        '<soc1>', '<sof2>', '<sog1>', '<soa1>', '<som0>', '<sot0>', '<sots0>', '<sor20>']


def test_setup_commands_switch_off_what_is_not_listed():
    commands = protocol.setup_commands(('quaternion', 'timestamp'), 10)
    assert '<sog0>' in commands and '<soa0>' in commands and '<sots1>' in commands
    assert commands[-1] == '<sor10>'


@pytest.mark.parametrize('fields, words', [
    (('gyro', 'quaternion'), 'must start with quaternion'),
    (('quaternion', 'accel', 'gyro'), 'wire order'),
    (('quaternion', 'gyro', 'gyro'), 'twice'),
    (('quaternion', 'euler'), 'unknown output block'),
    ((), 'must start with quaternion'),
])
def test_bad_field_sets_are_refused_with_the_reason(fields, words):
    with pytest.raises(protocol.ProtocolError, match=words):
        protocol.validate_fields(fields)


@pytest.mark.parametrize('period', [0, 1001, 20.0, True, -5])
def test_bad_output_periods_are_refused(period):
    with pytest.raises(protocol.ProtocolError, match='milliseconds'):
        protocol.period_command(period)


def test_split_command():
    assert protocol.split_command('<sots1>') == ('sots', 1)
    assert protocol.split_command('<stop>') == ('stop', None)
    with pytest.raises(protocol.ProtocolError):
        protocol.split_command('sof2')


# --- parsing values and units --------------------------------------------------------------
def test_design_line_in_identity_remap_reorders_and_converts_units():
    parser = identity_parser()
    sample = parser.parse(BODY)
    norm = math.sqrt(0.0885 ** 2 + 0.3304 ** 2 + 0.2432 ** 2 + 0.9077 ** 2)
    assert sample.orientation == pytest.approx(
        (0.2432 / norm, 0.3304 / norm, -0.0885 / norm, 0.9077 / norm), abs=1e-12)
    assert sample.angular_velocity == pytest.approx(
        (1.20 * DEG_TO_RAD, -0.45 * DEG_TO_RAD, 0.33 * DEG_TO_RAD), abs=1e-12)
    assert sample.linear_acceleration == pytest.approx(
        (-0.643 * STANDARD_GRAVITY, 0.383 * STANDARD_GRAVITY, 0.663 * STANDARD_GRAVITY))
    assert parser.lines_ok == 1 and sum(parser.drops.values()) == 0


def test_default_remap_turns_forward_right_down_into_rep103():
    sample = LineParser().parse(b'0,0,0,1,10.0,20.0,30.0,0.0,0.0,-1.0')
    assert sample.angular_velocity == pytest.approx(
        (10 * DEG_TO_RAD, -20 * DEG_TO_RAD, -30 * DEG_TO_RAD))
    # A level sensor whose z points down measures specific force -1 g on z: +g up in REP-103.
    assert sample.linear_acceleration == pytest.approx((0.0, 0.0, STANDARD_GRAVITY))


def test_optional_blocks_are_parsed():
    parser = LineParser(ParserConfig(
        fields=('quaternion', 'gyro', 'magnetometer', 'temperature', 'timestamp'),
        axis_remap=('x', 'y', 'z')))
    sample = parser.parse(b'0,0,0,1,1,2,3,0.1,0.2,0.3,25.5,12345')
    assert sample.linear_acceleration is None
    assert sample.magnetometer == (0.1, 0.2, 0.3)
    assert sample.temperature == 25.5 and sample.sensor_time_ms == 12345.0


def test_slightly_off_quaternion_is_renormalised_and_a_bad_one_dropped():
    parser = identity_parser(quaternion_tolerance=0.01)
    sample = parser.parse(b'0,0,0,1.005,0,0,0,0,0,1')
    assert sample.orientation == (0.0, 0.0, 0.0, 1.0)
    assert parser.parse(b'0,0,0,1.02,0,0,0,0,0,1') is None
    assert parser.parse(b'0,0,0,0,0,0,0,0,0,1') is None
    assert parser.drops[DropReason.BAD_QUATERNION] == 2


@pytest.mark.parametrize('body, reason', [
    (b'1,2,3', DropReason.FIELD_COUNT),
    (BODY + b',', DropReason.FIELD_COUNT),
    (BODY.replace(b'1.20', b'1.2x'), DropReason.NOT_NUMERIC),
    (BODY.replace(b'1.20', b''), DropReason.NOT_NUMERIC),
    (BODY.replace(b'1.20', b' 1.2'), DropReason.NOT_NUMERIC),
    (BODY.replace(b'1.20', b'1_2'), DropReason.NOT_NUMERIC),
    (BODY.replace(b'1.20', b'\xff\xfe'), DropReason.NOT_NUMERIC),
    (BODY.replace(b'1.20', b'nan'), DropReason.NON_FINITE),
    (BODY.replace(b'1.20', b'-Infinity'), DropReason.NON_FINITE),
    (BODY.replace(b'1.20', b'1e999'), DropReason.NON_FINITE),
    (BODY.replace(b'1.20', b'2500'), DropReason.OUT_OF_RANGE),
    (BODY.replace(b'0.663', b'-17'), DropReason.OUT_OF_RANGE),
    (BODY.replace(b'0.9077', b'0.5'), DropReason.BAD_QUATERNION),
])
def test_each_bad_line_is_dropped_under_its_reason(body, reason):
    parser = LineParser()
    assert parser.parse(body) is None
    assert parser.drops[reason] == 1
    assert sum(parser.drops.values()) == 1 and parser.lines_ok == 0


# --- framing -------------------------------------------------------------------------------
def test_assembler_frames_lines_replies_and_noise():
    asm = LineAssembler()
    stream = (b'\x00\x13noise' + LINE + b'<ok>\r\n' + LINE[:30] + LINE
              + b'<ok>' + LINE + b'*1,2<sor20' + LINE)
    bodies = asm.feed(stream)
    assert bodies == [BODY] * 4
    assert asm.pop_replies() == ['<ok>', '<ok>']
    assert asm.drops[DropReason.GARBAGE] == 2  # the noise, the unclosed '<sor20'
    assert asm.drops[DropReason.TRUNCATED] == 2  # LINE[:30] and '*1,2' cut by '*' and '<'


def test_assembler_is_independent_of_chunking():
    stream = b'xx' + LINE * 3 + b'<ok>' + LINE[:20] + LINE + b'yy\r\n'
    whole = LineAssembler()
    expected = whole.feed(stream)
    byte_by_byte = LineAssembler()
    got = [body for i in range(len(stream)) for body in byte_by_byte.feed(stream[i:i + 1])]
    assert got == expected == [BODY] * 4
    assert byte_by_byte.drops == whole.drops
    assert byte_by_byte.pop_replies() == whole.pop_replies() == ['<ok>']


def test_reply_without_line_end_is_seen_at_once():
    """Set-up replies arrive while the stream is stopped, maybe without CR LF after them."""
    asm = LineAssembler()
    assert asm.feed(b'<ok>') == []
    assert asm.pop_replies() == ['<ok>']


def test_overlong_line_is_dropped_and_the_buffer_stays_bounded():
    asm = LineAssembler(max_line_length=64)
    asm.feed(b'*' + b'1' * 10000)
    assert len(asm._tail) <= 66
    assert asm.feed(b'\r\n' + LINE) == [BODY]
    assert asm.drops[DropReason.TOO_LONG] == 1  # counted once, when the run ended


def test_reset_counts_the_partial_line():
    asm = LineAssembler()
    asm.feed(LINE[:25])
    asm.reset()
    assert asm.drops[DropReason.TRUNCATED] == 1
    assert asm.feed(LINE) == [BODY]


def test_total_drops_has_every_reason():
    parser = LineParser()
    parser.parse(b'1,2')
    merged = total_drops(LineAssembler().drops, parser.drops)
    assert set(merged) == {r.value for r in DropReason}
    assert merged['field_count'] == 1


# --- remap ---------------------------------------------------------------------------------
def test_exactly_the_24_rotations_are_accepted():
    remaps = all_rotation_remaps()
    assert len(remaps) == 24
    for spec in remaps:
        assert np.linalg.det(np.array(AxisRemap(spec).matrix())) == pytest.approx(1.0)


@pytest.mark.parametrize('spec, words', [
    (('x', 'y', '-z'), 'reflection'),
    (('x', 'x', 'z'), 'each of x, y, z once'),
    (('x', 'y'), '3 entries'),
    (('x', 'up', 'z'), 'not one of'),
])
def test_bad_remaps_are_refused_with_the_reason(spec, words):
    with pytest.raises(RemapError, match=words):
        AxisRemap(spec)


@pytest.mark.parametrize('spec', all_rotation_remaps())
def test_quaternion_remap_is_the_change_of_frame(spec):
    """Remapping the vector part equals R_rep103 = M R_sensor M^T, for every rotation M."""
    remap = AxisRemap(spec)
    m = np.array(remap.matrix())
    q_sensor = quat_from_euler(0.3, -0.4, 1.1)
    vx, vy, vz = remap.apply(q_sensor[:3])
    assert quat_matrix((vx, vy, vz, q_sensor[3])) == pytest.approx(
        m @ quat_matrix(q_sensor) @ m.T, abs=1e-12)
    v = (0.1, -2.0, 3.5)
    assert remap.invert(remap.apply(v)) == pytest.approx(v)
    assert remap.apply(v) == pytest.approx(tuple(m @ np.array(v)))


def test_parser_config_errors_name_the_setting():
    with pytest.raises(ParserConfigError, match='quaternion_tolerance'):
        ParserConfig(quaternion_tolerance=2.0)
    with pytest.raises(ParserConfigError, match='wire order'):
        ParserConfig(fields=('quaternion', 'accel', 'gyro'))
    with pytest.raises(RemapError):
        ParserConfig(axis_remap=('y', 'x', 'z'))
