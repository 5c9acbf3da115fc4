"""Position-based baseline (paper §5): ``cmd_vel`` -> RTMG -> ``joint_position_cmd`` at 50 Hz.

A thin ROS 2 wrapper over :class:`hexapod_rtmg.generator.Rtmg` (N = 1). It keeps the last
good ``cmd_vel`` (a stale one becomes the zero command, which stands still on the
default pose), advances the gait on the node clock (so ``use_sim_time`` works) and
publishes the joint references with their analytic velocities as feed-forward.

Safety states (docs/design.md §7, as they apply to a position commander): ``standby`` and
``safe`` publish nothing, so the driver or the simulator falls back to its own hold or
damping; ``active`` publishes. ``~/enable`` (std_srvs/Trigger) goes to ``active`` from
either, ``~/stop`` goes to ``safe`` from any state, and a reference the generator cannot
produce (an internal error) also goes to ``safe``. Leaving ``safe`` takes ``~/enable``.
"""

from __future__ import annotations

import collections
import math
import sys
import time
from typing import Sequence

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from hexapod_description.constants import JOINT_NAMES
from hexapod_description.diagnostics import KIND_SOFTWARE, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.params import Param, ParameterError, ParamTable
from hexapod_description.ros_spin import run_node
from hexapod_description.safety import SafetyState
from hexapod_rtmg.generator import Rtmg
from hexapod_rtmg.params import RtmgParams

_DEFAULTS = RtmgParams()


def _gait(name: str, description: str, **valid) -> Param:
    """A gait parameter: default from :class:`RtmgParams`, which validates it too."""
    return Param(name, float(getattr(_DEFAULTS, name)), description, **valid)


#: Every parameter the node declares, in the order of config/rtmg.yaml.
PARAMETERS = ParamTable(
    node='rtmg_node', package='hexapod_rtmg', executable='rtmg_node',
    summary='Position-based baseline: publishes RTMG joint references on joint_position_cmd\n'
            '(sensor_msgs/JointState, 18 joints, position + velocity feed-forward) from\n'
            'cmd_vel (geometry_msgs/Twist). Services ~/enable and ~/stop (std_srvs/Trigger);\n'
            'diagnostics on /diagnostics at 1 Hz.',
    params=(
        Param('rate_hz', 50.0, 'reference publication rate (Hz)', low=1.0, high=1000.0),
        Param('cmd_timeout', 0.5, 'cmd_vel older than this (s) is replaced by the zero command',
              low=0.0, high=60.0),
        Param('autostart', True, 'start active (true) or in standby until ~/enable (false)'),
        _gait('gait_period', 'gait cycle period (s)', low=0.0, open_low=True),
        _gait('duty_factor', 'fraction of the cycle a leg is in stance', low=0.0, high=1.0,
              open_low=True, open_high=True),
        _gait('swing_height', 'Bezier control-point height of the swing (m)', low=0.0),
        _gait('stance_width_offset', 'lateral offset of every foothold away from the body (m)'),
        _gait('stance_height_offset', 'how much lower the footholds are, i.e. torso raised (m)'),
        _gait('max_vx', 'forward speed limit, commands are clipped (m/s)', low=0.0,
              open_low=True),
        _gait('max_vy', 'lateral speed limit, commands are clipped (m/s)', low=0.0,
              open_low=True),
        _gait('max_wz', 'yaw-rate limit, commands are clipped (rad/s)', low=0.0, open_low=True),
        _gait('standstill_deadband', 'normalised |cmd| below which the swing height ramps to 0',
              low=0.0),
    ))
#: The table's names that are RtmgParams fields.
_GAIT_PARAMETERS = tuple(n for n in PARAMETERS.names
                         if n not in ('rate_hz', 'cmd_timeout', 'autostart'))


def twist_to_command(msg: Twist) -> np.ndarray:
    """``(3,)`` command (vx, vy, wz) of a Twist; ``ValueError`` if any field is not finite.

    Every field is checked, the unused ones too: a message with a NaN anywhere is
    malformed and rejected whole (docs/design.md §3).
    """
    fields = (msg.linear.x, msg.linear.y, msg.linear.z,
              msg.angular.x, msg.angular.y, msg.angular.z)
    if not all(math.isfinite(v) for v in fields):
        raise ValueError(f'non-finite Twist field in {fields}')
    return np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=np.float64)


