"""EBIMU ASCII line parsing: byte framing, value checks, units and the axis remap to REP-103.

No I/O and no rclpy: ``LineAssembler`` is fed the bytes a serial read returned and gives
back complete line bodies and command replies; ``LineParser`` turns one body into an
``ImuSample`` in REP-103 SI units or drops it. Nothing here raises on bad input: every
dropped line is counted under a ``DropReason``, because a driver that throws on a noisy
byte takes the robot's only attitude sensor down with it.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
from collections import Counter

from hexapod_imu import protocol

#: Standard acceleration of gravity (m/s^2), the g of the accelerometer output
#: (CGPM 1901; ISO 80000-3).
STANDARD_GRAVITY = 9.80665
DEG_TO_RAD = math.pi / 180.0

_AXES = 'xyz'
_REMAP_ENTRY_RE = re.compile(r'([+-]?)([xyz])')
#: Bytes a well-formed value list is made of; anything else is checked the slow way.
_NUMERIC_BYTES = b'0123456789.,+-eE'
_LINE_START = protocol.LINE_START
_REPLY_OPEN = ord('<')
_NON_FINITE_WORDS = frozenset({'nan', '+nan', '-nan', 'inf', '+inf', '-inf',
                               'infinity', '+infinity', '-infinity'})


class DropReason(str, enum.Enum):
    """Why a line was dropped (the diagnostic key is the value)."""

    GARBAGE = 'garbage'  #: bytes outside any ``*...`` line or reply
    TRUNCATED = 'truncated'  #: a line cut short: a new ``*`` came before its end
    TOO_LONG = 'too_long'  #: no line end within the maximum line length
    FIELD_COUNT = 'field_count'  #: not the configured number of values
    NOT_NUMERIC = 'not_numeric'  #: a value that is not a plain decimal number
    NON_FINITE = 'non_finite'  #: NaN or infinity
    BAD_QUATERNION = 'bad_quaternion'  #: quaternion norm outside 1 +- tolerance
    OUT_OF_RANGE = 'out_of_range'  #: gyro or accel beyond the configured bounds


class RemapError(ValueError):
    """An axis remap that is not a proper signed permutation."""


class ParserConfigError(ValueError):
    """A parser configuration that cannot describe a real sensor stream."""


@dataclasses.dataclass(frozen=True)
class AxisRemap:
    """Signed axis permutation from the sensor frame to REP-103 (x forward, y left, z up).

    ``spec[i]`` names the sensor axis that becomes output axis ``i``: ``('x', '-y', '-z')``
    means ``out = (s_x, -s_y, -s_z)``, the change from a forward-right-down sensor frame to
    forward-left-up. The remap must be a rotation (determinant +1), so that it maps a
    right-handed frame to a right-handed frame; a reflection would turn every rotation
    reported by the sensor into its mirror image, which no physical mounting produces.
    """

    spec: tuple[str, str, str]
    index: tuple[int, int, int] = dataclasses.field(init=False)
    sign: tuple[float, float, float] = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        spec = tuple(str(s).strip().lower() for s in self.spec)
        if len(spec) != 3:
            raise RemapError(f'axis remap needs 3 entries like [x, -y, -z], got {list(spec)}')
        index, sign = [], []
        for entry in spec:
            match = _REMAP_ENTRY_RE.fullmatch(entry)
            if match is None:
                raise RemapError(
                    f'axis remap entry {entry!r} is not one of x, y, z with an optional sign')
            sign.append(-1.0 if match.group(1) == '-' else 1.0)
            index.append(_AXES.index(match.group(2)))
        if sorted(index) != [0, 1, 2]:
            raise RemapError(f'axis remap {list(spec)} must use each of x, y, z once')
        if self._determinant(index, sign) < 0.0:
            raise RemapError(
                f'axis remap {list(spec)} is a reflection (determinant -1); flip the sign '
                f'of one more axis to make it a rotation')
        object.__setattr__(self, 'spec', spec)
        object.__setattr__(self, 'index', tuple(index))
        object.__setattr__(self, 'sign', tuple(sign))

    @staticmethod
    def _determinant(index: list[int], sign: list[float]) -> float:
        inversions = sum(1 for i in range(3) for j in range(i + 1, 3) if index[i] > index[j])
        return (-1.0) ** inversions * sign[0] * sign[1] * sign[2]

    def matrix(self) -> list[list[float]]:
        """The 3x3 matrix ``M`` with ``v_rep103 = M v_sensor``."""
        rows = [[0.0, 0.0, 0.0] for _ in range(3)]
        for i in range(3):
            rows[i][self.index[i]] = self.sign[i]
        return rows

    def apply(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        """Map a sensor-frame vector to REP-103."""
        (i0, i1, i2), (s0, s1, s2) = self.index, self.sign
        return (s0 * v[i0], s1 * v[i1], s2 * v[i2])

    def invert(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        """Map a REP-103 vector back to the sensor frame (the emulator's direction)."""
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            out[self.index[i]] = self.sign[i] * v[i]
        return (out[0], out[1], out[2])


#: Valid range of each numeric ParserConfig field (also the node's parameter ranges).
CONFIG_BOUNDS: dict[str, tuple[float, float]] = {
    'quaternion_tolerance': (1e-6, 0.5),
    'max_gyro_dps': (1.0, 1e5),
    'max_accel_g': (0.5, 1e3),
}


@dataclasses.dataclass(frozen=True)
class ParserConfig:
    """What the line parser expects and how strictly it checks it."""

    fields: tuple[str, ...] = protocol.DEFAULT_FIELDS
    axis_remap: tuple[str, str, str] = ('x', '-y', '-z')
    #: Largest accepted |norm - 1| of the quaternion before it is renormalised. The sensor
    #: prints 4 decimals, so a good quaternion is within about 2e-4 of unit norm.
    quaternion_tolerance: float = 0.01
    #: Bounds beyond which a gyro or accel value cannot be a reading (deg/s, g).
    max_gyro_dps: float = 2000.0
    max_accel_g: float = 16.0
    #: Longest line body accepted (bytes); a full 15-value line is about 110 bytes.
    max_line_length: int = 256

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, 'fields', protocol.validate_fields(self.fields))
        except protocol.ProtocolError as exc:
            raise ParserConfigError(f'fields: {exc}') from None
        AxisRemap(self.axis_remap)  # raises RemapError with the reason
        object.__setattr__(self, 'axis_remap', tuple(self.axis_remap))
        for name, (lo, hi) in CONFIG_BOUNDS.items():
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise ParserConfigError(f'{name} must be a number in [{lo}, {hi}], got {value!r}')
        if not isinstance(self.max_line_length, int) or not 32 <= self.max_line_length <= 4096:
            raise ParserConfigError(
                f'max_line_length must be an integer in [32, 4096], got {self.max_line_length!r}')


