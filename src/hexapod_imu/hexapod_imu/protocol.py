"""EBIMU-9DOFV5 ASCII protocol vocabulary: output blocks, set-up commands and replies.

Pure data and pure functions (no I/O, no rclpy), shared by the parser, the serial session
and the emulator so that the three cannot disagree on the wire format.

The sensor streams ``*v1,v2,...\\r\\n`` lines. Which values a line carries is set by
``<soX n>`` commands; the values always come in the sensor's fixed block order below,
whatever order the commands were sent in. A command is answered by ``<ok>`` (the reply can
land between data lines, since the stream does not stop for a command). Settings are kept in
the sensor's non-volatile memory. Sources: docs/design.md §8; E2BOX EBIMU command usage in
public drivers (see the package README).
"""

from __future__ import annotations

import dataclasses
import re

#: Line start and end on the wire.
LINE_START = b'*'
LINE_END = b'\r\n'
#: The reply to an accepted command.
REPLY_OK = '<ok>'
#: Stop and start the output stream.
CMD_STOP = '<stop>'
CMD_START = '<start>'


@dataclasses.dataclass(frozen=True)
class Block:
    """One output block: its values on the wire and the command that switches it."""

    name: str
    size: int  #: number of comma-separated values
    command: str  #: command stem, sent as ``<{command}{n}>``
    on: int  #: argument that switches this block on
    off: int | None  #: argument that switches it off; None when it cannot be switched off


#: Output blocks in the order the sensor writes them on a line.
#: ``quaternion`` is the attitude block in (z, y, x, w) order; the attitude block cannot be
#: switched off (``<sof1>`` would select Euler angles instead, which this package refuses).
#: ``gyro`` is in deg/s, ``accel`` is the raw accelerometer (``<soa1>``) in g,
#: ``magnetometer`` and ``temperature`` are parsed and checked but not published,
#: ``timestamp`` is the sensor's millisecond counter.
BLOCKS: tuple[Block, ...] = (
    Block('quaternion', 4, 'sof', on=2, off=None),
    Block('gyro', 3, 'sog', on=1, off=0),
    Block('accel', 3, 'soa', on=1, off=0),
    Block('magnetometer', 3, 'som', on=1, off=0),
    Block('temperature', 1, 'sot', on=1, off=0),
    Block('timestamp', 1, 'sots', on=1, off=0),
)
BLOCK_BY_NAME: dict[str, Block] = {b.name: b for b in BLOCKS}
#: The field set of docs/design.md §8: ``*qz,qy,qx,qw,gx,gy,gz,ax,ay,az``.
DEFAULT_FIELDS: tuple[str, ...] = ('quaternion', 'gyro', 'accel')
#: Output mode command: 1 = ASCII (the only mode this package reads).
ASCII_MODE_COMMAND = '<soc1>'
#: Output period command stem, argument in milliseconds (``<sor20>`` = 50 Hz).
PERIOD_COMMAND = 'sor'
PERIOD_MS_RANGE = (1, 1000)

_COMMAND_RE = re.compile(r'<([a-z]+?)(\d*)>')


class ProtocolError(ValueError):
    """A field set, period or command that the EBIMU protocol does not have."""


def validate_fields(fields: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """Check a field set and return it as a tuple, in wire order.

    The set must name known blocks, each once, in the sensor's block order, and must start
    with ``quaternion`` (the attitude block cannot be switched off).
    """
    fields = tuple(fields)
    unknown = [f for f in fields if f not in BLOCK_BY_NAME]
    if unknown:
        raise ProtocolError(
            f'unknown output block(s) {unknown}; known: {[b.name for b in BLOCKS]}')
    if len(set(fields)) != len(fields):
        raise ProtocolError(f'output blocks listed twice in {list(fields)}')
    if not fields or fields[0] != 'quaternion':
        raise ProtocolError(
            f'the field set must start with quaternion (the sensor always sends its '
            f'attitude block first), got {list(fields)}')
    order = [b.name for b in BLOCKS]
    if list(fields) != sorted(fields, key=order.index):
        raise ProtocolError(
            f'output blocks must be listed in the sensor\'s wire order {order}, '
            f'got {list(fields)}')
    return fields


def field_count(fields: tuple[str, ...]) -> int:
    """Number of comma-separated values on a line carrying ``fields``."""
    return sum(BLOCK_BY_NAME[f].size for f in fields)


def period_command(period_ms: int) -> str:
    """The output-period command for ``period_ms`` milliseconds."""
    lo, hi = PERIOD_MS_RANGE
    if isinstance(period_ms, bool) or not isinstance(period_ms, int) or not lo <= period_ms <= hi:
        raise ProtocolError(
            f'output period must be an integer number of milliseconds in [{lo}, {hi}], '
            f'got {period_ms!r}')
    return f'<{PERIOD_COMMAND}{period_ms}>'


def setup_commands(fields: tuple[str, ...], period_ms: int) -> list[str]:
    """Commands that make the sensor stream exactly ``fields`` every ``period_ms`` ms.

    Every switchable block is set explicitly, on or off, because a setting left over in the
    sensor's memory would add values to the line and shift every field after it. The
    stream is stopped first and restarted by the caller with ``CMD_START``.
    """
    fields = validate_fields(fields)
    commands = [ASCII_MODE_COMMAND]
    for block in BLOCKS:
        wanted = block.name in fields
        if block.off is None:
            commands.append(f'<{block.command}{block.on}>')
        else:
            commands.append(f'<{block.command}{block.on if wanted else block.off}>')
    commands.append(period_command(period_ms))
    return commands


def split_command(text: str) -> tuple[str, int | None]:
    """Split ``<sof2>`` into ``('sof', 2)`` and ``<stop>`` into ``('stop', None)``."""
    match = _COMMAND_RE.fullmatch(text)
    if match is None:
        raise ProtocolError(f'not an EBIMU command: {text!r}')
    stem, arg = match.groups()
    return stem, (int(arg) if arg else None)
