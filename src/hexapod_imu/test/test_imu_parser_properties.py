"""Property tests of the framing and the parser with thousands of random and mutated inputs.

Properties: nothing raises; every line is either a sample or one counted drop; no sample
has a non-unit quaternion, a non-finite value or a value beyond the bounds; the result does
not depend on how the reads chunked the stream; an untouched line always parses.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexapod_imu.parser import (DropReason, LineAssembler, LineParser, ParserConfig,
                                STANDARD_GRAVITY)

CONFIG = ParserConfig()
UNBOUNDED = ParserConfig(max_line_length=4096)
MAX_RATE = CONFIG.max_gyro_dps * math.pi / 180.0
MAX_ACCEL = CONFIG.max_accel_g * STANDARD_GRAVITY
PROFILE = settings(max_examples=1000, deadline=None,
                   suppress_health_check=[HealthCheck.too_slow])


def check_sample(sample) -> None:
    values = (*sample.orientation, *sample.angular_velocity, *sample.linear_acceleration)
    assert all(math.isfinite(v) for v in values)
    assert abs(math.sqrt(sum(c * c for c in sample.orientation)) - 1.0) < 1e-9
    assert max(map(abs, sample.angular_velocity)) <= MAX_RATE * (1 + 1e-12)
    assert max(map(abs, sample.linear_acceleration)) <= MAX_ACCEL * (1 + 1e-12)


def run(chunks: list[bytes], config: ParserConfig = CONFIG
        ) -> tuple[list, LineAssembler, LineParser]:
    asm, parser = LineAssembler(config.max_line_length), LineParser(config)
    samples = []
    for chunk in chunks:
        for body in asm.feed(chunk):
            sample = parser.parse(body)
            if sample is not None:
                check_sample(sample)
                samples.append(sample)
    return samples, asm, parser


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    return [data[a:b] for a, b in zip(points, points[1:])]


@st.composite
def valid_line(draw) -> bytes:
    """A line the sensor could send: a unit quaternion, in-range gyro and accel."""
    q = [draw(st.floats(-1.0, 1.0)) for _ in range(4)]
    norm = math.sqrt(sum(c * c for c in q))
    if norm < 0.1:
        q, norm = [0.0, 0.0, 0.0, 1.0], 1.0
    gyro = [draw(st.floats(-1999.0, 1999.0)) for _ in range(3)]
    accel = [draw(st.floats(-15.9, 15.9)) for _ in range(3)]
    values = [f'{c / norm:.4f}' for c in q] + [f'{g:.2f}' for g in gyro] + \
        [f'{a:.3f}' for a in accel]
    return b'*' + ','.join(values).encode() + b'\r\n'


#: Bytes a mutation may put into a line body: anything but the framing bytes.
BODY_BYTES = st.integers(0, 255).filter(lambda b: b not in b'*<\n')


@st.composite
def mutated(draw, line: bytes) -> tuple[bytes, bool]:
    """``line`` with a few in-body edits (insert, delete, replace); True if untouched."""
    body = bytearray(line[1:-2])
    edits = draw(st.integers(0, 3))
    for _ in range(edits):
        kind = draw(st.sampled_from(('insert', 'delete', 'replace')))
        at = draw(st.integers(0, max(0, len(body) - 1)))
        if kind == 'insert':
            body.insert(at, draw(BODY_BYTES))
        elif kind == 'delete' and body:
            del body[at]
        elif body:
            body[at] = draw(BODY_BYTES)
    return b'*' + bytes(body) + b'\r\n', bytes(body) == line[1:-2]


@PROFILE
@given(st.binary(max_size=600), st.lists(st.integers(0, 600), max_size=8))
def test_random_bytes_never_raise_or_emit_a_bad_sample(data, cuts):
    run(chunked(data, cuts))


@PROFILE
@given(st.lists(valid_line(), min_size=1, max_size=6), st.binary(max_size=40),
       st.lists(st.integers(0, 1000), max_size=8))
def test_noise_between_good_lines_never_costs_a_good_line(lines, noise, cuts):
    """Noise ending in a line end, then good lines: every good line comes out."""
    stream = noise + b'\r\n' + b''.join(lines)
    samples, _, parser = run(chunked(stream, cuts))
    assert len(samples) >= len(lines)


@PROFILE
@given(st.data(), st.lists(valid_line(), min_size=1, max_size=8),
       st.lists(st.integers(0, 2000), max_size=10))
def test_every_mutated_line_is_a_sample_or_one_counted_drop(data, lines, cuts):
    edited = [data.draw(mutated(line)) for line in lines]
    stream = b''.join(line for line, _ in edited)
    samples, asm, parser = run(chunked(stream, cuts))
    drops = sum(asm.drops.values()) + sum(parser.drops.values())
    assert parser.lines_ok == len(samples)
    assert len(samples) + drops == len(lines)
    assert len(samples) >= sum(untouched for _, untouched in edited)


def assert_same_result(stream: bytes, cuts: list[int], config: ParserConfig) -> None:
    """Fed whole or in chunks: the same samples, replies and counts (tail flushed)."""
    whole, asm_a, parser_a = run([stream], config)
    split, asm_b, parser_b = run(chunked(stream, cuts), config)
    assert split == whole
    asm_a.reset()
    asm_b.reset()
    assert asm_a.drops == asm_b.drops and parser_a.drops == parser_b.drops
    assert asm_a.pop_replies() == asm_b.pop_replies()


#: Framing bytes and runs longer than CONFIG's line bound (a line, noise, a reply).
FRAMING = st.sampled_from([b'<ok>', b'\r\n', b'*', b'<', b'>', b'*' + b'1' * 300,
                           b'x' * 300, b' ' * 300, b'<' + b'k' * 300 + b'>'])


@PROFILE
@given(st.lists(st.one_of(valid_line(), st.binary(max_size=30), FRAMING), max_size=12),
       st.lists(st.integers(0, 4000), max_size=10))
def test_result_does_not_depend_on_chunking(pieces, cuts):
    """Exact, with the unbounded buffer and with the bounded one: a run that outgrows the
    buffer is counted once, when it ends, however the reads cut it."""
    stream = b''.join(pieces)
    assert_same_result(stream, cuts, UNBOUNDED)
    assert_same_result(stream, cuts, CONFIG)


def test_a_long_run_without_line_end_counts_once_however_it_is_read():
    stream = b'*' + b'1' * 5000 + b'\r\n' + b'noise' * 1000 + b'\r\n'
    for size in (1, 7, 64, 300, len(stream)):
        _, asm, _ = run([stream[i:i + size] for i in range(0, len(stream), size)])
        assert asm.drops[DropReason.TOO_LONG] == 1, size
        assert asm.drops[DropReason.GARBAGE] == 1, size


@PROFILE
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                          st.integers(-10 ** 30, 10 ** 30)), min_size=10, max_size=10))
def test_any_ten_numbers_give_a_checked_sample_or_a_reason(values):
    body = ','.join(repr(v) if isinstance(v, float) else str(v) for v in values).encode()
    parser = LineParser(CONFIG)
    sample = parser.parse(body)
    if sample is None:
        assert sum(parser.drops.values()) == 1
    else:
        check_sample(sample)
        assert sum(parser.drops.values()) == 0
    finite = all(math.isfinite(float(v)) for v in values)
    if not finite:
        assert sample is None
        assert parser.drops[DropReason.NON_FINITE] + parser.drops[DropReason.NOT_NUMERIC] == 1
