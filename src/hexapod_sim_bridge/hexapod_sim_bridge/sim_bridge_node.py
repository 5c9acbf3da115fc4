"""``sim_bridge``: the MuJoCo robot, speaking exactly the topics of driver_node + imu_node.

A thin rclpy layer over :class:`hexapod_sim_bridge.sim_core.SimCore`. Topics (relative
names, docs/design.md §3): publishes ``joint_states`` and ``imu/data`` (sensor-data QoS)
every control period, ``sim/odom`` (ground truth, evaluation only), ``diagnostics`` (1 Hz)
and, on sim time, ``/clock``; subscribes ``joint_effort_cmd`` and ``joint_position_cmd``
(reliable, depth 1) and ``sim/push`` (geometry_msgs/Vector3, a torso kick in m/s, world
frame; evaluation only). Services ``~/reset`` (std_srvs/Trigger) and ``~/pause``
(std_srvs/SetBool).

Time: ``mode: realtime`` steps one period per tick of a wall-clock (steady) timer;
``mode: lockstep`` steps one period per accepted command (or after ``lockstep_timeout``
wall seconds without one). Stamps are sim time, published on ``/clock`` before the
sensor messages of each step, in lockstep and in realtime with ``use_sim_time``; in
realtime without it they are the node's (wall) clock and no ``/clock`` is published.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool, Trigger

from hexapod_description.constants import JOINT_NAMES
from hexapod_description.ros_spin import init_without_signal_handlers, spin_until_signal
from hexapod_description.joint_command import (CommandError, EffortCommand,
                                               parse_effort_command, parse_position_command)
from hexapod_sim_bridge.sensors import SensorConfig
from hexapod_sim_bridge.sim_core import ModelLoadError, PhysicsConfig, SimConfig, SimCore
from hexapod_sim_bridge.video import VideoUnavailableError

MODES = ('realtime', 'lockstep')

_DXL_POSITION_UNIT = 2.0 * math.pi / 4096.0        # Present Position, 4096 per turn
_DXL_VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0  # Present Velocity, 0.229 rpm
_DXL_EFFORT_UNIT = 2.69e-3 * 4.1 / 2.3             # Present Current 2.69 mA x (4.1 N m / 2.3 A)


def _diagonal(*variances: float) -> list[float]:
    """Row-major 3x3 matrix with ``variances`` on the diagonal."""
    return [variances[i // 4] if i % 4 == 0 else 0.0 for i in range(9)]


def _covariance(name: str, values) -> list[float]:
    """Check a row-major 3x3 covariance: 9 finite values, symmetric, diagonal >= 0."""
    values = [float(v) for v in values]
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise ValueError(f'{name} must be 9 finite numbers (row-major 3x3), got {values}')
    matrix = np.array(values).reshape(3, 3)
    symmetric = np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0)
    if np.any(np.diag(matrix) < 0.0) or not symmetric:
        raise ValueError(f'{name} must be symmetric with a diagonal >= 0, got {values}')
    return values


@dataclass(frozen=True)
class Param:
    """One declared parameter: name, typed default, description."""

    name: str
    default: object
    description: str


#: Every parameter of the node, declared once; config/sim_bridge.yaml ships these values.
PARAMETERS: tuple[Param, ...] = (
    Param('scene', 'flat', 'scene name (flat, rough, stairs_down, stairs_up) or an MJCF path'),
    Param('rough_height', 0.03, 'peak-to-valley height of the rough heightfield (m)'),
    Param('terrain_seed', 0, 'seed of the rough heightfield'),
    Param('mode', 'realtime', 'realtime (wall-clock timer) or lockstep (one period per command)'),
    Param('control_period', 0.02, 'control period (s); a whole multiple of the physics step'),
    Param('lockstep_timeout', 0.1, 'lockstep: wall seconds without a command before the sim '
          'advances anyway'),
    Param('kp', 50.0, 'joint_position_cmd PD stiffness (N m/rad)'),
    Param('kd', 0.5, 'joint_position_cmd PD damping (N m s/rad)'),
    Param('damping_kd', 0.5, 'watchdog damping gain (N m s/rad)'),
    Param('command_timeout_periods', 3, 'control periods without a command before damping'),
    Param('damping_periods', 25, 'control periods of damping before torque off'),
    Param('hold_home_until_command', True, 'PD-hold the home pose until the first command '
          '(false: torque off from the start)'),
    Param('torque_speed_envelope', True, 'limit torques by the servo torque-speed envelope'),
    Param('imu_frame_id', 'imu_link', 'frame_id of imu/data'),
    Param('imu_orientation_covariance', _diagonal(1.0e-4, 1.0e-4, 2.5e-3),
          'imu/data row-major 3x3 covariance of roll, pitch, yaw (rad^2), as imu_node'),
    Param('imu_angular_velocity_covariance', _diagonal(1.0e-6, 1.0e-6, 1.0e-6),
          'imu/data angular velocity covariance ((rad/s)^2), as imu_node'),
    Param('imu_linear_acceleration_covariance', _diagonal(2.5e-3, 2.5e-3, 2.5e-3),
          'imu/data linear acceleration covariance ((m/s^2)^2), as imu_node'),
    Param('odom_frame_id', 'odom', 'frame_id of sim/odom'),
    Param('base_frame_id', 'base_link', 'child_frame_id of sim/odom'),
    Param('diagnostics_period', 1.0, 'diagnostics period (wall s)'),
    Param('video_path', '', 'record an off-screen video to this .gif/.mp4 ("" = off)'),
    Param('video_fps', 25.0, 'video frame rate'),
    Param('video_width', 480, 'video width (px)'),
    Param('video_height', 360, 'video height (px)'),
    Param('sensors.seed', 0, 'seed of the sensor noise and bias draws'),
    Param('sensors.joint_position_noise', 0.0, 'joint position noise std (rad)'),
    Param('sensors.joint_position_bias', 0.0, 'joint position bias std (rad)'),
    Param('sensors.joint_position_resolution', _DXL_POSITION_UNIT,
          'joint position resolution (rad; 0 = off)'),
    Param('sensors.joint_velocity_noise', 0.02, 'joint velocity noise std (rad/s)'),
    Param('sensors.joint_velocity_bias', 0.0, 'joint velocity bias std (rad/s)'),
    Param('sensors.joint_velocity_resolution', _DXL_VELOCITY_UNIT,
          'joint velocity resolution (rad/s; 0 = off)'),
    Param('sensors.joint_effort_noise', 0.02, 'joint effort noise std (N m)'),
    Param('sensors.joint_effort_bias', 0.0, 'joint effort bias std (N m)'),
    Param('sensors.joint_effort_resolution', _DXL_EFFORT_UNIT,
          'joint effort resolution (N m; 0 = off)'),
    Param('sensors.gyro_noise', 0.0008, 'gyro noise std (rad/s)'),
    Param('sensors.gyro_bias', 0.0006, 'gyro bias std (rad/s)'),
    Param('sensors.accel_noise', 0.04, 'accelerometer noise std (m/s^2)'),
    Param('sensors.accel_bias', 0.03, 'accelerometer bias std (m/s^2)'),
    Param('sensors.orientation_noise', 0.006, 'orientation noise std (rad)'),
    Param('sensors.orientation_bias', 0.008, 'orientation bias std (rad)'),
    Param('sensors.joint_latency_periods', 0, 'joint_states latency (control periods)'),
    Param('sensors.imu_latency_periods', 0, 'imu/data latency (control periods)'),
    Param('physics.foot_friction', 0.0, 'foot sliding friction (0 = the model\'s)'),
    Param('physics.motor_strength', 1.0, 'scale of every motor\'s torque'),
    Param('physics.joint_friction_scale', 1.0, 'scale of the joint frictionloss'),
    Param('physics.damping_scale', 1.0, 'scale of the joint damping'),
    Param('physics.armature_scale', 1.0, 'scale of the joint armature'),
    Param('physics.base_mass_delta', 0.0, 'mass added to the torso (kg)'),
    Param('physics.start_x', 0.0, 'start position offset along world x (m)'),
    Param('physics.start_y', 0.0, 'start position offset along world y (m)'),
    Param('physics.start_yaw', 0.0, 'start heading (rad)'),
)

USAGE = """usage: ros2 run hexapod_sim_bridge sim_bridge [--ros-args [-p NAME:=VALUE]...
                                               [--params-file config/sim_bridge.yaml]]

