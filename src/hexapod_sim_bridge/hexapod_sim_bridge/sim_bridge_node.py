"""``sim_bridge``: the MuJoCo robot, speaking exactly the topics of driver_node + imu_node.

A thin rclpy layer over :class:`hexapod_sim_bridge.sim_core.SimCore`. Topics (relative
names, docs/design.md §3): publishes ``joint_states`` and ``imu/data`` (sensor-data QoS)
every control period, ``sim/odom`` (ground truth, evaluation only), ``/diagnostics``
(absolute, 1 Hz, status ``sim_bridge: simulation``) and, on sim time, ``/clock``;
subscribes ``joint_effort_cmd`` and ``joint_position_cmd`` (reliable, depth 1) and
``sim/push`` (geometry_msgs/Vector3, a torso kick in m/s, world frame; evaluation only).
Services ``~/reset`` (std_srvs/Trigger) and ``~/pause`` (std_srvs/SetBool).

Time: ``mode: realtime`` steps one period per tick of a wall-clock (steady) timer;
``mode: lockstep`` steps one period per accepted command (or after ``lockstep_timeout``
wall seconds without one). Stamps are sim time, published on ``/clock`` before the
sensor messages of each step, in lockstep and in realtime with ``use_sim_time``; in
realtime without it they are the node's (wall) clock and no ``/clock`` is published.

Parameters: :data:`PARAMETERS` (hexapod_description.params), all read-only; ``main`` is
``run_node``'s: exit 0 on a stop, 2 when start-up is refused (a bad parameter, a scene
that does not load, video unavailable), 1 on any other failure.
"""

from __future__ import annotations

import math
import pathlib
import time
from collections import Counter
from dataclasses import fields
from typing import Any, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool, Trigger

from hexapod_description.constants import JOINT_NAMES
from hexapod_description.diagnostics import KIND_MUJOCO, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.gaps import GapMeter
from hexapod_description.joint_command import (CommandError, EffortCommand,
                                               parse_effort_command, parse_position_command)
from hexapod_description.model import MAX_ROUGH_HEIGHT
from hexapod_description.params import COVARIANCE_RULE, Param, ParameterError, ParamTable, \
    covariance3x3, diagonal3x3
from hexapod_description.realtime import GcPauses
from hexapod_description.ros_spin import StartupError, run_node
from hexapod_sim_bridge.sensors import SensorConfig
from hexapod_sim_bridge.sim_core import (GroundTruth, ModelLoadError, PhysicsConfig, SimConfig,
                                         SimCore)
from hexapod_sim_bridge.video import VideoUnavailableError

MODES = ('realtime', 'lockstep')
#: Suffixes of the video files the bridge can write (VideoRecorder).
VIDEO_SUFFIXES = ('.gif', '.mp4')
#: History of ``sim/odom`` (design.md: reliable, depth 100).
ODOM_DEPTH = 100

_DXL_POSITION_UNIT = 2.0 * math.pi / 4096.0        # Present Position, 4096 per turn
_DXL_VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0  # Present Velocity, 0.229 rpm
_DXL_EFFORT_UNIT = 2.69e-3 * 4.1 / 2.3             # Present Current 2.69 mA x (4.1 N m / 2.3 A)


def _non_empty(value: str) -> str:
    """A :attr:`Param.check`: frame ids and the scene name must say something."""
    if not value:
        raise ValueError('must not be empty')
    return value


def _video_path(value: str) -> str:
    """A :attr:`Param.check`: '' (no video) or a file VideoRecorder can write."""
    if value and pathlib.Path(value).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f'must be \'\' or end in .gif or .mp4, got {value!r}')
    return value


def _frame_param(name: str, default: str, description: str) -> Param:
    """A frame id: an empty one would publish messages no tf consumer can place."""
    return Param(name, default, description, check=_non_empty, rule='non-empty')


def _covariance_param(name: str, default: list[float], description: str) -> Param:
    """A sensor_msgs/Imu covariance, checked as imu_node checks its own."""
    return Param(name, default, description, check=covariance3x3, rule=COVARIANCE_RULE)


