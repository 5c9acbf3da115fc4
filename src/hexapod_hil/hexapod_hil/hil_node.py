"""``hil_sim``: the thin ROS face of :class:`~hexapod_hil.hil_core.HilSim`.

The simulator itself talks to the robot graph only through its two serial lines (the
Dynamixel bus and the EBIMU, each on a pty behind a stable link). This node adds what
an evaluation needs beside them: ``sim/odom`` (the torso's ground truth, wall-clock
stamps, reliable, depth 10, like the sim bridge's; evaluation only), ``sim/push``
(geometry_msgs/Vector3, a torso kick in m/s, world frame, as the bridge's: the stairs
harness's push runs), ``/diagnostics``
(status ``hil_sim: simulation``, kind ``mujoco``, with what the emulated servos hold, so
a test reads Torque Enable and Goal Current from the emulator's side), and two
run-time parameters that inject faults: ``faults.missing_ids`` (servos that stop
answering) and ``faults.imu_unplugged`` (the EBIMU's cable pulled).

Parameters: :data:`PARAMETERS`; ``main`` is ``run_node``'s (exit 0 on a stop, 2 when
start-up is refused, 1 on any other failure).
"""

from __future__ import annotations

import pathlib
import sys
import time
from typing import Any, Sequence

from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hexapod_description.diagnostics import KIND_MUJOCO, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.params import Param, ParamTable
from hexapod_description.ros_spin import StartupError, run_node
from hexapod_driver.emulator import parse_ids
from hexapod_driver.joint_map import JointMapError, load_joint_map
from hexapod_driver.protocol import BAUD_RATE_VALUES
from hexapod_driver.units import UnitsError, get_model
from hexapod_hil.hil_core import HilConfig, HilError
from hexapod_hil.hil_process import HilProcess
from hexapod_sim_bridge.sim_bridge_node import PHYSICS_PARAMETERS, odometry_msg, \
    physics_config
from hexapod_sim_bridge.sim_core import ModelLoadError


def _id_list(value: str) -> str:
    """A :attr:`Param.check`: '' or IDs as the emulator's CLI takes them ('7', '1,5-7')."""
    if value.strip():
        parse_ids(value)
    return value


def _ids(value: str) -> list[int]:
    return parse_ids(value) if value.strip() else []


PARAMETERS = ParamTable(
    node='hil_sim', package='hexapod_hil', executable='hil_sim',
    summary='MuJoCo behind an emulated Dynamixel bus and an emulated EBIMU, each on a pty:\n'
            'driver_node and imu_node open the links with their robot configuration.\n'
            'Publishes sim/odom (ground truth) and /diagnostics; faults.* inject faults.',
    params=(
        Param('dxl_link', '/tmp/hexapod_hil/dxl', 'symlink to the Dynamixel bus pty '
              '(driver_node port)'),
        Param('imu_link', '/tmp/hexapod_hil/ebimu', 'symlink to the EBIMU pty (imu_node '
              'port)'),
        Param('scene', 'flat', 'scene name (flat, rough, stairs_down, stairs_up) or an MJCF '
              'path'),
        Param('rough_height', 0.03, 'peak-to-valley height of the rough heightfield (m)',
              low=0.0, high=0.2),
        Param('terrain_seed', 0, 'seed of the rough heightfield', low=0),
        Param('baud_rate', 1_000_000, 'the servos\' baud rate: replies are paced at it '
              '(bit/s)', choices=tuple(sorted(BAUD_RATE_VALUES.values()))),
        Param('usb_latency_ms', 1.0, 'USB latency timer of the adapter, once per reply (ms)',
              low=0.0, high=100.0),
        Param('servo_model', 'XM430-W350', 'servo model of the driver\'s units table'),
        Param('joint_map_file', '', 'joint map YAML ("" = the driver\'s shipped one)'),
        Param('torque_speed_envelope', True, 'limit each physics step\'s torque by the '
              'servo torque-speed envelope'),
        Param('imu_axis_remap', ['x', '-y', '-z'], 'how the EBIMU is mounted: sensor axis '
              'of REP-103 x, y, z (imu_node axis_remap)', length=3),
        Param('sensors.seed', 0, 'seed of the IMU noise and bias draws', low=0),
        *PHYSICS_PARAMETERS,
        Param('odom_rate', 50.0, 'sim/odom rate (Hz, wall clock)', low=1.0, high=500.0),
        Param('odom_frame_id', 'odom', 'frame_id of sim/odom'),
        Param('base_frame_id', 'base_link', 'child_frame_id of sim/odom'),
        Param('diagnostics_period', 1.0, 'diagnostics period (wall s)', low=0.01,
              high=60.0),
        Param('faults.missing_ids', '', 'servo IDs that do not answer, e.g. 7 or 1,5-7 '
              '("" = none)', check=_id_list, rule="'' or IDs like 1,5-7", read_only=False),
        Param('faults.imu_unplugged', False, 'EBIMU cable pulled', read_only=False),
    ))


