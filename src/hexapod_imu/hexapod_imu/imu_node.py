"""ROS 2 node for the EBIMU-9DOFV5: publishes ``imu/data`` and ``diagnostics``.

A thin wrapper over ``EbimuSession``: the session's reader thread parses each line and this
node publishes it at once (rclpy publishers may be used from any thread), so the serial
port never blocks the executor; the executor only runs the 1 Hz diagnostics timer.
Parameters are declared once, read-only, validated at start-up; a bad value stops the node
with a message that names the parameter.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import Imu

from hexapod_description.ros_spin import init_without_signal_handlers, spin_until_signal
from hexapod_imu import protocol
from hexapod_imu.parser import ImuSample, ParserConfig, ParserConfigError, RemapError
from hexapod_imu.sensor import (EbimuSession, LinkState, SessionConfig, SessionConfigError,
                                SessionStatus)

NODE_NAME = 'imu_node'
#: REP-145 / sensor_msgs/Imu: element 0 = -1 marks a quantity the sensor does not provide.
UNKNOWN_COVARIANCE = [-1.0] + [0.0] * 8


def _diag(*variances: float) -> list[float]:
    return [variances[0], 0.0, 0.0, 0.0, variances[1], 0.0, 0.0, 0.0, variances[2]]


class ParameterError(ValueError):
    """A parameter value the node cannot run with."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One declared parameter: default (which fixes its type) and why it exists."""

    name: str
    default: Any
    description: str


#: Every parameter of the node, in the order of config/imu.yaml. Covariance defaults are
#: engineering estimates (see README), to be replaced by a measurement at rest.
PARAMETERS: tuple[Param, ...] = (
    Param('port', '/dev/ttyUSB0', 'serial device of the sensor (a udev symlink is best)'),
    Param('baudrate', 115200, 'serial baud rate; the EBIMU ships at 115200'),
    Param('frame_id', 'imu_link', 'header.frame_id of imu/data'),
    Param('fields', list(protocol.DEFAULT_FIELDS),
          f'output blocks, in wire order, from {[b.name for b in protocol.BLOCKS]}'),
    Param('axis_remap', ['x', '-y', '-z'],
          "sensor axis that becomes REP-103 x, y, z, a rotation; quote the entries in YAML "
          "(a bare y is a boolean there): ['x', '-y', '-z']"),
    Param('output_period_ms', 20, 'sensor output period, sent as <sorN> (20 = 50 Hz)'),
    Param('configure_sensor', True, 'send the set-up commands on every connect'),
    Param('quaternion_tolerance', 0.01, 'largest accepted |norm(q) - 1| before renormalising'),
    Param('max_gyro_dps', 2000.0, 'gyro values beyond this (deg/s) are dropped as impossible'),
    Param('max_accel_g', 16.0, 'accel values beyond this (g) are dropped as impossible'),
    Param('orientation_covariance', _diag(1.0e-4, 1.0e-4, 2.5e-3),
          'row-major 3x3 covariance of roll, pitch, yaw (rad^2)'),
    Param('angular_velocity_covariance', _diag(1.0e-6, 1.0e-6, 1.0e-6),
          'row-major 3x3 covariance of the angular velocity ((rad/s)^2)'),
    Param('linear_acceleration_covariance', _diag(2.5e-3, 2.5e-3, 2.5e-3),
          'row-major 3x3 covariance of the linear acceleration ((m/s^2)^2)'),
    Param('reply_timeout_s', 0.5, 'how long to wait for <ok> after each set-up command'),
    Param('reconnect_period_s', 0.5, 'time between attempts to reopen a lost port'),
    Param('silence_timeout_s', 1.0, 'no valid sample for this long: close and reconnect'),
    Param('stale_after_s', 0.06, 'diagnostics report stale data past this age (3 periods)'),
    Param('diagnostics_period_s', 1.0, 'diagnostics publishing period'),
    Param('warn_drop_fraction', 0.05, 'diagnostics warn when more of the lines are dropped'),
)


COVARIANCES = ('orientation_covariance', 'angular_velocity_covariance',
               'linear_acceleration_covariance')


