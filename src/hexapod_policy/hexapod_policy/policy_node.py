"""``policy_node``: the 50 Hz ONNX torque policy under the safety supervisor.

A thin ROS 2 wrapper: it validates and stores the latest ``joint_states``, ``imu/data``
and ``cmd_vel``, and once per control period builds the observation (in the runner's
preallocated buffer, with :mod:`hexapod_policy.observation`), runs the policy and
publishes clipped torques on ``joint_effort_cmd``. The step itself (gait clock,
observation, inference, torque-speed envelope) is :class:`~hexapod_policy.controller.
PolicyController`, which the no-ROS checks run too. What it publishes is decided by the
:class:`~hexapod_policy.supervisor.Supervisor`: policy torques when ``active``, damping
``-Kd qd`` then zeros in ``safe``. In the initial ``standby`` nothing is published, so the
driver or sim keeps its own no-command behaviour (the sim bridge holds the home pose);
from the first active step on a command goes out every step, so a downstream watchdog
can treat silence as a dead policy node.
"""

from __future__ import annotations

import array
import math
import sys
import time
from typing import Any, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from hexapod_description.constants import (JOINT_INDEX, JOINT_NAMES, NUM_JOINTS,
                                           SERVO_NO_LOAD_SPEED)
from hexapod_description.diagnostics import (DIAGNOSTICS_TOPIC, KIND_SOFTWARE,
                                             DiagnosticsPublisher, Level, hardware_id,
                                             hardware_kind, status_namespace)
from hexapod_description.ros_spin import refreeze_gc, run_node
from hexapod_description.safety import SafetyState
from hexapod_policy.config import PARAMETERS, NodeConfig
from hexapod_policy.contract import (KEY_COMMAND_LIMIT, KEY_SERVO_MODEL, ContractError,
                                     TrainedFor)
from hexapod_policy.controller import PolicyController
from hexapod_policy.observation import quat_to_projected_gravity
from hexapod_policy.runner import InferenceStatus, ModelError, PolicyRunner
from hexapod_policy.supervisor import Input, Output, Supervisor, Transition
from hexapod_policy.trigger import StepTrigger

#: A quaternion whose norm is further than this from 1 is rejected as corrupt.
QUAT_NORM_TOLERANCE = 0.1
#: A step later than this many control periods after the previous one is a missed deadline.
MISSED_DEADLINE_PERIODS = 1.5


class _Window:
    """Count, mean and max of a quantity between two diagnostics messages."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.count, self.total, self.peak = 0, 0.0, 0.0

    def add(self, value: float) -> None:
        self.count += 1
        self.total += value
        self.peak = max(self.peak, value)

    def mean(self) -> float:
        return self.total / self.count if self.count else math.nan


def _joint_permutation(names: Sequence[str]) -> tuple[np.ndarray | None, str]:
    """Indices taking a message's joint order to ``JOINT_NAMES`` order, or (None, why)."""
    if len(names) != NUM_JOINTS:
        return None, f'{len(names)} joint names, expected {NUM_JOINTS}'
    position = {name: k for k, name in enumerate(names)}
    if len(position) != len(names):
        return None, 'duplicate joint names'
    unknown = sorted(set(names) - set(JOINT_INDEX))
    if unknown:
        return None, f'unknown joint names {unknown}'
    return np.array([position[name] for name in JOINT_NAMES], dtype=np.intp), ''