def _sensor_param(name: str, default: float, description: str) -> Param:
    """A sensor noise / bias standard deviation or resolution: >= 0."""
    return Param(f'sensors.{name}', default, description, low=0.0)


#: Every parameter of the node, in the order of config/sim_bridge.yaml (which ships these
#: defaults; a test keeps the two in step). All read-only: the model is built once.
PARAMETERS = ParamTable(
    node='sim_bridge', package='hexapod_sim_bridge', executable='sim_bridge',
    summary='MuJoCo simulation standing in for driver_node and imu_node.\n'
            'Publishes joint_states, imu/data, sim/odom, /diagnostics (and /clock when on sim\n'
            'time: lockstep, or use_sim_time); subscribes joint_effort_cmd, joint_position_cmd,\n'
            'sim/push; services ~/reset (std_srvs/Trigger), ~/pause (std_srvs/SetBool).',
    params=(
        Param('scene', 'flat', 'scene name (flat, rough, stairs_down, stairs_up) or an MJCF '
              'path', check=_non_empty, rule='non-empty'),
        Param('rough_height', 0.03, 'peak-to-valley height of the rough heightfield (m)',
              low=0.0, high=MAX_ROUGH_HEIGHT),
        Param('terrain_seed', 0, 'seed of the rough heightfield', low=0),
        Param('mode', 'realtime', 'realtime (wall-clock timer) or lockstep (one period per '
              'command)', choices=MODES),
        Param('control_period', 0.02, 'control period (s); a whole multiple of the physics '
              'step', low=0.0, open_low=True),
        Param('lockstep_timeout', 0.1, 'lockstep: wall seconds without a command before the '
              'sim advances anyway', low=0.0, open_low=True),
        Param('kp', 50.0, 'joint_position_cmd PD stiffness (N m/rad)', low=0.0),
        Param('kd', 0.5, 'joint_position_cmd PD damping (N m s/rad)', low=0.0),
        Param('damping_kd', 0.5, 'watchdog damping gain (N m s/rad)', low=0.0),
        Param('command_timeout_periods', 3, 'control periods without a command before '
              'damping', low=1),
        Param('damping_periods', 25, 'control periods of damping before torque off', low=1),
        Param('hold_home_until_command', True, 'PD-hold the home pose until the first command '
              '(false: torque off from the start)'),
        Param('torque_speed_envelope', True, 'limit torques by the servo torque-speed '
              'envelope'),
        _frame_param('imu_frame_id', 'imu_link', 'frame_id of imu/data'),
        _covariance_param('imu_orientation_covariance',
                          diagonal3x3(1.0e-4, 1.0e-4, 2.5e-3),
                          'imu/data row-major 3x3 covariance of roll, pitch, yaw (rad^2), '
                          'as imu_node'),
        _covariance_param('imu_angular_velocity_covariance',
                          diagonal3x3(1.0e-6, 1.0e-6, 1.0e-6),
                          'imu/data angular velocity covariance ((rad/s)^2), as imu_node'),
        _covariance_param('imu_linear_acceleration_covariance',
                          diagonal3x3(2.5e-3, 2.5e-3, 2.5e-3),
                          'imu/data linear acceleration covariance ((m/s^2)^2), as '
                          'imu_node'),
        _frame_param('odom_frame_id', 'odom', 'frame_id of sim/odom'),
        _frame_param('base_frame_id', 'base_link', 'child_frame_id of sim/odom'),
        Param('diagnostics_period', 1.0, 'diagnostics period (wall s)', low=0.0,
              open_low=True),
        Param('video_path', '', 'record an off-screen video to this .gif/.mp4 ("" = off)',
              check=_video_path, rule="'' or a .gif/.mp4 path"),
        Param('video_fps', 25.0, 'video frame rate (Hz)', low=0.0, open_low=True),
        Param('video_width', 480, 'video width (px; at most the model\'s off-screen buffer)',
              low=16),
        Param('video_height', 360, 'video height (px; at most the model\'s off-screen '
              'buffer)', low=16),
        Param('sensors.seed', 0, 'seed of the sensor noise and bias draws', low=0),
        _sensor_param('joint_position_noise', 0.0, 'joint position noise std (rad)'),
        _sensor_param('joint_position_bias', 0.0, 'joint position bias std (rad)'),
        _sensor_param('joint_position_resolution', _DXL_POSITION_UNIT,
                      'joint position resolution (rad; 0 = off)'),
        _sensor_param('joint_velocity_noise', 0.02, 'joint velocity noise std (rad/s)'),
        _sensor_param('joint_velocity_bias', 0.0, 'joint velocity bias std (rad/s)'),
        _sensor_param('joint_velocity_resolution', _DXL_VELOCITY_UNIT,
                      'joint velocity resolution (rad/s; 0 = off)'),
        _sensor_param('joint_effort_noise', 0.02, 'joint effort noise std (N m)'),
        _sensor_param('joint_effort_bias', 0.0, 'joint effort bias std (N m)'),
        _sensor_param('joint_effort_resolution', _DXL_EFFORT_UNIT,
                      'joint effort resolution (N m; 0 = off)'),
        _sensor_param('gyro_noise', 0.0008, 'gyro noise std (rad/s)'),
        _sensor_param('gyro_bias', 0.0006, 'gyro bias std (rad/s)'),
        _sensor_param('accel_noise', 0.04, 'accelerometer noise std (m/s^2)'),
        _sensor_param('accel_bias', 0.03, 'accelerometer bias std (m/s^2)'),
        _sensor_param('orientation_noise', 0.006, 'orientation noise std (rad)'),
        _sensor_param('orientation_bias', 0.008, 'orientation bias std (rad)'),
        Param('sensors.joint_latency_periods', 0, 'joint_states latency (control periods)',
              low=0),
        Param('sensors.imu_latency_periods', 0, 'imu/data latency (control periods)', low=0),
        Param('physics.foot_friction', 0.0, 'foot sliding friction (0 = the model\'s)',
              low=0.0),
        Param('physics.motor_strength', 1.0, 'scale of every motor\'s torque', low=0.0,
              open_low=True),
        Param('physics.joint_friction_scale', 1.0, 'scale of the joint frictionloss',
              low=0.0),
        Param('physics.damping_scale', 1.0, 'scale of the joint damping', low=0.0),
        Param('physics.armature_scale', 1.0, 'scale of the joint armature', low=0.0),
        Param('physics.base_mass_delta', 0.0, 'mass added to the torso (kg); the torso must '
              'keep a positive mass'),
        Param('physics.start_x', 0.0, 'start position offset along world x (m)'),
        Param('physics.start_y', 0.0, 'start position offset along world y (m)'),
        Param('physics.start_yaw', 0.0, 'start heading (rad)'),
    ))