def _covariance(name: str, values: list[float]) -> list[float]:
    """Check a row-major 3x3 covariance: 9 finite values, symmetric, diagonal >= 0."""
    values = [float(v) for v in values]
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise ParameterError(f'{name} must be 9 finite numbers (row-major 3x3), got {values}')
    for i in range(3):
        if values[4 * i] < 0.0:
            raise ParameterError(f'{name}: diagonal element {i} is negative ({values[4 * i]})')
        for j in range(i + 1, 3):
            a, b = values[3 * i + j], values[3 * j + i]
            if abs(a - b) > 1e-12 * max(1.0, abs(a), abs(b)):
                raise ParameterError(f'{name} is not symmetric: [{i}][{j}]={a} vs [{j}][{i}]={b}')
    return values


def _positive(name: str, value: float) -> float:
    if not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f'{name} must be a positive number, got {value!r}')
    return float(value)


@dataclasses.dataclass(frozen=True)
class NodeSettings:
    """Everything the node runs with, checked."""

    parser: ParserConfig
    session: SessionConfig
    frame_id: str
    covariance: dict[str, list[float]]
    stale_after_s: float
    diagnostics_period_s: float
    warn_drop_fraction: float


def settings_from_parameters(v: dict[str, Any]) -> NodeSettings:
    """Check the parameter values; a ``ParameterError`` names the first bad one."""
    if not isinstance(v['frame_id'], str) or not v['frame_id']:
        raise ParameterError('frame_id must be a non-empty string')
    try:
        parser_config = ParserConfig(
            fields=tuple(v['fields']), axis_remap=tuple(v['axis_remap']),
            quaternion_tolerance=v['quaternion_tolerance'],
            max_gyro_dps=v['max_gyro_dps'], max_accel_g=v['max_accel_g'])
    except RemapError as exc:
        raise ParameterError(f'axis_remap: {exc}') from None
    except ParserConfigError as exc:
        raise ParameterError(str(exc)) from None
    try:
        session_config = SessionConfig(
            port=v['port'], baudrate=v['baudrate'], output_period_ms=v['output_period_ms'],
            configure=v['configure_sensor'], reply_timeout_s=v['reply_timeout_s'],
            reconnect_period_s=v['reconnect_period_s'],
            silence_timeout_s=v['silence_timeout_s'])
    except SessionConfigError as exc:
        raise ParameterError(str(exc)) from None
    if not 0.0 <= v['warn_drop_fraction'] <= 1.0:
        raise ParameterError(
            f'warn_drop_fraction must be in [0, 1], got {v["warn_drop_fraction"]}')
    return NodeSettings(
        parser=parser_config, session=session_config, frame_id=v['frame_id'],
        covariance={name: _covariance(name, v[name]) for name in COVARIANCES},
        stale_after_s=_positive('stale_after_s', v['stale_after_s']),
        diagnostics_period_s=_positive('diagnostics_period_s', v['diagnostics_period_s']),
        warn_drop_fraction=float(v['warn_drop_fraction']))


