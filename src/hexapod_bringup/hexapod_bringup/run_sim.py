"""``make sim``: the simulated robot walks a scripted cmd_vel profile; a report follows.

Starts the simulation graph (``sim_bridge`` + ``policy_node`` when a shipped policy
exists, else + ``rtmg_node``, the paper's position baseline), drives ``cmd_vel`` through
:data:`hexapod_bringup.scenario.DEFAULT_PROFILE` in sim time, records ``sim/odom`` and
writes ``<out>/report.json`` and ``<out>/tracking.png`` (and a video when asked).

Under the policy the report also holds the no-ROS reference of the same run
(:mod:`hexapod_bringup.reference`: the graph's physics and policy step called directly)
and, per segment, the mean speeds of both: the difference is what the ROS layer adds.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import json
import logging
import math
import os
import pathlib
import shutil
import sys
import time
from typing import Any, Callable, Sequence

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, Vector3
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from hexapod_description.diagnostics import DIAGNOSTICS_TOPIC, Level, status_namespace, \
    values_of
from hexapod_description.frames import yaw_of
from hexapod_description.model import STAIRS_COURSES
from hexapod_description.realtime import RealtimeError, RealtimeSettings
from hexapod_bringup.graph import RECORDER_NAME, GraphError, GraphRunner, GraphSpec, \
    load_graph, with_recorder
from hexapod_bringup.reference import run_reference
from hexapod_bringup.plot import plot_recording, recording_from_bag
from hexapod_bringup.scenario import (DEFAULT_PROFILE, HeadingHold, Recording, Segment,
                                      StateChanges,
                                      command_at, compute_report, plot_tracking,
                                      profile_duration, segment_speeds)

LOG = logging.getLogger('run_sim')
SCENES = ('flat', 'rough', 'stairs_down', 'stairs_up')
#: ``--hil``: sim time from the policy's first command to the profile's start, in which
#: the robot, limp on its belly after the driver armed at zero current, stands up.
HIL_STAND_UP_S = 3.0
#: How often the operator repeats a managed node's failed configure before giving up.
RECONFIGURE_TRIES = 3
#: Safety trips before the profile's start (of any node) after which the operator stops
#: enabling and re-arming: the run then starts on what is left, the trips in its events.
PRESTART_TRIPS = 6


def shipped_policy() -> pathlib.Path | None:
    """The policy that ``policy_node`` loads by default, if one has been shipped."""
    from importlib import resources
    path = resources.files('hexapod_policy') / 'models' / 'policy.onnx'
    return pathlib.Path(str(path)) if path.is_file() else None


#: The graph's control period (s): one odometry sample per step (design.md, 50 Hz).
CONTROL_PERIOD_S = 0.02


class ScenarioNode(Node):
    """Publishes the profile's command in sim time and records the ground truth.

    The profile's clock starts ``settle_s`` after the first odometry that follows the
    controller's first command: a controller that is still loading (an ONNX policy takes
    a while on a busy machine) must not lose the first segment to the bridge's hold.
    Safety-state changes on ``diagnostics`` (a status with a ``state`` value, as
    policy_node's) go to ``rec.events``, so a run that stood still says why. With
    ``wait_for_recorder`` it does not start either before the recorder says (on
    ``/diagnostics``) that it has recorded ``sim/odom``: a lockstep bridge runs seconds of
    sim time while it is still discovering the recorder. ``enable`` names the controller's
    ``~/enable``: called until it succeeds at the start when ``enable_at_start`` (the robot
    graph waits for it), and again, as an operator would, after a safety trip that comes
    before the profile has started (a real-time graph's start-up stall); the trip stays in
    ``rec.events``. ``reconfigure`` names a managed node (the robot graph's
    ``driver_node``): when its status says it is ``unconfigured`` on an error (its
    start-up found no answer on the bus), the operator asks it to configure and activate
    again, at most :data:`RECONFIGURE_TRIES` times. ``rearm`` names that node's
    std_srvs/SetBool ``~/torque``: when the node goes ``safe`` before the profile has
    started (a start-up stall tripped it; ``safe`` is latched), the operator turns its
    torque on again, as often; after any such trip the settling starts over once the
    controller is enabled and the node re-armed.
    """

    def __init__(self, profile=DEFAULT_PROFILE, settle_s: float = 1.0,
                 until: Callable[[Recording], bool] | None = None,
                 operator: HeadingHold | None = None, wait_for_recorder: bool = False,
                 enable: str = '', enable_at_start: bool = True,
                 reconfigure: str = '', rearm: str = '', **kwargs: Any) -> None:
        super().__init__('scenario', **kwargs)
        self.profile = profile
        self.recorder_ready = not wait_for_recorder
        self.settle_s = settle_s
        self.until = until
        self.operator = operator
        self._y_yaw = (0.0, 0.0)  # torso y and heading at the latest odometry
        self.rec = Recording()
        self.t0: float | None = None
        self.sim_now = 0.0
        self.controller_seen = False
        self.cmd_pub = self.create_publisher(
            Twist, 'cmd_vel', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.push_pub = self.create_publisher(
            Vector3, 'sim/push', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        #: (sim time it was decided at, command) of every command sent
        self._sent: list[tuple[float, tuple[float, float, float]]] = []
        # Two subscriptions to the odometry. The latest sample alone times the commands
        # (an operator answers what it sees now, never a backlog). Every sample goes into
        # the report: reliable with a deep history, as the bridge offers (a best-effort one
        # lost 5-20 % of them on a loaded machine), and it may lag the latest by seconds.
        self.create_subscription(Odometry, 'sim/odom', self._on_latest_odom,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.create_subscription(Odometry, 'sim/odom', self._on_odom_sample,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        # Best effort: a listener that only needs to see one command must never make the
        # controller's reliable writer wait for its acknowledgements.
        command_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic in ('joint_effort_cmd', 'joint_position_cmd'):
            self.create_subscription(JointState, topic, self._on_controller_command, command_qos)
        self.create_timer(0.05, self._publish_cmd)
        self._states = StateChanges()
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 50)
        self.enabled = not (enable and enable_at_start)
        if enable:
            self._enable = self.create_client(Trigger, enable)
            self._enable_pending: Any = None
            self.create_timer(0.5, self._try_enable)
        self._reconfigure = reconfigure
        self.reconfigured = 0  #: configure + activate rounds asked for
        self.trips_before_start = 0  #: safe transitions seen before the profile started
        self._lifecycle_pending = False
        if reconfigure:
            self._lifecycle = self.create_client(ChangeState, f'{reconfigure}/change_state')
        self._rearm = self.create_client(SetBool, rearm) if rearm else None
        self._rearm_node = rearm.split('/')[0]
        self.rearmed = 0  #: torque-on requests sent after a trip before the profile
        self._rearm_due = False
        self._rearm_pending = False
        if rearm:
            self.create_timer(0.5, self._try_rearm)

    def _try_rearm(self) -> None:
        """Turn a tripped node's torque on again, as an operator would (``rearm``)."""
        client = self._rearm
        if client is None or not self._rearm_due or self._rearm_pending \
                or not client.service_is_ready() or self.rearmed >= RECONFIGURE_TRIES:
            return
        self.rearmed += 1
        LOG.info('%s: torque on again after a trip before the profile (%d of %d)',
                 client.srv_name, self.rearmed, RECONFIGURE_TRIES)
        self._rearm_pending = True
        future = client.call_async(SetBool.Request(data=True))
        future.add_done_callback(lambda f: self._rearm_answered(client.srv_name, f))

    def _rearm_answered(self, service: str, future: Any) -> None:
        self._rearm_pending = False
        result = future.result()
        if result is not None and result.success:
            self._rearm_due = False
        elif result is not None:
            LOG.info('%s refused: %s', service, result.message)

    def _configure_again(self, why: str) -> None:
        """Repeat a failed configure, then activate, as an operator would."""
        if self._lifecycle_pending or not self._lifecycle.service_is_ready():
            return
        if self.reconfigured >= RECONFIGURE_TRIES:
            return
        self.reconfigured += 1
        LOG.info('%s unconfigured (%s): configure and activate again (%d of %d)',
                 self._reconfigure, why, self.reconfigured, RECONFIGURE_TRIES)
        self._lifecycle_pending = True
        self._transition(Transition.TRANSITION_CONFIGURE)

    def _transition(self, transition: int) -> None:
        future = self._lifecycle.call_async(
            ChangeState.Request(transition=Transition(id=transition)))
        future.add_done_callback(lambda f: self._transition_answered(transition, f))

    def _transition_answered(self, transition: int, future: Any) -> None:
        result = future.result()
        if result is not None and result.success \
                and transition == Transition.TRANSITION_CONFIGURE:
            self._transition(Transition.TRANSITION_ACTIVATE)
            return
        if result is None or not result.success:
            LOG.info('%s: transition %d failed', self._reconfigure, transition)
        # A configure that failed again shows as unconfigured on the next status.
        self._lifecycle_pending = False

    def graph_up(self) -> bool:
        """Every participant of the run has found the simulator: this node has its
        odometry and the recorder (if any) has recorded it. A participant that matched
        the simulator later held it up for ~360 ms now and then under load (``make sim``
        with one busy core, 2026-12-17: 2 of 5 runs, each at the moment the recorder's
        first sample of the simulator arrived; one tripped the walking policy's stale
        check), so the operator enables only after that."""
        return self.recorder_ready and self.sim_now > 0.0

    def _try_enable(self) -> None:
        """Ask the controller to take over, as an operator would, once the graph is up
        and until it accepts (it refuses while its inputs are not yet fresh)."""
        if self.enabled or self._enable_pending is not None or not self.graph_up():
            return
        if not self._enable.service_is_ready():
            return
        self._enable_pending = self._enable.call_async(Trigger.Request())
        self._enable_pending.add_done_callback(self._enable_answered)

    def _enable_answered(self, future: Any) -> None:
        self._enable_pending = None
        result = future.result()
        if result is not None and result.success:
            self.enabled = True
            LOG.info('%s: %s', self._enable.srv_name, result.message)
        elif result is not None:
            LOG.info('%s refused (asking again): %s', self._enable.srv_name, result.message)

    @property
    def elapsed(self) -> float:
        """Sim time since the profile started (negative while settling)."""
        if self.t0 is None:
            return -self.settle_s
        return self.sim_now - self.t0

    def done(self) -> bool:
        """The profile is over, or ``until`` (a goal reached, a fall) ended it early."""
        if self.elapsed >= profile_duration(self.profile):
            return True
        return self._ended_early()

    def _ended_early(self) -> bool:
        return self.until is not None and len(self.rec.t) > 0 and self.until(self.rec)

    def recorded_all(self) -> bool:
        """The report holds the profile's last step (or ``until`` ended it)."""
        last_step = profile_duration(self.profile) - 1.5 * CONTROL_PERIOD_S
        return bool(self.rec.t) and self.rec.t[-1] >= last_step or self._ended_early()

    def push(self, dvx: float, dvy: float) -> None:
        """Kick the simulated torso (sim_bridge's evaluation-only ``sim/push``)."""
        msg = Vector3()
        msg.x, msg.y = float(dvx), float(dvy)
        self.push_pub.publish(msg)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        own = self.get_namespace().strip('/')
        for status in msg.status:
            if status_namespace(status.name) != own:  # another robot on the domain
                continue
            if status.name.endswith(f'{RECORDER_NAME}: recording'):
                recorded = values_of(status).get('topics_recorded', '').split(',')
                self.recorder_ready |= self.resolve_topic_name('sim/odom') in recorded
            node = status.name.split(':', 1)[0].rsplit('/', 1)[-1]
            if self._reconfigure and node == self._reconfigure \
                    and Level.of(status.level) is Level.ERROR \
                    and values_of(status).get('lifecycle') == 'unconfigured':
                self._configure_again(status.message)
            event = self._states.event(self.elapsed, status.name, values_of(status),
                                       status.message)
            if event is None:
                continue
            self.rec.events.append(event)
            LOG.info('%s -> %s at t=%.2f s: %s', status.name, event['state'], event['t'],
                     event['reason'])
            if event['state'] == 'safe' and self.elapsed < 0.0:
                self._tripped_before_start(node)

    def _tripped_before_start(self, node: str) -> None:
        """A node went safe while the robot settled: enable (and re-arm) it again and
        settle anew, as an operator would before starting the profile, up to
        :data:`PRESTART_TRIPS` times."""
        self.trips_before_start += 1
        if self.trips_before_start > PRESTART_TRIPS:
            LOG.info('%d trips before the profile started: no more enabling', PRESTART_TRIPS)
            return
        if hasattr(self, '_enable'):
            LOG.info('safe before the profile started: enabling again, as an operator')
            self.enabled = False
        if self._rearm is not None and node == self._rearm_node:
            self._rearm_due = True
        self.t0 = None
        self.controller_seen = False

    def _on_controller_command(self, msg: JointState) -> None:
        self.controller_seen = True

    def _on_latest_odom(self, msg: Odometry) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self.t0 is None and self.controller_seen and self.recorder_ready \
                and self.enabled and not self._rearm_due:
            self.t0 = stamp + self.settle_s
            self.rec.start_s = self.t0
        self.sim_now = stamp
        q = msg.pose.pose.orientation
        self._y_yaw = (msg.pose.pose.position.y, yaw_of((q.w, q.x, q.y, q.z)))
        # Also once per sim step: faster than real time (lockstep) a wall-clock rate alone
        # would let the controllers' 0.5 s (sim time) cmd_vel timeout fire between messages.
        self._publish_cmd()

    def _on_odom_sample(self, msg: Odometry) -> None:
        if self.t0 is None:
            return
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        t = stamp - self.t0
        if t < 0.0 or t >= profile_duration(self.profile) or self._ended_early():
            return
        # The command in effect: the last one decided at or before this sample's time.
        k = bisect.bisect_right([s for s, _c in self._sent], stamp) - 1
        command = self._sent[k][1] if k >= 0 else self._command(t)
        q, p, tw = msg.pose.pose.orientation, msg.pose.pose.position, msg.twist.twist
        up_z = 1.0 - 2.0 * (q.x * q.x + q.y * q.y)
        self.rec.append(t, command, (p.x, p.y, p.z),
                        (tw.linear.x, tw.linear.y, tw.angular.z, tw.angular.x, tw.angular.y),
                        up_z)

    def _command(self, t: float) -> tuple[float, float, float]:
        """The profile's command at ``t``, steered by the operator if there is one."""
        wanted = command_at(self.profile, t)
        return wanted if self.operator is None else self.operator.command(wanted, *self._y_yaw)

    def _publish_cmd(self) -> None:
        vx, vy, wz = self._command(self.elapsed) if self.elapsed >= 0 else (0, 0, 0)
        if self.elapsed >= 0 and (not self._sent or self._sent[-1][0] < self.sim_now):
            self._sent.append((self.sim_now, (vx, vy, wz)))
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(wz)
        self.cmd_pub.publish(msg)


def run_graph_profile(graph: GraphSpec, profile: Sequence[Segment], *,
                      node_overrides: dict | None = None, overrides: dict | None = None,
                      until: Callable[[Recording], bool] | None = None,
                      events: Sequence[tuple[float, Callable[[ScenarioNode], None]]] = (),
                      log_dir: pathlib.Path | None = None,
                      wall_limit_s: float = 180.0,
                      operator: HeadingHold | None = None,
                      record: pathlib.Path | None = None, enable: str = '',
                      enable_at_start: bool = True, reconfigure: str = '',
                      rearm: str = '', settle_s: float = 1.0
                      ) -> tuple[Recording, str | None]:
    """Run ``graph`` through ``profile``; return the recording and a failure reason or None.

    ``record``: a bag directory the graph's ``record`` node writes (replaced if it exists).
    ``enable``: a std_srvs/Trigger service the operator calls until it succeeds (the
    robot graph's ``policy_node/enable``), with ``enable_at_start`` false only after a
    trip before the profile's start; ``reconfigure``: a managed node whose failed
    configure the operator repeats and ``rearm`` its ``~/torque`` service, called after a
    trip before the profile's start (see :class:`ScenarioNode`); ``settle_s``: sim time
    between the
    controller's first command and the profile's start (a limp robot stands up in it).

    ``events`` are ``(t, action)`` pairs: ``action(scenario)`` runs once when the profile
    time passes ``t`` (a push, say). ``until`` may end the run early (a goal reached).
    ``operator`` steers the profile's command from the odometry (a course's centre line).
    """
    if record is not None:
        if record.exists():
            shutil.rmtree(record)
        graph = with_recorder(graph, record.resolve())
    runner = GraphRunner(graph, overrides=overrides, node_overrides=node_overrides,
                         log_dir=log_dir)
    rclpy.init()
    scenario = ScenarioNode(profile=profile, until=until, operator=operator,
                            wait_for_recorder=record is not None, enable=enable,
                            enable_at_start=enable_at_start, settle_s=settle_s,
                            reconfigure=reconfigure, rearm=rearm)
    pending = sorted(events, key=lambda e: e[0])
    reason = None
    deadline = time.monotonic() + wall_limit_s
    try:
        runner.start()
        # Past the profile's end, the report's subscription may still be taking the last
        # samples (it lags the latest one on a loaded machine): a few seconds for them.
        caught_up_by = math.inf
        while rclpy.ok() and not (scenario.done() and (
                scenario.recorded_all() or time.monotonic() > caught_up_by)):
            if scenario.done() and caught_up_by == math.inf:
                caught_up_by = time.monotonic() + 5.0
            rclpy.spin_once(scenario, timeout_sec=0.02)
            while pending and scenario.elapsed >= pending[0][0]:
                pending.pop(0)[1](scenario)
            reason = runner.poll()
            if reason is not None:
                break
            if time.monotonic() > deadline:
                reason = f'timed out after {wall_limit_s:.0f} s of wall time'
                break
    except KeyboardInterrupt:
        reason = 'interrupted'
    finally:
        runner.stop()
        scenario.destroy_node()
        rclpy.try_shutdown()
    if reason is None and len(scenario.rec.t) < 2:
        reason = 'no odometry received'
    return scenario.rec, reason


def with_realtime(graph: GraphSpec, settings: str) -> GraphSpec:
    """``graph`` with every node's ``realtime:`` set to ``settings`` (validated)."""
    try:
        RealtimeSettings.parse(settings)
    except RealtimeError as exc:
        raise GraphError(f'--realtime: {exc}') from exc
    return dataclasses.replace(graph, nodes=tuple(
        dataclasses.replace(node, realtime=settings) for node in graph.nodes))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='run_sim', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--controller', choices=('auto', 'policy', 'baseline'), default='auto',
                        help='policy (shipped ONNX), baseline (RTMG + joint PD) or auto')
    parser.add_argument('--scene', choices=SCENES, default='flat')
    parser.add_argument('--model', type=pathlib.Path, default=None,
                        help='ONNX policy file (default: the shipped policy)')
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('out/sim'))
    parser.add_argument('--video', action='store_true',
                        help='record out/sim/video.gif (needs Debian libosmesa6)')
    parser.add_argument('--timeout', type=float, default=180.0,
                        help='wall-clock limit of the whole run (s)')
    parser.add_argument('--realtime', default='', metavar='SETTINGS',
                        help='real-time settings for every node of the graph, as a graph '
                             "file's realtime: entry (e.g. priority=80,gc=freeze); needs "
                             'root or an RLIMIT_RTPRIO, else the nodes say why not')
    parser.add_argument('--no-record', action='store_true',
                        help='do not write the run\'s bag (<out>/recording/, rosbag2 MCAP)')
    parser.add_argument('--hil', action='store_true',
                        help='the robot graph through hil_sim (bringup hil): driver_node and '
                             'imu_node on emulated wires, the policy enabled as an operator '
                             'does, from a limp robot on its belly')
    return parser


