"""ROS 2 node for the EBIMU-9DOFV5: publishes ``imu/data`` and ``/diagnostics``.

A thin wrapper over ``EbimuSession``: the session's reader thread parses each line and this
node publishes it at once (rclpy publishers may be used from any thread), so the serial
port never blocks the executor; the executor only runs the diagnostics timer.
Parameters come from one table (:data:`PARAMETERS`), declared read-only and validated at
start-up; a bad value stops the node (exit 2) with a message that names the parameter.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import Any, Sequence

from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from hexapod_description.diagnostics import KIND_EBIMU, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.params import COVARIANCE_RULE, Param, ParameterError, ParamTable, \
    covariance3x3, diagonal3x3
from hexapod_description.ros_spin import run_node
from hexapod_imu import protocol
from hexapod_imu.parser import CONFIG_BOUNDS, AxisRemap, ImuSample, ParserConfig, \
    ParserConfigError, RemapError
from hexapod_imu.sensor import STANDARD_BAUDRATES, TIMING_BOUNDS_S, EbimuSession, LinkState, \
    SessionConfig, SessionConfigError, SessionStatus

NODE_NAME = 'imu_node'
#: The one diagnostics concern of the node (the status is ``<ns>/imu_node: EBIMU-9DOFV5``).
DIAGNOSTICS_CONCERN = 'EBIMU-9DOFV5'
#: REP-145 / sensor_msgs/Imu: element 0 = -1 marks a quantity the sensor does not provide.
UNKNOWN_COVARIANCE = [-1.0] + [0.0] * 8
COVARIANCES = ('orientation_covariance', 'angular_velocity_covariance',
               'linear_acceleration_covariance')


def _non_empty(value: str) -> str:
    """A :attr:`Param.check`: an empty port or frame id cannot name anything."""
    if not value:
        raise ValueError('must not be empty')
    return value


def _standard_baudrate(value: int) -> int:
    """A :attr:`Param.check`: the serial port only opens at a standard rate."""
    if value not in STANDARD_BAUDRATES:
        raise ValueError(f'{value} is not a standard baud rate (e.g. 9600, 57600, 115200)')
    return value


def _field_set(values: list[str]) -> list[str]:
    """A :attr:`Param.check`: each block once, in the sensor's wire order, quaternion first
    (a field set the sensor cannot stream would shift every value of the line)."""
    return list(protocol.validate_fields(values))  # ProtocolError is a ValueError


def _rotation(values: list[str]) -> list[str]:
    """A :attr:`Param.check`: a signed axis permutation that is a rotation (no mirror)."""
    x, y, z = values  # the table checked the length first
    AxisRemap((x, y, z))  # RemapError (a ValueError) says why not
    return values


def _ranged(name: str, default: float, description: str,
            bounds: dict[str, tuple[float, float]], rule: str = '') -> Param:
    """A Param whose range is the one its settings dataclass enforces (one source)."""
    low, high = bounds[name]
    return Param(name, default, description, low=low, high=high, rule=rule)


#: Every parameter of the node, in the order of config/imu.yaml. Covariance defaults are
#: engineering estimates (see README), to be replaced by a measurement at rest.
PARAMETERS = ParamTable(
    node=NODE_NAME, package='hexapod_imu', executable='imu_node',
    summary='EBIMU-9DOFV5 serial IMU node: configures the sensor, publishes imu/data\n'
            '(sensor_msgs/Imu, REP-103/REP-145) and one status on /diagnostics, reconnects\n'
            'after an unplug. All parameters are read-only.',
    params=(
        Param('port', '/dev/ttyUSB0', 'serial device of the sensor (a udev symlink is best)',
              check=_non_empty, rule='non-empty'),
        Param('baudrate', 115200, 'serial baud rate (bit/s); the EBIMU ships at 115200',
              low=1, check=_standard_baudrate, rule='a standard serial rate'),
        Param('frame_id', 'imu_link', 'header.frame_id of imu/data', check=_non_empty,
              rule='non-empty'),
        Param('fields', list(protocol.DEFAULT_FIELDS), 'output blocks, in wire order',
              choices=tuple(b.name for b in protocol.BLOCKS), check=_field_set,
              rule='each at most once, in the order listed, starting with quaternion'),
        Param('axis_remap', ['x', '-y', '-z'],
              "sensor axis that becomes REP-103 x, y, z; quote the entries in YAML "
              "(a bare y is a boolean there): ['x', '-y', '-z']",
              length=3, check=_rotation,
              rule='each of x, y, z once with an optional sign, a rotation (determinant +1)'),
        Param('output_period_ms', 20, 'sensor output period (ms), sent as <sorN> (20 = 50 Hz)',
              low=protocol.PERIOD_MS_RANGE[0], high=protocol.PERIOD_MS_RANGE[1]),
        Param('configure_sensor', True, 'send the set-up commands on every connect'),
        _ranged('quaternion_tolerance', 0.01,
                'largest accepted |norm(q) - 1| before renormalising', CONFIG_BOUNDS),
        _ranged('max_gyro_dps', 2000.0,
                'gyro values beyond this (deg/s) are dropped as impossible', CONFIG_BOUNDS),
        _ranged('max_accel_g', 16.0, 'accel values beyond this (g) are dropped as impossible',
                CONFIG_BOUNDS),
        Param('orientation_covariance', diagonal3x3(1.0e-4, 1.0e-4, 2.5e-3),
              'covariance of roll, pitch, yaw (rad^2)', length=9, check=covariance3x3,
              rule=COVARIANCE_RULE),
        Param('angular_velocity_covariance', diagonal3x3(1.0e-6, 1.0e-6, 1.0e-6),
              'covariance of the angular velocity ((rad/s)^2)', length=9, check=covariance3x3,
              rule=COVARIANCE_RULE),
        Param('linear_acceleration_covariance', diagonal3x3(2.5e-3, 2.5e-3, 2.5e-3),
              'covariance of the linear acceleration ((m/s^2)^2)', length=9,
              check=covariance3x3, rule=COVARIANCE_RULE),
        _ranged('reply_timeout_s', 0.5,
                'how long to wait for <ok> after each set-up command (s)', TIMING_BOUNDS_S),
        _ranged('reconnect_period_s', 0.5, 'time between attempts to reopen a lost port (s)',
                TIMING_BOUNDS_S),
        _ranged('silence_timeout_s', 1.0, 'no valid sample for this long (s): close and reconnect',
                TIMING_BOUNDS_S, rule='more than two output periods'),
        Param('stale_after_s', 0.06, 'diagnostics report stale data past this age (s; 3 periods)',
              low=0.0, open_low=True),
        Param('diagnostics_period_s', 1.0, 'diagnostics publishing period (s)', low=0.0,
              open_low=True),
        Param('warn_drop_fraction', 0.05, 'diagnostics warn when more of the lines are dropped',
              low=0.0, high=1.0),
    ))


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
    """The node's settings from values the table validated (``PARAMETERS.declare`` or
    ``.validate``); what only ParserConfig / SessionConfig check across parameters (the
    silence timeout against the output period) is a ``ParameterError`` naming it."""
    try:
        parser_config = ParserConfig(
            fields=tuple(v['fields']), axis_remap=tuple(v['axis_remap']),
            quaternion_tolerance=v['quaternion_tolerance'],
            max_gyro_dps=v['max_gyro_dps'], max_accel_g=v['max_accel_g'])
    except RemapError as exc:
        raise ParameterError(f'axis_remap {exc}') from None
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
    return NodeSettings(
        parser=parser_config, session=session_config, frame_id=v['frame_id'],
        covariance={name: list(v[name]) for name in COVARIANCES},
        stale_after_s=v['stale_after_s'], diagnostics_period_s=v['diagnostics_period_s'],
        warn_drop_fraction=v['warn_drop_fraction'])


class ImuNode(Node):
    """Reads an EBIMU on a serial port and publishes ``imu/data`` and ``/diagnostics``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.settings = settings_from_parameters(PARAMETERS.declare(self))
        self._imu_pub = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self._diagnostics = DiagnosticsPublisher(self)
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
        self._diagnostics.publish([self.diagnostic_status()])

    def diagnostic_status(self) -> Any:
        """The node's one DiagnosticStatus; counts and rate are over the window since the
        previous call."""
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
        values: dict[str, Any] = {
            'state': status.state.value,
            'port': status.port,
            'rate_hz': f'{ok / window:.1f}',
            'samples_published': self._published,
            'last_sample_age_s': 'never' if age is None else f'{age:.3f}',
            'stale': age is None or age > self.settings.stale_after_s,
            'dropped_in_window': dropped,
            'connects': status.connects,
            'disconnects': status.disconnects,
            'bytes_read': status.bytes_read,
            'last_error': status.last_error,
        }
        values.update({f'drops_{reason}': n for reason, n in status.drops.items()})
        return self._diagnostics.status(DIAGNOSTICS_CONCERN, level, message, values,
                                        hardware_id(KIND_EBIMU, status.port))

    def _assess(self, status: SessionStatus, ok: int, drops: dict[str, int],
                age: float | None) -> tuple[Level, str]:
        """Level and one-line reason, worst first (``ok``, ``drops``: this window)."""
        if status.state is not LinkState.STREAMING:
            reason = status.last_error or 'connecting'
            return Level.ERROR, f'{status.state.value}: {reason}'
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
            return Level.WARN, '; '.join(warnings)
        return Level.OK, 'streaming'


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_imu imu_node [--ros-args ...]``; ``--help`` exits without ROS."""
    return run_node(PARAMETERS, ImuNode, args)


if __name__ == '__main__':
    sys.exit(main())