class ImuNode(Node):
    """Reads an EBIMU on a serial port and publishes ``imu/data`` and ``diagnostics``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        for p in PARAMETERS:
            self.declare_parameter(p.name, p.default, ParameterDescriptor(
                description=p.description, read_only=True))
        self.settings = settings_from_parameters(
            {p.name: self.get_parameter(p.name).value for p in PARAMETERS})
        self._imu_pub = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self._session = EbimuSession(self.settings.session, self.settings.parser,
                                     self._publish_sample, logger=self.get_logger())
        self._published = 0
        self._window_start = time.monotonic()
        self._window_ok = 0
        self._window_drops: dict[str, int] = {}
        self.create_timer(self.settings.diagnostics_period_s, self._publish_diagnostics)
        self._session.start()
        s = self.settings
        self.get_logger().info(
            f'reading EBIMU on {s.session.port}, fields {list(s.parser.fields)}, '
            f'remap {list(s.parser.axis_remap)}, period {s.session.output_period_ms} ms')

    def destroy_node(self) -> None:
        """Stop the reader (and close the port) before the publishers go away."""
        self._session.stop()
        super().destroy_node()

    # --- reader thread -----------------------------------------------------------------
    def _publish_sample(self, sample: ImuSample) -> None:
        msg = Imu()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.settings.frame_id
        cov = self.settings.covariance
        o = msg.orientation
        o.x, o.y, o.z, o.w = sample.orientation
        msg.orientation_covariance = cov['orientation_covariance']
        self._fill(msg.angular_velocity, sample.angular_velocity)
        msg.angular_velocity_covariance = (
            cov['angular_velocity_covariance']
            if sample.angular_velocity is not None else UNKNOWN_COVARIANCE)
        self._fill(msg.linear_acceleration, sample.linear_acceleration)
        msg.linear_acceleration_covariance = (
            cov['linear_acceleration_covariance']
            if sample.linear_acceleration is not None else UNKNOWN_COVARIANCE)
        self._imu_pub.publish(msg)
        self._published += 1

    @staticmethod
    def _fill(vector: Any, values: tuple[float, float, float] | None) -> None:
        if values is not None:
            vector.x, vector.y, vector.z = values

    # --- executor ----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        status = self._session.status()
        now = time.monotonic()
        window = max(now - self._window_start, 1e-6)
        ok = status.lines_ok - self._window_ok
        drops = {k: n - self._window_drops.get(k, 0) for k, n in status.drops.items()}
        dropped = sum(drops.values())
        self._window_start, self._window_ok, self._window_drops = (
            now, status.lines_ok, dict(status.drops))
        age = None if status.last_sample_time is None else now - status.last_sample_time
        level, message = self._assess(status, ok, drops, age)
        values = {
            'state': status.state.value,
            'port': status.port,
            'rate_hz': f'{ok / window:.1f}',
            'samples_published': str(self._published),
            'last_sample_age_s': 'never' if age is None else f'{age:.3f}',
            'stale': str(age is None or age > self.settings.stale_after_s).lower(),
            'dropped_in_window': str(dropped),
            'connects': str(status.connects),
            'disconnects': str(status.disconnects),
            'bytes_read': str(status.bytes_read),
            'last_error': status.last_error,
        }
        values.update({f'drops_{reason}': str(n) for reason, n in status.drops.items()})
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [DiagnosticStatus(
            level=level, name=f'{self.get_name()}: EBIMU-9DOFV5', message=message,
            hardware_id=status.port,
            values=[KeyValue(key=k, value=v) for k, v in values.items()])]
        self._diag_pub.publish(array)

    def _assess(self, status: SessionStatus, ok: int, drops: dict[str, int],
                age: float | None) -> tuple[bytes, str]:
        """Level and one-line reason, worst first (``ok``, ``drops``: this window)."""
        if status.state is not LinkState.STREAMING:
            reason = status.last_error or 'connecting'
            return DiagnosticStatus.ERROR, f'{status.state.value}: {reason}'
        # Both warnings when both apply: noisy lines are what makes the data go stale.
        warnings = []
        if age is None or age > self.settings.stale_after_s:
            since = 'no sample yet' if age is None else f'last sample {age:.2f} s ago'
            warnings.append(f'stale: {since}')
        dropped = sum(drops.values())
        if dropped and dropped > self.settings.warn_drop_fraction * (ok + dropped):
            worst = max(drops, key=lambda reason: drops[reason])
            warnings.append(f'{dropped} drops against {ok} good lines (most: {worst})')
        if warnings:
            return DiagnosticStatus.WARN, '; '.join(warnings)
        return DiagnosticStatus.OK, 'streaming'


def _help_text() -> str:
    rows = [f'  {p.name:32s} {p.default!r}\n      {p.description}' for p in PARAMETERS]
    return 'parameters (set with --ros-args -p name:=value or --params-file):\n' + '\n'.join(rows)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run hexapod_imu imu_node``."""
    argv = sys.argv if args is None else args
    try:
        user_args = remove_ros_args(argv)
    except rclpy_implementation.RCLInvalidROSArgsError as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(
            f'invalid --ros-args: {exc}. YAML reads a bare y, n, yes, no, on or off as a '
            f'boolean: quote such strings, e.g. -p "axis_remap:=[\'y\', \'x\', \'-z\']"')
        return 2
    argparse.ArgumentParser(
        prog=NODE_NAME, formatter_class=argparse.RawDescriptionHelpFormatter,
        description='EBIMU-9DOFV5 serial IMU node: configures the sensor, publishes imu/data '
                    '(sensor_msgs/Imu, REP-103/REP-145) and diagnostics, reconnects after an '
                    'unplug.', epilog=_help_text()).parse_known_args(user_args)  # argv[0] too
    received = init_without_signal_handlers(argv)  # Ctrl-C stops between callbacks
    try:
        node = ImuNode()
    except (ParameterError, InvalidParameterTypeException,
            InvalidParameterValueException) as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(f'invalid parameter: {exc}')
        rclpy.try_shutdown()
        return 2
    try:
        spin_until_signal(node, received)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