def choose_controller(requested: str,
                      model: pathlib.Path | None) -> tuple[str, pathlib.Path | None]:
    """Resolve ``auto``: the shipped policy when there is one, else the baseline."""
    model = model or shipped_policy()
    if requested == 'auto':
        requested = 'policy' if model is not None else 'baseline'
    if requested == 'policy' and model is None:
        raise GraphError('no policy to run: none shipped in hexapod_policy/models and no --model')
    return requested, model


def _ground(scene: str) -> Callable[[np.ndarray], np.ndarray] | None:
    """Ground height under the torso for the fall test: the stairs' profile, else flat."""
    course = STAIRS_COURSES.get(scene)
    return course.height_at if course is not None else None


#: Figures of the report recomputed from the recording (``report['from_recording']``).
RECORDING_CHECK_KEYS = ('samples', 'vx_rmse', 'vy_rmse', 'wz_rmse', 'torso_osc', 'distance_m',
                        'fell')


def reference_figures(report: dict, reference: Recording,
                      ground: Callable[[np.ndarray], np.ndarray] | None) -> dict:
    """The reference run's figures and, per segment, how far the ROS run's speeds are."""
    figures = compute_report(reference, ground=ground)
    segments = segment_speeds(reference, DEFAULT_PROFILE)
    diffs = [abs(a - b) for ros, ref in zip(report['segments'], segments)
             if ros['measured'] and ref['measured']
             for a, b in zip(ros['measured'], ref['measured'])]
    keep = ('vx_rmse', 'vy_rmse', 'wz_rmse', 'fell', 'distance_m', 'torso_osc')
    return {**{k: figures[k] for k in keep}, 'segments': segments,
            'max_segment_speed_difference': max(diffs) if diffs else None}