_RELIABLE_1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def _stamp_of(seconds: float) -> TimeMsg:
    nanos = int(round(seconds * 1e9))
    return TimeMsg(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


def _set_quaternion(target, wxyz) -> None:
    target.w, target.x, target.y, target.z = (float(v) for v in wxyz)


def _set_vector(target, xyz) -> None:
    target.x, target.y, target.z = (float(v) for v in xyz)


def sim_config(p: Mapping[str, Any]) -> SimConfig:
    """The :class:`SimConfig` of a full parameter mapping (the node's, or a no-ROS run's)."""
    sensor_names = {f.name for f in fields(SensorConfig)}
    return SimConfig(
        scene=p['scene'], rough_height=p['rough_height'], terrain_seed=p['terrain_seed'],
        control_period=p['control_period'], kp=p['kp'], kd=p['kd'],
        damping_kd=p['damping_kd'], command_timeout_periods=p['command_timeout_periods'],
        damping_periods=p['damping_periods'],
        hold_home_until_command=p['hold_home_until_command'],
        torque_speed_envelope=p['torque_speed_envelope'],
        sensors=SensorConfig(**{n: p[f'sensors.{n}'] for n in sensor_names}),
        physics=physics_config(p))


def physics_config(p: Mapping[str, Any]) -> PhysicsConfig:
    """The :class:`PhysicsConfig` of the ``physics.*`` values of a parameter mapping (the
    bridge's, or another simulator's that declares the same :data:`PHYSICS_PARAMETERS`)."""
    return PhysicsConfig(**{f.name: float(p[f'physics.{f.name}'])
                            for f in fields(PhysicsConfig)})


#: The ``physics.*`` parameters, for another node that simulates the same robot.
PHYSICS_PARAMETERS = tuple(PARAMETERS[name] for name in PARAMETERS.names
                           if name.startswith('physics.'))


def odometry_msg(truth: GroundTruth, stamp: TimeMsg, frame_id: str,
                 child_frame_id: str) -> Odometry:
    """``sim/odom`` of a ground truth: pose in ``frame_id``, twist in ``child_frame_id``
    (the torso, as nav_msgs/Odometry specifies); covariances 0 (exact)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    _set_vector(msg.pose.pose.position, truth.position)
    _set_quaternion(msg.pose.pose.orientation, truth.orientation)
    _set_vector(msg.twist.twist.linear, truth.linear_velocity_body)
    _set_vector(msg.twist.twist.angular, truth.angular_velocity_body)
    return msg


class SimBridgeNode(Node):
    """The simulated robot's ROS face.

    Refuses to start (for ``run_node``'s exit 2) with ParameterError for a bad parameter
    (including what SimConfig, the scene and the video recorder reject) and StartupError
    when the scene cannot be loaded or video cannot be written on this machine.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('sim_bridge', **kwargs)
        p = PARAMETERS.declare(self)
        self.mode = p['mode']
        self.lockstep_timeout = p['lockstep_timeout']
        self.covariances = (p['imu_orientation_covariance'],
                            p['imu_angular_velocity_covariance'],
                            p['imu_linear_acceleration_covariance'])
        self.frames = (p['imu_frame_id'], p['odom_frame_id'], p['base_frame_id'])
        try:  # what the table cannot check: the physics step, the torso mass, the buffer
            self.config = sim_config(p)
            self.core = SimCore(self.config)
            if p['video_path']:
                self.core.start_video(p['video_path'], width=p['video_width'],
                                      height=p['video_height'], fps=p['video_fps'])
        except (ModelLoadError, VideoUnavailableError) as exc:
            raise StartupError(str(exc)) from exc
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self._diagnostics = DiagnosticsPublisher(self)
        self._hardware_id = hardware_id(KIND_MUJOCO, self.config.scene)

        self.paused = False
        self.counts: Counter[str] = Counter()  # accepted/rejected commands, timeouts
        self.last_reject = ''
        self._last_step_wall = time.monotonic()
        self._publish_walls = (0.0, 0.0, 0.0)  # imu/data, joint_states, sim/odom (s)
        #: Where the real-time loop stopped (the policy's stale window is a few periods):
        #: gaps between ticks over two periods, steps over one, and the collector's pauses
        #: meanwhile; each logged with its time at the next diagnostics.
        self.tick_gaps = GapMeter(2.0 * self.config.control_period)
        #: a slow step's ``detail`` is its split: (physics wall, physics CPU, publish wall,
        #: publish CPU, then the wall time of each publish: imu/data, joint_states,
        #: sim/odom) in s; CPU time well under wall time means the thread waited (the
        #: scheduler, a lock), not that it computed
        self.slow_steps = GapMeter(self.config.control_period)
        self.gc_pauses = GcPauses().install()
        #: wall time, sim time, counts and divergences at the last diagnostics message
        self._diag_mark: tuple[float, float, Counter[str], int] = (
            time.monotonic(), self.core.time, Counter(), 0)

        self._pub_joints = self.create_publisher(JointState, 'joint_states',
                                                 qos_profile_sensor_data)
        self._pub_imu = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        # A deep history: the evaluators' and the recorder's reliable subscriptions then
        # recover every sample they were late for on a loaded machine (depth 10 lost some).
        self._pub_odom = self.create_publisher(Odometry, 'sim/odom', ODOM_DEPTH)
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

    # --- stepping and publishing --------------------------------------------------------

    def _step(self) -> None:
        """One control period and its messages; a step over one period is kept split into
        physics and publish, wall and CPU time."""
        start, cpu0 = time.monotonic(), time.thread_time()
        self.core.step_control_period()
        self._last_step_wall = stepped = time.monotonic()
        cpu1 = time.thread_time()
        self._publish_state()
        end = time.monotonic()
        split: tuple[float, ...] = ()
        if end - start > self.config.control_period:
            split = (stepped - start, cpu1 - cpu0, end - stepped, time.thread_time() - cpu1,
                     *self._publish_walls)
        self.slow_steps.observe(end, end - start, split)

    def _on_realtime_tick(self) -> None:
        if self.paused:
            self.tick_gaps.restart()
            return
        self.tick_gaps.tick(time.monotonic())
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
        imu, odom = self._imu_msg(stamp), self._odom_msg(stamp)
        t0 = time.monotonic()
        self._pub_imu.publish(imu)
        t1 = time.monotonic()
        self._pub_joints.publish(msg)
        t2 = time.monotonic()
        self._pub_odom.publish(odom)
        self._publish_walls = (t1 - t0, t2 - t1, time.monotonic() - t2)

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
        return odometry_msg(self.core.ground_truth(), stamp, self.frames[1], self.frames[2])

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
            self.counts['rejected_push'] += 1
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

    def diagnostic_status(self) -> Any:
        """The ``simulation`` status since the last one: state, counts, real-time factor."""
        now, sim_now = time.monotonic(), self.core.time
        wall0, sim0, counts0, divergences0 = self._diag_mark
        self._diag_mark = (now, sim_now, Counter(self.counts), self.core.divergences)
        recent = self.counts - counts0
        rtf = (sim_now - sim0) / (now - wall0) if now > wall0 else 0.0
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
        level = Level.ERROR if diverged else Level.WARN if problems else Level.OK
        values: dict[str, Any] = {
            'mode': self.mode, 'scene': self.config.scene, 'paused': self.paused,
            'control_state': self.core.state.value, 'sim_time_s': f'{sim_now:.3f}',
            'control_steps': self.core.steps, 'real_time_factor': f'{rtf:.3f}',
            'periods_since_command': self.core.periods_since_command,
            'divergences': self.core.divergences,
            'last_reject': self.last_reject,
            'tick_gaps_over_2_periods': self.tick_gaps.count,
            'tick_gap_max_ms': round(self.tick_gaps.max_s * 1e3, 1),
            'step_max_ms': round(self.slow_steps.max_s * 1e3, 1),
            'gc_pauses': self.gc_pauses.summary(),
        }
        for key in ('accepted_effort', 'accepted_position', 'rejected_effort',
                    'rejected_position', 'rejected_push', 'lockstep_timeouts'):
            values[key] = self.counts[key]
        for key in sorted(k for k in self.counts if k.startswith('rejected_')):
            values.setdefault(key, self.counts[key])
        return self._diagnostics.status('simulation', level, '; '.join(problems) or 'running',
                                        values, self._hardware_id)

    def _publish_diagnostics(self) -> None:
        offset = time.time() - time.monotonic()
        for name, meter in (('tick', self.tick_gaps), ('step', self.slow_steps)):
            for gap in meter.unread():
                detail = ('' if not gap.detail else ': physics {:.1f} ms (CPU {:.1f}), publish '
                          '{:.1f} ms (CPU {:.1f}; imu/data {:.1f}, joint_states {:.1f}, '
                          'sim/odom {:.1f})'.format(*(v * 1e3 for v in gap.detail)))
                self.get_logger().warning(
                    f'stall: {name} held up {gap.length * 1e3:.1f} ms, from wall time '
                    f'{gap.start + offset:.3f} s (monotonic {gap.start:.3f} s){detail}; gc '
                    f'{self.gc_pauses.summary()}')
        self._diagnostics.publish([self.diagnostic_status()], stamp=self._stamp())

    def destroy_node(self) -> None:
        """Finish the video (if any) before the node goes."""
        try:
            path = self.core.stop_video()
            if path is not None:
                self.get_logger().info(f'video written to {path}')
        except VideoUnavailableError as err:
            self.get_logger().error(f'video not written: {err}')
        self.gc_pauses.remove()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_sim_bridge sim_bridge [--ros-args ...]``; ``--help`` exits without ROS.

    ``args`` is a full argv (program name first), default ``sys.argv``.
    """
    return run_node(PARAMETERS, SimBridgeNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