@dataclasses.dataclass(frozen=True, slots=True)
class ImuSample:
    """One parsed line in REP-103 SI units; a field the sensor does not send is None.

    ``orientation`` is (x, y, z, w), unit norm, body in world. ``angular_velocity`` is in
    rad/s and ``linear_acceleration`` in m/s^2 (+g up at rest), both in the body frame.
    """

    orientation: tuple[float, float, float, float]
    angular_velocity: tuple[float, float, float] | None = None
    linear_acceleration: tuple[float, float, float] | None = None
    magnetometer: tuple[float, float, float] | None = None
    temperature: float | None = None
    sensor_time_ms: float | None = None


class LineAssembler:
    """Incremental framing of the byte stream into line bodies and command replies.

    A line body is what lies between ``*`` and ``\\n`` (trailing ``\\r`` removed). A reply
    is a ``<...>`` token outside a line. Everything else is dropped and counted in
    ``drops``, once per run: noise between lines, a line cut short by a new ``*`` or ``<``
    (or by a lost port), a line or reply longer than ``max_line_length``. Bytes are kept
    across calls and a run that outgrows the buffer is counted when it ends, by what ended
    it, so lines, replies and counts do not depend on how the reads chunked the stream.
    """

    def __init__(self, max_line_length: int = 256) -> None:
        self.max_line_length = max_line_length
        self.drops: Counter[DropReason] = _zero_counts()
        self.replies: list[str] = []
        self._tail = b''
        #: The open run outgrew the buffer and its bytes are being skipped: it started
        #: with ``*`` or ``<``, or is noise (b''); None when no run is being skipped.
        self._skipping: bytes | None = None
        self._skipped_content = False  # the skipped noise was not only whitespace

    def feed(self, data: bytes) -> list[bytes]:
        """Add ``data``; return the line bodies it completed, oldest first."""
        if self._skipping is not None:
            data = self._skip(data)
        parts = (self._tail + data).split(b'\n')
        self._tail = parts.pop()
        lines: list[bytes] = []
        for part in parts:
            body = self._scan(part.rstrip(b'\r'))
            if body is not None:
                lines.append(body)
        self._trim_tail()
        return lines

    def reset(self, count: bool = True) -> None:
        """Forget the buffered partial line: counted when the port was lost (``count``),
        not when the caller chose to cut the stream (a stop, a new set-up)."""
        tail, self._tail = self._tail, b''
        skipping, self._skipping = self._skipping, None
        if not count:
            return
        if skipping is not None:
            self._count_open(skipping, self._skipped_content, ended_by_newline=False)
            return
        last = _last_mark(tail)
        if last > 0:
            self._scan(tail[:last], cut=True)
            tail = tail[last:]
        self._count_open(tail[:1] if last >= 0 else b'', bool(tail.strip()),
                         ended_by_newline=False)

    def pop_replies(self) -> list[str]:
        """Return and clear the replies seen so far."""
        replies, self.replies = self.replies, []
        return replies

    def _count_open(self, start: bytes, content: bool, ended_by_newline: bool) -> None:
        """Count an unfinished run that ends now (its bytes are gone)."""
        if start == _LINE_START:
            self.drops[DropReason.TOO_LONG if ended_by_newline else DropReason.TRUNCATED] += 1
        elif start == b'<' or content:
            self.drops[DropReason.GARBAGE] += 1

    def _skip(self, data: bytes) -> bytes:
        """Drop the rest of the run that outgrew the buffer; return what follows it."""
        ends = [i for i in (data.find(b'\n'), _next_mark(data, 0)) if 0 <= i < len(data)]
        if self._skipping == b'<' and b'>' in data:
            ends.append(data.index(b'>'))
        if not ends:
            self._skipped_content = self._skipped_content or bool(data.strip())
            return b''
        end = min(ends)
        self._skipped_content = self._skipped_content or bool(data[:end].strip())
        self._count_open(self._skipping or b'', self._skipped_content,
                         ended_by_newline=data[end:end + 1] == b'\n')
        self._skipping = None
        return data[end + 1:] if data[end:end + 1] == b'>' else data[end:]

    def _scan(self, segment: bytes, cut: bool = False) -> bytes | None:
        """Split one newline-free segment; return the line body it ends with, if any.

        ``cut``: the segment is followed by a ``*`` or ``<``, not by a line end, so a line
        it ends with was cut short.
        """
        pos, end, body = 0, len(segment), None
        while pos < end:
            mark = _next_mark(segment, pos)
            if segment[pos:mark].strip():
                self.drops[DropReason.GARBAGE] += 1
            if mark == end:
                break
            if segment[mark] == _REPLY_OPEN:
                close = segment.find(b'>', mark + 1)
                stop = _next_mark(segment, mark + 1)
                if close < 0 or stop < close or close - mark - 1 > self.max_line_length:
                    self.drops[DropReason.GARBAGE] += 1
                    pos = stop if close < 0 or stop < close else close + 1
                    continue
                self.replies.append(segment[mark:close + 1].decode('ascii', 'replace'))
                pos = close + 1
                continue
            stop = _next_mark(segment, mark + 1)
            if stop < end or cut:
                self.drops[DropReason.TRUNCATED] += 1
            elif end - mark - 1 > self.max_line_length:
                self.drops[DropReason.TOO_LONG] += 1
            else:
                body = segment[mark + 1:]
            pos = stop
        return body

    def _trim_tail(self) -> None:
        """Count what is complete in the tail now and keep the tail bounded.

        The runs before the tail's last ``*`` or ``<`` are complete (a mark ended them),
        so they are counted at once; a reply that is complete goes out at once (set-up
        replies may come without a line end). What stays is one open run.
        """
        tail = self._tail
        last = _last_mark(tail)
        if last > 0:
            self._scan(tail[:last], cut=True)
            tail = tail[last:]
        close = tail.find(b'>') if tail[:1] == b'<' else -1
        if close > 0:
            self._scan(tail[:close + 1])
            tail = tail[close + 1:]
        if len(tail) > self.max_line_length + 2:  # the open run is too long: skip it
            self._skipping = tail[:1] if tail[:1] in (_LINE_START, b'<') else b''
            self._skipped_content = bool(tail.strip())
            tail = b''
        self._tail = tail