MuJoCo simulation standing in for driver_node and imu_node.
Publishes joint_states, imu/data, sim/odom, diagnostics (and /clock when on sim time:
lockstep, or use_sim_time); subscribes joint_effort_cmd, joint_position_cmd; services
~/reset (std_srvs/Trigger), ~/pause (std_srvs/SetBool).

parameters (name = default):
""" + '\n'.join(f'  {p.name} = {p.default!r}\n      {p.description}' for p in PARAMETERS)

_RELIABLE_1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def _stamp_of(seconds: float) -> TimeMsg:
    nanos = int(round(seconds * 1e9))
    return TimeMsg(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


def _set_quaternion(target, wxyz) -> None:
    target.w, target.x, target.y, target.z = (float(v) for v in wxyz)


def _set_vector(target, xyz) -> None:
    target.x, target.y, target.z = (float(v) for v in xyz)


def default_params(**overrides: Any) -> dict[str, Any]:
    """Every parameter's declared default, with ``overrides`` (unknown names rejected)."""
    values = {param.name: param.default for param in PARAMETERS}
    unknown = set(overrides) - set(values)
    if unknown:
        raise ValueError(f'unknown sim_bridge parameters {sorted(unknown)}')
    values.update(overrides)
    return values


def sim_config(p: Mapping[str, Any]) -> SimConfig:
    """The :class:`SimConfig` of a full parameter mapping (the node's, or a no-ROS run's)."""
    sensor_names = {f.name for f in fields(SensorConfig)}
    physics_names = {f.name for f in fields(PhysicsConfig)}
    return SimConfig(
        scene=p['scene'], rough_height=p['rough_height'], terrain_seed=p['terrain_seed'],
        control_period=p['control_period'], kp=p['kp'], kd=p['kd'],
        damping_kd=p['damping_kd'], command_timeout_periods=p['command_timeout_periods'],
        damping_periods=p['damping_periods'],
        hold_home_until_command=p['hold_home_until_command'],
        torque_speed_envelope=p['torque_speed_envelope'],
        sensors=SensorConfig(**{n: p[f'sensors.{n}'] for n in sensor_names}),
        physics=PhysicsConfig(**{n: float(p[f'physics.{n}']) for n in physics_names}))