def gc_pause_line(end: float, length: float, generation: int, offset: float) -> str:
    """The log line of one collector pause in the simulator's process, ended at monotonic
    ``end`` (``offset``: wall minus monotonic time); ``bench_hil`` lines stalls up with it."""
    return (f'gc pause: gen{generation} {length * 1e3:.1f} ms in the simulator, from wall '
            f'time {end - length + offset:.3f} s (monotonic {end - length:.3f} s)')


class HilSimNode(Node):
    """Builds and runs the simulator; publishes ground truth and diagnostics."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('hil_sim', **kwargs)
        p = PARAMETERS.declare(self, on_change=self._on_faults)
        try:
            units = get_model(p['servo_model'])
            joints = load_joint_map(p['joint_map_file']) if p['joint_map_file'] else None
            self.sim = HilProcess(HilConfig(
                dxl_link=pathlib.Path(p['dxl_link']), imu_link=pathlib.Path(p['imu_link']),
                scene=p['scene'], rough_height=p['rough_height'],
                terrain_seed=p['terrain_seed'], baud_rate=p['baud_rate'],
                usb_latency_s=p['usb_latency_ms'] / 1000.0, servo_model=units,
                joint_map=joints, torque_speed_envelope=p['torque_speed_envelope'],
                imu_axis_remap=tuple(p['imu_axis_remap']), sensor_seed=p['sensors.seed'],
                physics=physics_config(p)))
        except (UnitsError, JointMapError, ModelLoadError, HilError, ValueError,
                OSError) as exc:
            raise StartupError(str(exc)) from exc
        self.frames = (p['odom_frame_id'], p['base_frame_id'])
        self._pub_odom = self.create_publisher(Odometry, 'sim/odom', 10)
        self.pushes = self.rejected_pushes = 0
        self.create_subscription(Vector3, 'sim/push', self._on_push,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._diagnostics = DiagnosticsPublisher(self)
        self._hardware = hardware_id(KIND_MUJOCO, p['scene'])
        self._last = (self.sim.sim_time, self.get_clock().now().nanoseconds * 1e-9)
        self._params = p
        # The links appear only once the node spins, after its own start-up (ros_spin's
        # full collection and gc.freeze()); the simulator's process settled its own.
        self._starter = self.create_timer(0.0, self._start)
        self.create_timer(1.0 / p['odom_rate'], self._publish_odom)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)

    def _start(self) -> None:
        """First callback: plug both wires in and start the physics."""
        self._starter.cancel()
        self.sim.start()
        self._on_faults(self._params)

    def _on_faults(self, values: dict[str, Any]) -> str:
        """Apply ``faults.*`` (at start and on ``set_parameters``); '' = accepted."""
        sim = getattr(self, 'sim', None)
        if sim is None:
            return ''
        try:
            sim.set_missing_ids(_ids(values['faults.missing_ids']))
            sim.set_imu_plugged(not values['faults.imu_unplugged'])
        except HilError as err:
            return f'simulator lost: {err}'
        return ''

    def _on_push(self, msg: Vector3) -> None:
        """Evaluation only: kick the torso by a world-frame velocity change (m/s)."""
        try:
            self.sim.push((msg.x, msg.y, msg.z))
        except (ValueError, HilError) as err:
            self.rejected_pushes += 1
            self.get_logger().warning(f'push rejected: {err}')
            return
        self.pushes += 1
        self.get_logger().info(f'push of ({msg.x:.3f}, {msg.y:.3f}, {msg.z:.3f}) m/s')

    def _publish_odom(self) -> None:
        try:
            truth = self.sim.ground_truth()
        except HilError as err:  # diagnostics say ERROR; the wires are gone with it
            self.get_logger().error(f'no ground truth: {err}', throttle_duration_sec=5.0)
            return
        self._pub_odom.publish(odometry_msg(truth, self.get_clock().now().to_msg(),
                                            *self.frames))

    def _report_stalls(self, status: dict[str, Any]) -> dict[str, Any]:
        """Log each stall since the last report (wall-clock time, so it lines up with the
        other nodes' logs) and return the counters for diagnostics."""
        offset = time.time() - time.monotonic()
        for name, gap in status['new_stalls']:
            self.get_logger().warning(
                f'stall: {name} held up {gap.length * 1e3:.1f} ms, from wall time '
                f'{gap.start + offset:.3f} s (monotonic {gap.start:.3f} s)')
        for end, length, generation in status['new_gc_pauses']:
            self.get_logger().warning(gc_pause_line(end, length, generation, offset))
        for at, dxl_id, silence in status['new_watchdog_expiries']:
            self.get_logger().warning(
                f'bus watchdog of ID {dxl_id} expired: no instruction for '
                f'{silence * 1e3:.1f} ms, at wall time {at + offset:.3f} s '
                f'(monotonic {at:.3f} s)')
        stalls = {f'{name}_{key}': value for name, (count, longest) in status['stalls'].items()
                  for key, value in (('stalls', count), ('max_ms', round(longest * 1e3, 2)))}
        collections = {f'gc_{gen}_{key}': value for gen, (count, longest) in status['gc'].items()
                       for key, value in (('count', count), ('max_ms', round(longest * 1e3, 2)))}
        return {**stalls, **collections}

    def _publish_diagnostics(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        try:
            st = self.sim.status()
        except HilError as err:
            self._diagnostics.publish([self._diagnostics.status(
                'simulation', Level.ERROR, f'simulator lost: {err}', {}, self._hardware)])
            return
        sim_t = st['sim_time_s']
        rtf = (sim_t - self._last[0]) / max(now - self._last[1], 1e-9)
        self._last = (sim_t, now)
        level, message = Level.OK, 'running'
        if st['missing_ids'] or not st['imu_plugged']:
            level, message = Level.WARN, 'faults injected'

        def ids(key: str) -> str:
            return ','.join(str(i) for i in st[key])

        values = {
            'sim_time_s': round(sim_t, 3), 'physics_steps': st['physics_steps'],
            'real_time_factor': round(rtf, 3), 'resyncs': st['resyncs'],
            'max_lag_ms': round(st['max_lag_s'] * 1e3, 2),
            'torque_enabled': len(st['torque_enabled_ids']),
            'torque_enabled_ids': ids('torque_enabled_ids'),
            'goal_current_max_abs': st['goal_current_max_abs'],
            'watchdog_expired_ids': ids('watchdog_expired_ids'),
            'energised_ids': ids('energised_ids'), 'missing_ids': ids('missing_ids'),
            'imu_plugged': st['imu_plugged'], 'imu_lines_sent': st['imu_lines_sent'],
            'bus_replies_sent': st['bus_replies_sent'],
            **{f'bus_{k}': v for k, v in st['bus_cycles'].items()},
            'torso_height_m': round(st['torso_height_m'], 4),
            'pushes': self.pushes, 'rejected_pushes': self.rejected_pushes,
            'core_pid': self.sim.pid or 0, 'watchdog_expiries': st['watchdog_expiries'],
            **self._report_stalls(st),
        }
        self._diagnostics.publish([self._diagnostics.status(
            'simulation', level, message, values, self._hardware)])

    def destroy_node(self) -> None:
        self.sim.stop()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_hil hil_sim [--ros-args ...]``; ``--help`` exits without ROS."""
    return run_node(PARAMETERS, HilSimNode, args)


if __name__ == '__main__':
    sys.exit(main())