def _last_mark(segment: bytes) -> int:
    """Index of the last ``*`` or ``<`` in ``segment`` (-1 if none)."""
    return max(segment.rfind(_LINE_START), segment.rfind(b'<'))


def _next_mark(segment: bytes, pos: int) -> int:
    """Index of the next ``*`` or ``<`` at or after ``pos`` (``len(segment)`` if none)."""
    star = segment.find(_LINE_START, pos)
    lt = segment.find(b'<', pos)
    if star < 0:
        return lt if lt >= 0 else len(segment)
    return star if lt < 0 else min(star, lt)


class LineParser:
    """Parse line bodies (``qz,qy,qx,qw,gx,...``) into ``ImuSample`` in REP-103 SI units."""

    def __init__(self, config: ParserConfig | None = None) -> None:
        self.config = config or ParserConfig()
        self.remap = AxisRemap(self.config.axis_remap)
        self.drops: Counter[DropReason] = _zero_counts()
        self.lines_ok = 0
        self._count = protocol.field_count(self.config.fields)
        offsets, at = {}, 0
        for name in self.config.fields:
            offsets[name] = at
            at += protocol.BLOCK_BY_NAME[name].size
        self._offsets = offsets
        self._max_gyro = self.config.max_gyro_dps
        self._max_accel = self.config.max_accel_g

    def parse(self, body: bytes) -> ImuSample | None:
        """Return the sample of one line body, or None (and count why) if it is unusable."""
        values = self._values(body)
        if values is None:
            return None
        sample = self._sample(values)
        if sample is not None:
            self.lines_ok += 1
        return sample

    def _drop(self, reason: DropReason) -> None:
        self.drops[reason] += 1

    def _values(self, body: bytes) -> list[float] | None:
        tokens = body.split(b',')
        if len(tokens) != self._count:
            self._drop(DropReason.FIELD_COUNT)
            return None
        strict = not body.translate(None, _NUMERIC_BYTES)
        try:
            values = [float(t) for t in tokens]
        except ValueError:
            self._drop(DropReason.NOT_NUMERIC)
            return None
        if not strict:
            # float() also takes ' 1', '1_0' and 'nan'; only NaN/inf spellings get their own
            # reason, every other token that is not a plain decimal number is noise.
            words = {t.strip().lower().decode('ascii', 'replace') for t in tokens
                     if t.translate(None, _NUMERIC_BYTES)}
            self._drop(DropReason.NON_FINITE if words <= _NON_FINITE_WORDS
                       else DropReason.NOT_NUMERIC)
            return None
        if not all(map(math.isfinite, values)):
            self._drop(DropReason.NON_FINITE)
            return None
        return values

    def _sample(self, v: list[float]) -> ImuSample | None:
        off = self._offsets
        q = off['quaternion']
        qz, qy, qx, qw = v[q], v[q + 1], v[q + 2], v[q + 3]
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if abs(norm - 1.0) > self.config.quaternion_tolerance:
            self._drop(DropReason.BAD_QUATERNION)
            return None
        vx, vy, vz = self.remap.apply((qx / norm, qy / norm, qz / norm))
        orientation = (vx, vy, vz, qw / norm)
        gyro = accel = mag = None
        if 'gyro' in off:
            g = v[off['gyro']:off['gyro'] + 3]
            if max(map(abs, g)) > self._max_gyro:
                self._drop(DropReason.OUT_OF_RANGE)
                return None
            gyro = self.remap.apply((g[0] * DEG_TO_RAD, g[1] * DEG_TO_RAD, g[2] * DEG_TO_RAD))
        if 'accel' in off:
            a = v[off['accel']:off['accel'] + 3]
            if max(map(abs, a)) > self._max_accel:
                self._drop(DropReason.OUT_OF_RANGE)
                return None
            accel = self.remap.apply(
                (a[0] * STANDARD_GRAVITY, a[1] * STANDARD_GRAVITY, a[2] * STANDARD_GRAVITY))
        if 'magnetometer' in off:
            m = v[off['magnetometer']:off['magnetometer'] + 3]
            mag = self.remap.apply((m[0], m[1], m[2]))
        return ImuSample(
            orientation=orientation,
            angular_velocity=gyro,
            linear_acceleration=accel,
            magnetometer=mag,
            temperature=v[off['temperature']] if 'temperature' in off else None,
            sensor_time_ms=v[off['timestamp']] if 'timestamp' in off else None,
        )


def _zero_counts() -> Counter[DropReason]:
    """A counter with every reason present, so readers on other threads see a fixed key set."""
    return Counter({reason: 0 for reason in DropReason})


def total_drops(*counters: Counter[DropReason]) -> dict[str, int]:
    """Merge drop counters into ``{reason: count}`` with every reason present."""
    merged = {reason.value: 0 for reason in DropReason}
    for counter in counters:
        for reason, count in counter.items():
            merged[reason.value] += count
    return merged
