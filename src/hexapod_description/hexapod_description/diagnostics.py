"""One way to publish and to read diagnostics, for every node of the stack.

Conventions (docs/design.md §3):

* topic ``/diagnostics`` (absolute, REP-107): the standard aggregator and
  rqt_robot_monitor listen there, whatever namespace the robot runs in;
* one ``DiagnosticStatus`` per concern, named ``<namespace>/<node>: <concern>`` (no
  leading slash; just ``<node>: <concern>`` in the root namespace), so two robots on one
  domain and a renamed node stay apart;
* ``hardware_id`` is ``<kind>:<detail>``: ``dynamixel:/dev/ttyUSB0`` (the bus),
  ``dynamixel:/dev/ttyUSB0#3`` (servo id 3), ``ebimu:/dev/ttyUSB1``, ``mujoco:flat``,
  ``hexapod:<node>`` for software. A consumer decides what a status is from its kind
  (:func:`hardware_kind`), never from the name of the node that sent it;
* keys are snake_case with the unit as suffix (``command_age_s``, ``cycle_time_ms_p99``);
  values are strings, booleans ``true``/``false``.

:func:`make_status` is pure (tests build statuses with it); :class:`DiagnosticsPublisher`
takes the node it publishes for.
"""

from __future__ import annotations

import enum
import re
from typing import Any, Iterable, Mapping

#: Where every node publishes and every consumer reads.
DIAGNOSTICS_TOPIC = '/diagnostics'
#: hardware_id kinds of real (or emulated) hardware.
KIND_DYNAMIXEL = 'dynamixel'
KIND_EBIMU = 'ebimu'
#: hardware_id kind of the simulated robot.
KIND_MUJOCO = 'mujoco'
#: hardware_id kind of a software component.
KIND_SOFTWARE = 'hexapod'

_KEY = re.compile(r'^[a-z][a-z0-9_]*$')


class Level(enum.IntEnum):
    """``DiagnosticStatus.level`` (the message stores it as one byte)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3

    def as_byte(self) -> bytes:
        return bytes([int(self)])

    @classmethod
    def of(cls, level: bytes | int) -> 'Level':
        """The level of a received status (rclpy gives the byte field as ``bytes``)."""
        return cls(level[0] if isinstance(level, (bytes, bytearray)) else int(level))


def hardware_id(kind: str, detail: str) -> str:
    """``<kind>:<detail>``; the kind is a lower-case word."""
    if not _KEY.match(kind):
        raise ValueError(f'hardware kind {kind!r} must be a lower-case word')
    return f'{kind}:{detail}'


def hardware_kind(hardware_id_text: str) -> str:
    """The kind of a hardware_id (``''`` when it has none)."""
    kind, sep, _ = hardware_id_text.partition(':')
    return kind if sep and _KEY.match(kind) else ''


def status_prefix(namespace: str, node_name: str) -> str:
    """``<namespace>/<node>`` without the leading slash (just the node in the root)."""
    ns = namespace.strip('/')
    return f'{ns}/{node_name}' if ns else node_name


def status_namespace(status_name: str) -> str:
    """The namespace of a status named by :func:`status_prefix` (``''`` = root)."""
    source = status_name.partition(':')[0].strip()
    return source.rpartition('/')[0]


def format_value(value: Any) -> str:
    """The one string form of a diagnostics value."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def make_status(prefix: str, concern: str, level: Level, message: str,
                values: Mapping[str, Any], hardware: str) -> Any:
    """A ``DiagnosticStatus`` in the project's conventions.

    Raises ValueError for a key outside snake_case or a hardware_id without a kind: a
    programming error, caught by the node's tests.
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    bad = [k for k in values if not _KEY.match(k)]
    if bad:
        raise ValueError(f'diagnostics keys must be snake_case: {bad}')
    if not hardware_kind(hardware):
        raise ValueError(f'hardware_id {hardware!r} has no <kind>: prefix')
    return DiagnosticStatus(
        level=Level(level).as_byte(), name=f'{prefix}: {concern}', message=message,
        hardware_id=hardware,
        values=[KeyValue(key=k, value=format_value(v)) for k, v in values.items()])


def values_of(status: Any) -> dict[str, str]:
    """A received status's key/value pairs as a dict."""
    return {kv.key: kv.value for kv in status.values}


class DiagnosticsPublisher:
    """Publishes a node's statuses on ``/diagnostics``, named after the node."""

    def __init__(self, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self._node = node
        self._array_type = DiagnosticArray
        self.prefix = status_prefix(node.get_namespace(), node.get_name())
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)

    def status(self, concern: str, level: Level, message: str,
               values: Mapping[str, Any], hardware: str) -> Any:
        """One status of this node (see :func:`make_status`)."""
        return make_status(self.prefix, concern, level, message, values, hardware)

    def publish(self, statuses: Iterable[Any], stamp: Any = None) -> None:
        """One DiagnosticArray, stamped ``stamp`` (default: the node clock's now)."""
        array = self._array_type(status=list(statuses))
        array.header.stamp = stamp if stamp is not None else \
            self._node.get_clock().now().to_msg()
        self._pub.publish(array)