class SimBridgeNode(Node):
    """The simulated robot's ROS face. Raises ValueError/ModelLoadError on bad parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim_bridge', **kwargs)
        p = self._declare_parameters()
        self.mode = p['mode']
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        self.lockstep_timeout = float(p['lockstep_timeout'])
        if not math.isfinite(self.lockstep_timeout) or self.lockstep_timeout <= 0.0:
            raise ValueError(f'lockstep_timeout must be > 0 s, got {self.lockstep_timeout!r}')
        if not p['diagnostics_period'] > 0.0:
            raise ValueError(f'diagnostics_period must be > 0 s, got {p["diagnostics_period"]!r}')
        self.covariances = tuple(_covariance(n, p[n]) for n in (
            'imu_orientation_covariance', 'imu_angular_velocity_covariance',
            'imu_linear_acceleration_covariance'))
        for name in ('imu_frame_id', 'odom_frame_id', 'base_frame_id'):
            if not p[name]:
                raise ValueError(f'{name} must be a non-empty frame name')
        self.config = sim_config(p)
        self.core = SimCore(self.config)
        self.frames = (p['imu_frame_id'], p['odom_frame_id'], p['base_frame_id'])
        if p['video_path']:
            self.core.start_video(p['video_path'], width=p['video_width'],
                                  height=p['video_height'], fps=p['video_fps'])

        self.paused = False
        self.counts: Counter[str] = Counter()  # accepted/rejected commands, timeouts
        self.last_reject = ''
        self._last_step_wall = time.monotonic()
        #: wall time, sim time, counts and divergences at the last diagnostics message
        self._diag_mark: tuple[float, float, Counter[str], int] = (
            time.monotonic(), self.core.time, Counter(), 0)

        self._pub_joints = self.create_publisher(JointState, 'joint_states',
                                                 qos_profile_sensor_data)
        self._pub_imu = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self._pub_odom = self.create_publisher(Odometry, 'sim/odom', 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        # Sim time on the stamps and on /clock in lockstep, and in realtime when this node
        # has use_sim_time (the bridge is then the graph's clock); else wall-clock stamps.
        self.sim_clock = self.mode == 'lockstep' or bool(
            self.get_parameter('use_sim_time').value)
        # rclpy's TimeSource listens on /clock whatever the namespace, so this one is absolute.
        self._pub_clock = (self.create_publisher(ClockMsg, '/clock', 10)
                           if self.sim_clock else None)
        self.create_subscription(JointState, 'joint_effort_cmd', self._on_effort, _RELIABLE_1)
        self.create_subscription(JointState, 'joint_position_cmd', self._on_position,
                                 _RELIABLE_1)
        self.create_subscription(Vector3, 'sim/push', self._on_push, _RELIABLE_1)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)
        # Wall-clock timers even when use_sim_time is set: the bridge is the clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == 'realtime':
            self.create_timer(self.config.control_period, self._on_realtime_tick, clock=steady)
        else:
            self.create_timer(min(self.lockstep_timeout / 4.0, 0.01), self._on_lockstep_check,
                              clock=steady)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics, clock=steady)
        self._publish_state()
        self.get_logger().info(
            f'scene {self.config.scene!r}, mode {self.mode}, control period '
            f'{self.config.control_period} s ({self.core.substeps} physics steps)'
            + (f', video -> {self.core.video.path}' if self.core.video else ''))

    # --- parameters ---------------------------------------------------------------------

    def _declare_parameters(self) -> dict[str, Any]:
        values: dict[str, Any] = {}
        for param in PARAMETERS:
            descriptor = ParameterDescriptor(description=param.description, read_only=True)
            values[param.name] = self.declare_parameter(
                param.name, param.default, descriptor).value
        return values

    # --- stepping and publishing --------------------------------------------------------

    def _step(self) -> None:
        self.core.step_control_period()
        self._last_step_wall = time.monotonic()
        self._publish_state()

    def _on_realtime_tick(self) -> None:
        if not self.paused:
            self._step()

    def _on_lockstep_check(self) -> None:
        if self.paused or time.monotonic() - self._last_step_wall < self.lockstep_timeout:
            return
        self.counts['lockstep_timeouts'] += 1
        self._step()

    def _stamp(self) -> TimeMsg:
        if self.sim_clock:
            return _stamp_of(self.core.time)
        return self.get_clock().now().to_msg()

    def _publish_state(self) -> None:
        stamp = self._stamp()
        if self._pub_clock is not None:
            self._pub_clock.publish(ClockMsg(clock=stamp))
        joints = self.core.joint_reading()
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(JOINT_NAMES)
        msg.position = joints.position.tolist()
        msg.velocity = joints.velocity.tolist()
        msg.effort = joints.effort.tolist()
        # imu/data first: a controller that steps on joint_states then has both readings
        # of this instant (training builds its observation from one state).
        self._pub_imu.publish(self._imu_msg(stamp))
        self._pub_joints.publish(msg)
        self._pub_odom.publish(self._odom_msg(stamp))

    def _imu_msg(self, stamp: TimeMsg) -> Imu:
        reading = self.core.imu_reading()
        msg = Imu()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frames[0]
        _set_quaternion(msg.orientation, reading.orientation)
        _set_vector(msg.angular_velocity, reading.angular_velocity)
        _set_vector(msg.linear_acceleration, reading.linear_acceleration)
        (msg.orientation_covariance, msg.angular_velocity_covariance,
         msg.linear_acceleration_covariance) = self.covariances
        return msg

    def _odom_msg(self, stamp: TimeMsg) -> Odometry:
        truth = self.core.ground_truth()
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frames[1]
        msg.child_frame_id = self.frames[2]
        _set_vector(msg.pose.pose.position, truth.position)
        _set_quaternion(msg.pose.pose.orientation, truth.orientation)
        # nav_msgs/Odometry: the twist is expressed in child_frame_id (the torso).
        _set_vector(msg.twist.twist.linear, truth.linear_velocity_body)
        _set_vector(msg.twist.twist.angular, truth.angular_velocity_body)
        return msg

    # --- commands -----------------------------------------------------------------------

    def _on_effort(self, msg: JointState) -> None:
        self._on_command('effort', msg)

    def _on_position(self, msg: JointState) -> None:
        self._on_command('position', msg)

    def _on_command(self, kind: str, msg: JointState) -> None:
        parse = parse_effort_command if kind == 'effort' else parse_position_command
        try:
            cmd = parse(msg.name, msg.position, msg.velocity, msg.effort)
        except CommandError as err:
            self.counts[f'rejected_{kind}'] += 1
            self.counts[f'rejected_{err.reason}'] += 1
            self.last_reject = f'joint_{kind}_cmd: {err}'
            self.get_logger().warning(f'rejected {self.last_reject}', throttle_duration_sec=1.0)
            return
        if isinstance(cmd, EffortCommand):  # kind == 'effort'
            self.core.apply_effort(cmd.effort)
        else:
            self.core.apply_position(cmd.position, cmd.velocity)
        self.counts[f'accepted_{kind}'] += 1
        if self.mode == 'lockstep' and not self.paused:
            self._step()

    def _on_push(self, msg: Vector3) -> None:
        """Evaluation only: kick the torso by a world-frame velocity change (m/s)."""
        try:
            self.core.apply_push(np.array([msg.x, msg.y, msg.z]))
        except ValueError as err:
            self.counts['rejected push'] += 1
            self.last_reject = str(err)
            self.get_logger().warning(f'push rejected: {err}')
            return
        self.counts['pushes'] += 1
        self.get_logger().info(f'push of ({msg.x:.3f}, {msg.y:.3f}, {msg.z:.3f}) m/s')

    # --- services -----------------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.core.reset()
        self._publish_state()
        response.success = True
        response.message = f'reset to the home keyframe at sim time {self.core.time:.3f} s'
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        self.paused = bool(request.data)
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        self.get_logger().info(f'simulation {response.message} at {self.core.time:.3f} s')
        return response

    # --- diagnostics --------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now, sim_now = time.monotonic(), self.core.time
        wall0, sim0, counts0, divergences0 = self._diag_mark
        self._diag_mark = (now, sim_now, Counter(self.counts), self.core.divergences)
        recent = self.counts - counts0
        rtf = (sim_now - sim0) / (now - wall0) if now > wall0 else 0.0
        status = DiagnosticStatus(name=f'{self.get_name()}: simulation',
                                  hardware_id=f'mujoco:{self.config.scene}')
        problems = []
        if self.paused:
            problems.append('paused')
        if self.core.state.value in ('damping', 'off') and self.core.steps > 0:
            problems.append(f'command watchdog: {self.core.state.value}')
        rejected = recent['rejected_effort'] + recent['rejected_position']
        if rejected:
            problems.append(f'{rejected} command(s) rejected')
        if recent['lockstep_timeouts']:
            problems.append(f'{recent["lockstep_timeouts"]} lockstep timeout(s)')
        diverged = self.core.divergences > divergences0
        if diverged:
            problems.insert(0, 'physics diverged: robot reset to home')
        status.level = (DiagnosticStatus.ERROR if diverged else
                        DiagnosticStatus.WARN if problems else DiagnosticStatus.OK)
        status.message = '; '.join(problems) or 'running'
        values = {
            'mode': self.mode, 'scene': self.config.scene, 'paused': str(self.paused),
            'control_state': self.core.state.value, 'sim_time_s': f'{sim_now:.3f}',
            'control_steps': str(self.core.steps), 'real_time_factor': f'{rtf:.3f}',
            'periods_since_command': str(self.core.periods_since_command),
            'divergences': str(self.core.divergences),
            'last_reject': self.last_reject,
        }
        for key in ('accepted_effort', 'accepted_position', 'rejected_effort',
                    'rejected_position', 'lockstep_timeouts'):
            values[key] = str(self.counts[key])
        for key in sorted(k for k in self.counts if k.startswith('rejected_')):
            values.setdefault(key, str(self.counts[key]))
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._stamp()
        self._pub_diag.publish(array)

    def destroy_node(self) -> None:
        """Finish the video (if any) before the node goes."""
        try:
            path = self.core.stop_video()
            if path is not None:
                self.get_logger().info(f'video written to {path}')
        except VideoUnavailableError as err:
            self.get_logger().error(f'video not written: {err}')
        super().destroy_node()


def _wants_help(argv: list[str]) -> bool:
    user_args = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    return any(a in ('-h', '--help') for a in user_args)


def main(args: list[str] | None = None) -> int:
    """Entry point; ``args`` is a full argv (program name first), default ``sys.argv``."""
    argv = list(sys.argv if args is None else args)
    if _wants_help(argv):
        print(USAGE)
        return 0
    # rclpy's own SIGINT handler shuts the context down under a running callback, whose
    # next publish then raises: stop on a flag, between callbacks, instead.
    received = init_without_signal_handlers(argv)
    try:
        node = SimBridgeNode()
    except (ValueError, ModelLoadError, VideoUnavailableError, ParameterException) as err:
        rclpy.logging.get_logger('sim_bridge').fatal(f'cannot start: {err}')
        rclpy.try_shutdown()
        return 1
    try:
        spin_until_signal(node, received)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