class RtmgNode(Node):
    """The RTMG position commander; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rtmg_node', **kwargs)
        p = PARAMETERS.declare(self)
        self._rate = p['rate_hz']
        self._timeout = p['cmd_timeout']
        try:  # RtmgParams checks what the table cannot (e.g. the footholds' workspace)
            self.params = RtmgParams(**{n: p[n] for n in _GAIT_PARAMETERS})
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.rtmg = Rtmg(self.params, num=1)

        self._cmd = np.zeros((1, 3))
        #: Node-clock time of the last good cmd_vel (None before the first).
        self.command_stamp: Time | None = None
        self._zero = np.zeros((1, 3))
        self.rejected = 0
        self.published = 0
        self.state = SafetyState.STANDBY
        self.reason = 'waiting for ~/enable'
        self._last_tick: Time | None = None
        self._tick_periods: collections.deque[float] = collections.deque(maxlen=200)
        self._last_wall: float | None = None
        self._msg = JointState(name=list(JOINT_NAMES))

        self._pub = self.create_publisher(
            JointState, 'joint_position_cmd',
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._diagnostics = DiagnosticsPublisher(self)
        self.create_subscription(
            Twist, 'cmd_vel', self._on_cmd_vel,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_service(Trigger, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.tick_timer = self.create_timer(1.0 / self._rate, self._on_tick)
        self.create_timer(1.0, self._publish_diagnostics)
        if p['autostart']:
            self._activate('autostart')
        self.get_logger().info(
            f'RTMG position baseline at {self._rate:g} Hz, gait period '
            f'{self.params.gait_period:g} s, state {self.state}')

    # --- inputs --------------------------------------------------------------------------
    def _on_cmd_vel(self, msg: Twist) -> None:
        try:
            cmd = twist_to_command(msg)
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(
                f'rejected cmd_vel #{self.rejected}, keeping the last good command: {exc}',
                throttle_duration_sec=1.0)
            return
        self._cmd[0] = cmd
        self.command_stamp = self.get_clock().now()

    def command_age(self) -> float | None:
        """Seconds since the last good cmd_vel (node clock), None if there was none."""
        if self.command_stamp is None:
            return None
        return (self.get_clock().now() - self.command_stamp).nanoseconds * 1e-9

    def _current_command(self) -> np.ndarray:
        age = self.command_age()
        if age is None or age > self._timeout:
            return self._zero
        return self._cmd

    # --- states --------------------------------------------------------------------------
    def _activate(self, why: str) -> None:
        self.rtmg.reset()
        self._last_tick = None
        self.state, self.reason = SafetyState.ACTIVE, why
        self.get_logger().info(f'active ({why})')

    def _enter_safe(self, why: str) -> None:
        if self.state is not SafetyState.SAFE:
            self.get_logger().warning(f'entering safe: {why}; publishing stops')
        self.state, self.reason = SafetyState.SAFE, why

    def _on_enable(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        if self.state is SafetyState.ACTIVE:
            response.message = 'already active'
        else:
            previous = self.state
            self._activate(f'~/enable from {previous}')
            response.message = f'active (was {previous})'
        response.success = True
        return response

    def _on_stop(self, _request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        self._enter_safe('~/stop requested')
        response.success = True
        response.message = 'safe: no references are published until ~/enable'
        return response

    # --- loop ----------------------------------------------------------------------------
    def _on_tick(self) -> None:
        wall = time.monotonic()
        if self._last_wall is not None:
            self._tick_periods.append(wall - self._last_wall)
        self._last_wall = wall
        if self.state is not SafetyState.ACTIVE:
            return
        now = self.get_clock().now()
        nominal = 1.0 / self._rate
        # Advance by the elapsed node time, bounded so a stalled loop or a clock jump
        # cannot make the references jump by more than two periods of gait.
        dt = nominal if self._last_tick is None else \
            min(max((now - self._last_tick).nanoseconds * 1e-9, 0.0), 2.0 * nominal)
        self._last_tick = now
        try:
            out = self.rtmg.step(self._current_command(), dt)
        except ValueError as exc:  # unreachable with validated input; never publish junk
            self._enter_safe(f'motion generator failed: {exc}')
            return
        if not (np.isfinite(out.q_ref).all() and np.isfinite(out.qd_ref).all()):
            self._enter_safe('non-finite joint reference')
            return
        msg = self._msg
        msg.header.stamp = now.to_msg()
        msg.position = out.q_ref[0].tolist()
        msg.velocity = out.qd_ref[0].tolist()
        self._pub.publish(msg)
        self.published += 1

    def diagnostic_status(self):
        """The node's DiagnosticStatus: state, command age, rejected count, loop period."""
        level = Level.WARN if self.state is SafetyState.SAFE else Level.OK
        age = self.command_age()
        periods = np.array(self._tick_periods) if self._tick_periods else np.zeros(1)
        cmd = self._current_command()[0]
        values = {
            'state': self.state.value,
            'reason': self.reason,
            'command_age_s': 'never' if age is None else f'{age:.3f}',
            'command_stale': age is None or age > self._timeout,
            'command_vx_vy_wz': ' '.join(f'{v:.3f}' for v in cmd),
            'rejected_commands': self.rejected,
            'published_references': self.published,
            'gait_phase': f'{self.rtmg.phase[0]:.3f}',
            'loop_period_mean_s': f'{periods.mean():.4f}',
            'loop_period_max_s': f'{periods.max():.4f}',
        }
        return self._diagnostics.status(
            'position commander', level, f'{self.state.value}: {self.reason}', values,
            hardware_id(KIND_SOFTWARE, self.get_name()))

    def _publish_diagnostics(self) -> None:
        self._diagnostics.publish([self.diagnostic_status()])


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_rtmg rtmg_node [--ros-args ...]``; ``--help`` exits without ROS."""
    return run_node(PARAMETERS, RtmgNode, args)


if __name__ == '__main__':
    sys.exit(main())