def main(args: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format='[run_sim] %(message)s')
    opts = build_parser().parse_args(args)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    opts.out.mkdir(parents=True, exist_ok=True)
    try:
        controller, model = choose_controller(opts.controller, opts.model)
        if opts.hil and (controller != 'policy' or opts.video):
            raise GraphError('--hil runs the torque policy (the servos\' position loop is not '
                             'modelled), without --video')
        sim_graph = load_graph('sim_policy' if controller == 'policy' else 'sim_baseline')
        graph = load_graph('hil') if opts.hil else sim_graph
        if opts.realtime:
            graph = with_realtime(graph, opts.realtime)
    except GraphError as exc:
        LOG.error('%s', exc)
        return 2
    sim_overrides = {'scene': opts.scene}
    if opts.video:
        sim_overrides['video_path'] = str((opts.out / 'video.gif').resolve())
    node_overrides = {'sim_bridge': sim_overrides}
    if controller == 'policy':
        node_overrides['policy_node'] = {'model_path': str(model)}
    graph_overrides = dict(node_overrides)
    if controller == 'policy' and not opts.hil:
        # The operator enables the policy once the graph is up (ScenarioNode.graph_up),
        # rather than the policy taking over on its own when its inputs are fresh.
        graph_overrides['policy_node'] = {**node_overrides['policy_node'], 'autostart': False}
    if opts.hil:
        graph_overrides['hil_sim'] = graph_overrides.pop('sim_bridge')
    LOG.info('controller %s, scene %s%s', controller, opts.scene, ' (hil)' if opts.hil else '')
    wall0 = time.monotonic()
    rec, reason = run_graph_profile(graph, DEFAULT_PROFILE, node_overrides=graph_overrides,
                                    log_dir=opts.out / 'logs', wall_limit_s=opts.timeout,
                                    record=None if opts.no_record else opts.out / 'recording',
                                    enable='policy_node/enable' if controller == 'policy'
                                    else '', enable_at_start=True,
                                    reconfigure='driver_node' if opts.hil else '',
                                    rearm='driver_node/torque' if opts.hil else '',
                                    settle_s=HIL_STAND_UP_S if opts.hil else 1.0)
    wall = time.monotonic() - wall0
    if reason is not None:
        LOG.error('run failed: %s (node logs in %s)', reason, opts.out / 'logs')
        return 1
    report = {'controller': controller, 'scene': opts.scene, 'graph': graph.name,
              'model': str(model) if controller == 'policy' else None,
              **compute_report(rec, ground=_ground(opts.scene)), 'wall_time_s': round(wall, 2),
              'segments': segment_speeds(rec, DEFAULT_PROFILE)}
    reference = None
    if controller == 'policy':
        # Under --hil too the reference is the sim bridge's graph: the same physics and
        # policy step, without the wires, the driver or DDS.
        reference = run_reference(sim_graph, DEFAULT_PROFILE, node_overrides=node_overrides)
        report['no_ros_reference'] = reference_figures(report, reference,
                                                       _ground(opts.scene))
    report['profile_start_sim_s'] = rec.start_s
    title = f'{controller} on {opts.scene}: commanded vs measured'
    bag = opts.out / 'recording'
    if opts.no_record:
        plot_tracking(rec, str(opts.out / 'tracking.png'), title, reference=reference)
    else:
        # The figures again from the bag: what a user debugging the run would open.
        decoded = recording_from_bag(bag, rec.start_s, profile_duration(DEFAULT_PROFILE))
        report['from_recording'] = {
            'path': str(bag), **{k: v for k, v in compute_report(
                decoded, ground=_ground(opts.scene)).items() if k in RECORDING_CHECK_KEYS}}
        plot_recording(bag, opts.out, title, start_s=rec.start_s, reference=reference)
    (opts.out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    LOG.info('report: %s', opts.out / 'report.json')
    for key in ('controller', 'scene', 'sim_time_s', 'wall_time_s', 'vx_rmse', 'vy_rmse',
                'wz_rmse', 'fell', 'distance_m', 'torso_osc'):
        LOG.info('  %-12s %s', key, report[key])
    for seg in report['segments']:
        LOG.info('  %-8s command %s measured %s', seg['segment'], seg['command'],
                 [round(v, 3) for v in seg['measured'] or []])
    if 'no_ros_reference' in report:
        ref = report['no_ros_reference']
        LOG.info('  no-ROS reference: vx/vy/wz RMSE %.3f/%.3f/%.3f, largest segment speed '
                 'difference ROS - reference %.3f', ref['vx_rmse'], ref['vy_rmse'],
                 ref['wz_rmse'], ref['max_segment_speed_difference'])
    return 0


if __name__ == '__main__':
    sys.exit(main())