class PolicyNode(Node):
    """The policy loop; raises ConfigError, ModelError or ContractError at construction."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('policy_node', **kwargs)
        try:
            self._setup()
        except Exception:
            self.destroy_node()
            raise

    # --- set-up ----------------------------------------------------------------------
    def _setup(self) -> None:
        self.config = cfg = NodeConfig.from_values(PARAMETERS.declare(self))
        self.runner = PolicyRunner(cfg.model_path, cfg.contract(), cfg.inference_threads)
        now = self._now_s()
        self.supervisor = Supervisor(cfg.supervisor(), now)
        self.trained_for = TrainedFor.from_metadata(self.runner.info.metadata)
        cmd_limit, envelope = self._trained_for_limits(cfg)
        self.controller = PolicyController(
            self.runner, cfg.control_period, cfg.gait_period, cfg.torque_limit, envelope,
            stall_torque=(None if self.trained_for is None
                          else np.minimum(self.trained_for.stall_torque, cfg.torque_limit)),
            no_load_speed=(SERVO_NO_LOAD_SPEED if self.trained_for is None
                           else self.trained_for.no_load_speed))
        # Latest valid inputs, (1, n) rows as the batch-first observation module wants.
        self._q = np.zeros((1, NUM_JOINTS))
        self._qd = np.zeros((1, NUM_JOINTS))
        self._gyro = np.zeros((1, 3))
        self._quat = np.array([[1.0, 0.0, 0.0, 0.0]])
        self._gravity = np.zeros((1, 3))
        self._cmd = np.zeros((1, 3))
        self._zero_cmd = np.zeros((1, 3))
        self._cmd_limit = cmd_limit
        self._damping = np.zeros(NUM_JOINTS)
        self._torque_limit = np.asarray(cfg.torque_limit)
        self._trigger = StepTrigger(cfg.control_period, cfg.loop_trigger == 'joint_states')
        self._trigger_stamp = None  # header stamp of the sample being answered
        self._stale_stamps_reported = 0
        self._have_imu = False
        self._js_names: list[str] = list(JOINT_NAMES)
        self._js_perm = np.arange(NUM_JOINTS)
        self._js_arrival_perf: float | None = None
        self._last_step: float | None = None
        # Counters and diagnostics windows.
        self.steps = 0
        self.missed_deadlines = 0
        #: messages counted on this side, for the other side to compare with its count
        self.joint_states_received = 0
        self.commands_published = 0
        self.rejected = {name: 0 for name in Input}
        self.last_rejection = ''
        self.last_latency_s = math.nan
        self._period_window = _Window()
        self._inference_window = _Window()
        self._latency_window = _Window()
        self._step_window = _Window()
        # The command message is built once; each step writes effort and stamp only.
        self._effort = array.array('d', [0.0] * NUM_JOINTS)
        self._effort_view = np.frombuffer(self._effort, dtype=np.float64)
        self._cmd_msg = JointState()
        self._cmd_msg.name = list(JOINT_NAMES)
        self._published = False

        self._effort_pub = self.create_publisher(
            JointState, 'joint_effort_cmd',
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._diagnostics = DiagnosticsPublisher(self)
        self._namespace = self.get_namespace().strip('/')
        # imu/data before joint_states: the executor serves ready subscriptions in creation
        # order, and the bridge publishes imu/data just before the joint_states that
        # triggers a step, so after a stall of this process the step sees the IMU sample
        # of the same instant, not the one before the stall.
        self.create_subscription(Imu, 'imu/data', self._on_imu, qos_profile_sensor_data)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states,
                                 qos_profile_sensor_data)
        self.create_subscription(Twist, 'cmd_vel', self._on_cmd_vel,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 50)
        self.create_service(Trigger, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_timer(cfg.control_period, self._on_timer)
        self.create_timer(cfg.diagnostics_period, self._on_diagnostics_timer)
        self.get_logger().info(
            f'policy {self.runner.source} loaded; {cfg.loop_trigger}-driven at '
            f'{1.0 / cfg.control_period:.0f} Hz, autostart={cfg.autostart}, state standby')

    def _trained_for_limits(self, cfg: NodeConfig) -> tuple[np.ndarray, bool]:
        """Command clamp and envelope switch: the model's own, else the parameters."""
        log = self.get_logger()
        param_limit = np.asarray(cfg.max_cmd_vel, dtype=np.float64)
        trained = self.trained_for
        if trained is None:
            self._trained_for_source = 'parameters (the model predates hexapod.command_limit)'
            log.warning(f'{self.runner.source} has no {KEY_COMMAND_LIMIT} / {KEY_SERVO_MODEL} '
                        f'metadata (trained before policy v6): command clamp max_cmd_vel '
                        f'{param_limit.tolist()}, envelope torque_speed_limit='
                        f'{cfg.torque_speed_limit} with the default servo model')
            return param_limit, cfg.torque_speed_limit
        model_limit = np.asarray(trained.command_limit, dtype=np.float64)
        limit = np.minimum(model_limit, param_limit)
        self._trained_for_source = 'model metadata'
        if np.any(limit < model_limit):
            log.info(f'max_cmd_vel {param_limit.tolist()} is tighter than the trained '
                     f'command range {model_limit.tolist()}: clamping to {limit.tolist()}')
        envelope = trained.torque_speed_envelope and cfg.torque_speed_limit
        if trained.torque_speed_envelope and not cfg.torque_speed_limit:
            log.warning('torque_speed_limit is false: the policy was trained through the '
                        'torque-speed envelope, which this node will not apply')
        log.info(f'trained for commands up to {model_limit.tolist()}, servo stall '
                 f'{trained.stall_torque} N m, no-load {trained.no_load_speed:.3f} rad/s, '
                 f'envelope {envelope}')
        return limit, envelope

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs ----------------------------------------------------------------------
    def _reject(self, name: Input, why: str) -> None:
        self.rejected[name] += 1
        self.last_rejection = f'{name.value}: {why}'
        self.get_logger().warning(f'rejected {name.value} message: {why}',
                                  throttle_duration_sec=1.0)

    def _on_joint_states(self, msg: JointState) -> None:
        self.joint_states_received += 1
        if msg.name != self._js_names:
            perm, why = _joint_permutation(msg.name)
            if perm is None:
                self._reject(Input.JOINT_STATES, why)
                return
            self._js_names, self._js_perm = list(msg.name), perm
        if len(msg.position) != NUM_JOINTS or len(msg.velocity) != NUM_JOINTS:
            self._reject(Input.JOINT_STATES, f'{len(msg.position)} positions and '
                         f'{len(msg.velocity)} velocities for {NUM_JOINTS} names')
            return
        if len(msg.effort) not in (0, NUM_JOINTS):
            self._reject(Input.JOINT_STATES, f'{len(msg.effort)} efforts for {NUM_JOINTS} names')
            return
        position = np.asarray(msg.position, dtype=np.float64)
        velocity = np.asarray(msg.velocity, dtype=np.float64)
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            self._reject(Input.JOINT_STATES, 'non-finite position or velocity')
            return
        np.take(position, self._js_perm, out=self._q[0])
        np.take(velocity, self._js_perm, out=self._qd[0])
        now = self._now_s()
        self.supervisor.note_input(Input.JOINT_STATES, now)
        self._js_arrival_perf = time.perf_counter()
        # Trigger on a new sample, judged by its stamp: on sim time the /clock update that
        # goes with this message may not have been processed yet, so the node clock can
        # lag the sample it describes.
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self._trigger.on_sample(stamp):
            self._trigger_stamp = msg.header.stamp
            self._step(now)

    def _on_imu(self, msg: Imu) -> None:
        o, w = msg.orientation, msg.angular_velocity
        values = (o.w, o.x, o.y, o.z, w.x, w.y, w.z)
        if not all(math.isfinite(v) for v in values):
            self._reject(Input.IMU, 'non-finite orientation or angular velocity')
            return
        if msg.orientation_covariance[0] == -1.0:
            self._reject(Input.IMU, 'orientation unknown (orientation_covariance[0] = -1)')
            return
        norm = math.sqrt(o.w * o.w + o.x * o.x + o.y * o.y + o.z * o.z)
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            self._reject(Input.IMU, f'orientation quaternion norm {norm:.3f} is not 1')
            return
        quat, gyro = self._quat[0], self._gyro[0]
        quat[0], quat[1], quat[2], quat[3] = o.w / norm, o.x / norm, o.y / norm, o.z / norm
        gyro[0], gyro[1], gyro[2] = w.x, w.y, w.z
        self._have_imu = True
        self.supervisor.note_input(Input.IMU, self._now_s())

    def _on_cmd_vel(self, msg: Twist) -> None:
        lin, ang = msg.linear, msg.angular
        if not all(math.isfinite(v) for v in (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)):
            self._reject(Input.CMD_VEL, 'non-finite velocity')
            return
        cmd = self._cmd[0]
        cmd[0], cmd[1], cmd[2] = lin.x, lin.y, ang.z
        np.clip(cmd, -self._cmd_limit, self._cmd_limit, out=cmd)
        self.supervisor.note_input(Input.CMD_VEL, self._now_s())

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        """A hardware ERROR of this robot sends the policy to safe.

        What a status is comes from its hardware_id kind (``dynamixel:...``,
        ``ebimu:...``), so a renamed driver still trips the policy; the namespace in
        its name keeps another robot on the same domain out.
        """
        kinds = self.config.hardware_kinds
        for status in msg.status:
            if (Level.of(status.level) is Level.ERROR
                    and hardware_kind(status.hardware_id) in kinds
                    and status_namespace(status.name) == self._namespace):
                self._transitioned(self.supervisor.hardware_error(
                    self._now_s(), f'{status.name}: {status.message}'))

    # --- services --------------------------------------------------------------------
    def _on_enable(self, request: Trigger.Request, response: Trigger.Response):
        before = len(self.supervisor.history)
        response.success, response.message = self.supervisor.enable(
            self._now_s(), self._gravity_z())
        if len(self.supervisor.history) != before:
            self._transitioned(self.supervisor.history[-1])
            refreeze_gc(self, 'enable')  # what the wait for sensors built, before walking
        elif not response.success:
            self.get_logger().warning(response.message)
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        transition = self.supervisor.stop(self._now_s(), 'stop service called')
        self._transitioned(transition)
        response.success = True
        response.message = f'{self.supervisor.state.value}: {self.supervisor.reason}'
        return response

    # --- control loop ----------------------------------------------------------------
    def _gravity_z(self) -> float | None:
        """Projected gravity z of the latest IMU orientation (None before any IMU)."""
        if not self._have_imu:
            return None
        quat_to_projected_gravity(self._quat, out=self._gravity)
        return float(self._gravity[0, 2])

    def _transitioned(self, transition: Transition | None) -> None:
        """Log a state change and announce it on diagnostics at once."""
        if transition is None:
            return
        text = f'{transition.source.value} -> {transition.target.value}: {transition.reason}'
        if transition.target is SafetyState.SAFE:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._publish_diagnostics()

    def _on_timer(self) -> None:
        """Step on the timer; when stepping on joint_states, only once samples stopped
        (so stale or missing joint_states still reach the supervisor)."""
        now = self._now_s()
        if self._trigger.on_timer(now):
            self._step(now)

    def _policy_torque(self, now: float) -> np.ndarray | None:
        """Run the policy on the current inputs; None (and safe) when its output is unusable."""
        cmd = self._cmd if self.supervisor.command_fresh(now) else self._zero_cmd
        status = self.controller.step(self._gyro, self._quat, cmd, self._q, self._qd)
        self._inference_window.add(self.runner.last_inference_s)
        if status is InferenceStatus.OK:
            return self.controller.tau
        self._transitioned(self.supervisor.policy_fault(
            now, f'{status.value}: {self.runner.last_error}'))
        return None

    def _damping_torque(self, now: float) -> np.ndarray:
        """``-Kd qd`` clipped, or zeros when joint velocities are stale (unknown)."""
        if not self.supervisor.fresh(Input.JOINT_STATES, now):
            self._damping.fill(0.0)
        else:
            np.multiply(self._qd[0], -self.config.safe_damping_kd, out=self._damping)
            np.clip(self._damping, -self._torque_limit, self._torque_limit, out=self._damping)
        return self._damping

    def _step(self, now: float) -> None:
        """One control step: supervise, infer or damp, publish, account."""
        started = time.perf_counter()
        if self._last_step is not None and now < self._last_step:
            self.get_logger().warning(
                f'clock jumped back from {self._last_step:.3f} s to {now:.3f} s')
            self._transitioned(self.supervisor.clock_jumped_back(now))
            self._last_step = None
            self._trigger.reset()
        if self._last_step is not None:
            interval = now - self._last_step
            self._period_window.add(interval)
            if interval > MISSED_DEADLINE_PERIODS * self.config.control_period:
                self.missed_deadlines += 1
        self._transitioned(self.supervisor.update(now, self._gravity_z()))
        tau = None
        if self.supervisor.output(now) is Output.POLICY:
            tau = self._policy_torque(now)
        if self.supervisor.state is not SafetyState.ACTIVE:
            self.controller.restart()
        if tau is None:
            if self.supervisor.output(now) is Output.DAMPING:
                tau = self._damping_torque(now)
            else:
                self._damping.fill(0.0)
                tau = self._damping
        # Standby commands nothing (the driver or sim keeps its own no-command behaviour);
        # from the first active step on, every step publishes, zeros once torque is off.
        publish = self._published or self.supervisor.state is not SafetyState.STANDBY
        if publish:
            self._publish_effort(tau)
        self.controller.sent(tau)
        self._last_step = now
        self._trigger.stepped(now)
        self.steps += 1
        done = time.perf_counter()
        if publish and self._js_arrival_perf is not None:
            self.last_latency_s = done - self._js_arrival_perf
            self._latency_window.add(self.last_latency_s)
        self._step_window.add(done - started)
        if done - started > self.config.control_period:
            self.missed_deadlines += 1

    def _publish_effort(self, tau: np.ndarray) -> None:
        self._published = True
        self._effort_view[:] = tau
        self._cmd_msg.effort = self._effort
        # Stamped with the sample it answers when stepping on joint_states (the node clock
        # may lag it on sim time), else with the node clock.
        if self._trigger_stamp is not None:
            self._cmd_msg.header.stamp = self._trigger_stamp
            self._trigger_stamp = None
        else:
            self._cmd_msg.header.stamp = self.get_clock().now().to_msg()
        self._effort_pub.publish(self._cmd_msg)
        self.commands_published += 1

    # --- diagnostics -----------------------------------------------------------------
    def _on_diagnostics_timer(self) -> None:
        self._publish_diagnostics()
        for window in (self._period_window, self._inference_window, self._latency_window,
                       self._step_window):
            window.reset()

    def _publish_diagnostics(self) -> None:
        """Publish the status now (on the 1 Hz timer and at every transition)."""
        now = self._now_s()
        sup = self.supervisor
        level = Level.WARN if sup.state is SafetyState.SAFE else Level.OK
        message = f'{sup.state.value}: {sup.reason}'
        stale_stamps = self._trigger.stale_stamps
        if stale_stamps > self._stale_stamps_reported and sup.state is not SafetyState.SAFE:
            level = Level.WARN
            message += (f'; {stale_stamps - self._stale_stamps_reported} joint_states '
                        f'with a zero or repeated stamp: stepping on the watchdog '
                        f'timer, not on the samples')
        self._stale_stamps_reported = stale_stamps
        figures = {
            'state': sup.state.value,
            'output': sup.output(now).value,
            'last_transition_reason': sup.reason,
            'last_transition_time_s': f'{sup.since:.3f}',
            'loop_period_mean_s': f'{self._period_window.mean():.5f}',
            'loop_period_max_s': f'{self._period_window.peak:.5f}',
            'step_time_max_s': f'{self._step_window.peak:.6f}',
            'inference_mean_s': f'{self._inference_window.mean():.6f}',
            'inference_max_s': f'{self._inference_window.peak:.6f}',
            'input_latency_mean_s': f'{self._latency_window.mean():.6f}',
            'input_latency_max_s': f'{self._latency_window.peak:.6f}',
            'missed_deadlines': self.missed_deadlines,
            'joint_states_stale_stamps': stale_stamps,
            'steps': self.steps,
            'joint_states_received': self.joint_states_received,
            'commands_published': self.commands_published,
            'cmd_vel_fresh': sup.command_fresh(now),
            'command_limit': ' '.join(f'{v:.3f}' for v in self._cmd_limit),
            'limits_from': self._trained_for_source,
            'last_rejection': self.last_rejection,
            'model': self.runner.source,
        }
        for name in Input:
            key = name.value.replace('/', '_')  # imu/data -> imu_data
            figures[f'age_{key}_s'] = f'{sup.input_age(name, now):.4f}'
            figures[f'rejected_{key}'] = self.rejected[name]
        self._diagnostics.publish([self._diagnostics.status(
            'policy', level, message, figures, hardware_id(KIND_SOFTWARE, self.get_name()))])

    def destroy_node(self) -> None:
        """Release the motors with one zero-torque command (if ever commanded), tear down."""
        if getattr(self, '_published', False) and self.context.ok():
            try:
                self._publish_effort(np.zeros(NUM_JOINTS))
                # Reliable delivery before the process goes: wait (briefly) for the ack.
                self._effort_pub.wait_for_all_acked(Duration(seconds=0.5))
            except Exception:  # the context may be shutting down; nothing to save
                pass
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run hexapod_policy policy_node``; returns the exit code.

    A model that violates the contract or cannot be loaded is a refusal (exit 2), like a
    bad parameter. The node's own signal handling (run_node) keeps the context valid
    for the parting zero-torque command.
    """
    return run_node(PARAMETERS, PolicyNode, args, refuse=(ModelError, ContractError))


if __name__ == '__main__':
    sys.exit(main())
