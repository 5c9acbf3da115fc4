"""MuJoCo core of the sim bridge: commands in, the readings of the driver and IMU out.

No rclpy. The node (``sim_bridge_node``) is a thin layer over :class:`SimCore`, and the
tests drive this class directly. One call of :meth:`SimCore.step_control_period`
advances one control period (``control_period / timestep`` physics steps):

* effort mode: the last torque command is held over the period, clipped to
  ``TORQUE_LIMIT``;
* position mode: a joint PD (``kp``, ``kd``) runs at the physics rate towards the last
  target (clipped to the joint limits), its torque clipped to ``TORQUE_LIMIT``;
* hold: before the first command, the PD holds the home pose (see the README);
* the servo's torque-speed envelope (``hexapod_description.actuator``) limits every
  physics step's torque when ``torque_speed_envelope`` is on, as on the real servo;
* watchdog: when no command arrives for ``command_timeout_periods`` periods the joints
  get damping torques ``-damping_kd * qd`` for ``damping_periods`` periods, then zero
  torque, like the real driver's safe state (docs/design.md §7). A new command re-arms it.

Sensor read-out is in JOINT_NAMES order and in the units of the real nodes; noise, bias,
resolution and latency come from :mod:`hexapod_sim_bridge.sensors`. An optional
off-screen video (:meth:`SimCore.start_video`) captures the run.
"""

from __future__ import annotations

import enum
import logging
import math
import pathlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from hexapod_description import model as hexmodel
from hexapod_description.actuator import torque_speed_limit
from hexapod_description.constants import (JOINT_LOWER, JOINT_UPPER, NUM_JOINTS,
                                           TORQUE_LIMIT, VELOCITY_LIMIT)
from hexapod_sim_bridge.sensors import SensorConfig, SensorModel, quat_to_matrix
from hexapod_sim_bridge.video import VideoRecorder

LOG = logging.getLogger(__name__)
#: MuJoCo warnings raised when it resets a diverged simulation to qpos0 by itself.
_DIVERGENCE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                        mujoco.mjtWarning.mjWARN_BADQACC)


class ControlState(str, enum.Enum):
    """What drives the joints during the next control period."""

    HOLD = 'hold'          # PD to the home pose, before the first command
    EFFORT = 'effort'      # held torque command
    POSITION = 'position'  # PD to the position command
    DAMPING = 'damping'    # watchdog tripped: -damping_kd * qd
    OFF = 'off'            # torque off


class ModelLoadError(RuntimeError):
    """The scene could not be loaded or lacks the names the bridge needs."""


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical parameters of one run, nominal by default (evaluation seeds vary them).

    The ranges an evaluation draws from are those of training's domain randomisation,
    so a seeded run is a robot the policy could have met in training.
    """

    foot_friction: float = 0.0  #: sliding friction of the feet; 0 keeps the model's
    motor_strength: float = 1.0  #: scale of every motor's torque (gear)
    joint_friction_scale: float = 1.0  #: scale of the joints' frictionloss
    damping_scale: float = 1.0  #: scale of the joints' damping
    armature_scale: float = 1.0  #: scale of the joints' armature
    base_mass_delta: float = 0.0  #: mass added to the torso (kg)
    start_x: float = 0.0  #: start position offset along world x (m)
    start_y: float = 0.0  #: start position offset along world y (m)
    start_yaw: float = 0.0  #: start heading (rad)

    def __post_init__(self) -> None:
        for name in ('foot_friction', 'motor_strength', 'joint_friction_scale',
                     'damping_scale', 'armature_scale', 'base_mass_delta', 'start_x',
                     'start_y', 'start_yaw'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'physics.{name} must be a finite number, got {value!r}')
        for name in ('foot_friction', 'joint_friction_scale', 'damping_scale',
                     'armature_scale'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'physics.{name} must be >= 0, got {getattr(self, name)!r}')
        if self.motor_strength <= 0.0:
            raise ValueError(f'physics.motor_strength must be > 0, got {self.motor_strength!r}')

    def apply(self, model: mujoco.MjModel, ids: hexmodel.ModelIds) -> None:
        """Write the parameters into ``model`` (once, before the first step)."""
        if self.foot_friction > 0.0:
            model.geom_friction[ids.foot_geom, 0] = self.foot_friction
        model.actuator_gear[ids.actuator, 0] *= self.motor_strength
        model.dof_frictionloss[ids.dof_adr] *= self.joint_friction_scale
        model.dof_damping[ids.dof_adr] *= self.damping_scale
        model.dof_armature[ids.dof_adr] *= self.armature_scale
        model.body_mass[ids.torso_body] += self.base_mass_delta
        if model.body_mass[ids.torso_body] <= 0.0:
            raise ValueError(f'physics.base_mass_delta {self.base_mass_delta} leaves the '
                             'torso without mass')


@dataclass(frozen=True)
class SimConfig:
    """Everything :class:`SimCore` needs; validated on construction."""

    scene: str = 'flat'  #: a name in hexapod_description.model.SCENES or a path to an MJCF file
    rough_height: float = 0.03
    terrain_seed: int = 0
    control_period: float = 0.02
    kp: float = 50.0
    kd: float = 0.5
    damping_kd: float = 0.5
    command_timeout_periods: int = 5
    damping_periods: int = 25
    hold_home_until_command: bool = True
    torque_speed_envelope: bool = True
    sensors: SensorConfig = field(default_factory=SensorConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    def __post_init__(self) -> None:
        for name in ('rough_height', 'control_period', 'kp', 'kd', 'damping_kd'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if self.control_period <= 0.0:
            raise ValueError(f'control_period must be > 0 s, got {self.control_period!r}')
        for name in ('command_timeout_periods', 'damping_periods'):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f'{name} must be an integer >= 1, got {value!r}')
        if not self.scene:
            raise ValueError('scene must be a scene name or an MJCF path, got an empty string')


@dataclass(frozen=True)
class JointReading:
    """What driver_node publishes on ``joint_states`` (JOINT_NAMES order, SI units)."""

    position: np.ndarray  #: rad
    velocity: np.ndarray  #: rad/s
    effort: np.ndarray    #: N m


@dataclass(frozen=True)
class ImuReading:
    """What imu_node publishes on ``imu/data``."""

    orientation: np.ndarray          #: wxyz, body (imu_link) in world
    angular_velocity: np.ndarray     #: rad/s, imu_link
    linear_acceleration: np.ndarray  #: m/s^2, imu_link, +g up at rest


@dataclass(frozen=True)
class GroundTruth:
    """Torso pose and twist for ``sim/odom`` (evaluation only, never a controller input)."""

    position: np.ndarray           #: m, world
    orientation: np.ndarray        #: wxyz, torso in world
    linear_velocity_world: np.ndarray
    angular_velocity_world: np.ndarray
    linear_velocity_body: np.ndarray
    angular_velocity_body: np.ndarray


def checked_push(delta_v) -> np.ndarray:
    """``delta_v`` as 3 finite floats (m/s), else :class:`ValueError` naming the push."""
    try:
        kick = np.asarray(delta_v, dtype=np.float64)
    except (TypeError, ValueError):
        kick = np.full(1, np.nan)
    if kick.shape != (3,) or not np.isfinite(kick).all():
        raise ValueError(f'push must be 3 finite numbers (m/s), got {delta_v!r}')
    return kick


def load_scene(scene: str, rough_height: float = 0.03, seed: int = 0) -> mujoco.MjModel:
    """Load a named scene through hexapod_description, or an MJCF file by path."""
    if scene in hexmodel.SCENES:
        return hexmodel.load_model(scene, rough_height=rough_height, seed=seed)
    path = pathlib.Path(scene).expanduser()
    if path.suffix.lower() != '.xml':
        raise ModelLoadError(
            f'scene {scene!r} is neither one of {hexmodel.SCENES} nor an MJCF (.xml) path')
    if not path.is_file():
        raise ModelLoadError(f'scene file {str(path)!r} does not exist')
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:  # mujoco reports XML/compile errors as ValueError
        raise ModelLoadError(f'cannot compile {str(path)!r}: {err}') from err


class SimCore:
    """One simulated hexapod: MjModel/MjData, command state, sensor model, read-out."""

    def __init__(self, config: SimConfig | None = None,
                 model: mujoco.MjModel | None = None) -> None:
        self.config = config or SimConfig()
        self.model = model if model is not None else load_scene(
            self.config.scene, self.config.rough_height, self.config.terrain_seed)
        try:
            self.ids = hexmodel.ModelIds.from_model(self.model)
            self._home_key = self.model.keyframe('home').id
        except (LookupError, ValueError) as err:
            raise ModelLoadError(f'model lacks a name the bridge needs: {err}') from err
        timestep = float(self.model.opt.timestep)
        substeps = self.config.control_period / timestep
        if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
            raise ValueError(f'control_period {self.config.control_period} s is not a whole '
                             f'multiple of the physics timestep {timestep} s')
        self.substeps = int(round(substeps))
        self._timestep = timestep
        self.config.physics.apply(self.model, self.ids)
        self.data = mujoco.MjData(self.model)
        self.sensors = SensorModel(self.config.sensors, NUM_JOINTS)
        self._home = hexmodel.home_qpos(self.model)[self.ids.qpos_adr].copy()
        self._tau = np.zeros(NUM_JOINTS)
        self._q_target = self._home.copy()
        self._qd_target = np.zeros(NUM_JOINTS)
        self.video: VideoRecorder | None = None
        self.steps = 0   #: control periods stepped since construction (sets the sim time)
        self.divergences = 0  #: times the physics diverged and the robot was reset home
        self.reset()

    # --- state --------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the home keyframe, command state as at start-up, sensors re-primed.

        Sim time keeps counting (it is not set back) so nodes that follow ``clock``
        never see time run backwards.
        """
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._home_key)
        self.data.time = self.time
        self.data.ctrl[:] = 0.0
        phys, a = self.config.physics, self.ids.root_qpos_adr
        self.data.qpos[a] += phys.start_x
        self.data.qpos[a + 1] += phys.start_y
        self.data.qpos[a + 3:a + 7] = [math.cos(phys.start_yaw / 2), 0.0, 0.0,
                                       math.sin(phys.start_yaw / 2)]
        mujoco.mj_forward(self.model, self.data)
        self._tau[:] = 0.0
        self._q_target[:] = self._home
        self._qd_target[:] = 0.0
        self.state = ControlState.HOLD if self.config.hold_home_until_command else ControlState.OFF
        self._periods_since_command = 0
        self._damping_left = 0
        self._applied = np.zeros(NUM_JOINTS)
        self.sensors.reset(self._true_joints(), self._true_imu())

    # --- commands -----------------------------------------------------------------------

    def apply_push(self, delta_v: np.ndarray) -> None:
        """Kick the torso: add ``delta_v`` (m/s, world frame, 3) to its linear velocity."""
        delta_v = checked_push(delta_v)
        v = self.ids.root_dof_adr
        self.data.qvel[v:v + 3] += delta_v

    def apply_effort(self, tau: np.ndarray) -> np.ndarray:
        """Hold ``tau`` (N m, JOINT_NAMES order) from now on; return it clipped."""
        tau = self._checked(tau, 'tau')
        self._tau[:] = np.clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT)
        self._command_arrived(ControlState.EFFORT)
        return self._tau.copy()

    def apply_position(self, q: np.ndarray, qd_ff: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Track ``q`` (rad) with velocity feed-forward ``qd_ff`` (rad/s); return both clipped.

        The target is clipped to the joint limits and the feed-forward to the speed limit.
        """
        q = self._checked(q, 'q')
        qd = np.zeros(NUM_JOINTS) if qd_ff is None else self._checked(qd_ff, 'qd_ff')
        self._q_target[:] = np.clip(q, JOINT_LOWER, JOINT_UPPER)
        self._qd_target[:] = np.clip(qd, -VELOCITY_LIMIT, VELOCITY_LIMIT)
        self._command_arrived(ControlState.POSITION)
        return self._q_target.copy(), self._qd_target.copy()

    @staticmethod
    def _checked(x: np.ndarray, label: str) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (NUM_JOINTS,):
            raise ValueError(f'{label} must have shape ({NUM_JOINTS},), got {x.shape}')
        if not np.all(np.isfinite(x)):
            raise ValueError(f'{label} holds non-finite values')
        return x

    def _command_arrived(self, state: ControlState) -> None:
        self.state = state
        self._periods_since_command = 0

    # --- stepping -----------------------------------------------------------------------

    def _joint_q(self) -> np.ndarray:
        return self.data.qpos[self.ids.qpos_adr]

    def _joint_qd(self) -> np.ndarray:
        return self.data.qvel[self.ids.dof_adr]

    def _torque(self) -> np.ndarray:
        """Torque for the next physics step under the current control state."""
        qd = self._joint_qd()
        if self.state is ControlState.EFFORT:
            tau = self._tau
        elif self.state is ControlState.OFF:
            return np.zeros(NUM_JOINTS)
        elif self.state is ControlState.DAMPING:
            tau = -self.config.damping_kd * qd
        else:  # HOLD and POSITION: PD at the physics rate
            tau = (self.config.kp * (self._q_target - self._joint_q())
                   + self.config.kd * (self._qd_target - qd))
        tau = np.clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT)
        if self.config.torque_speed_envelope:
            tau = torque_speed_limit(tau, qd, TORQUE_LIMIT, VELOCITY_LIMIT)
        return tau

    def step_control_period(self) -> None:
        """Advance one control period, then sample the sensors."""
        self._watchdog()
        ctrl = self.data.ctrl
        for _ in range(self.substeps):
            ctrl[self.ids.actuator] = self._torque()
            mujoco.mj_step(self.model, self.data)
        if self._diverged():
            return
        # mj_step leaves sensors and kinematics one physics step behind qpos; bring them up
        # to date so joint and IMU readings describe the same instant.
        mujoco.mj_forward(self.model, self.data)
        self._applied = self.data.actuator_force[self.ids.actuator].copy()
        self.steps += 1
        self._periods_since_command += 1
        if self.state is ControlState.DAMPING:
            self._damping_left -= 1
        self.sensors.sample_joints(*self._true_joints())
        imu = self._true_imu()
        self.sensors.sample_imu(imu[0:4], imu[4:7], imu[7:10])
        if self.video is not None:
            self.video.capture(self.data)

    def _diverged(self) -> bool:
        """On a numerical blow-up MuJoCo resets the data to qpos0 (a pose the robot never
        has) and flags a warning; go back to the home keyframe instead, and count it."""
        if not any(self.data.warning[w].number for w in _DIVERGENCE_WARNINGS):
            return False
        self.divergences += 1
        self.steps += 1
        LOG.error('physics diverged at sim time %.3f s (MuJoCo warnings %s); reset to home',
                  self.time, [w.name for w in _DIVERGENCE_WARNINGS
                              if self.data.warning[w].number])
        self.reset()
        return True

    def _watchdog(self) -> None:
        """Trip to damping on a command timeout, and to torque off after the damping."""
        commanded = self.state in (ControlState.EFFORT, ControlState.POSITION)
        if commanded and self._periods_since_command >= self.config.command_timeout_periods:
            self.state = ControlState.DAMPING
            self._damping_left = self.config.damping_periods
        if self.state is ControlState.DAMPING and self._damping_left <= 0:
            self.state = ControlState.OFF

    @property
    def time(self) -> float:
        """Sim time (s): whole physics steps, so stamps do not drift; monotonic across resets."""
        return self.steps * self.substeps * self._timestep

    @property
    def periods_since_command(self) -> int:
        """Control periods stepped since the last accepted command."""
        return self._periods_since_command

    # --- read-out -----------------------------------------------------------------------

    def _true_joints(self) -> np.ndarray:
        return np.stack([self._joint_q(), self._joint_qd(), self._applied])

    def _true_imu(self) -> np.ndarray:
        s = self.data.sensordata
        i = self.ids
        return np.concatenate([s[i.imu_quat_adr:i.imu_quat_adr + 4],
                               s[i.imu_gyro_adr:i.imu_gyro_adr + 3],
                               s[i.imu_accel_adr:i.imu_accel_adr + 3]])

    def joint_reading(self) -> JointReading:
        """The encoder readings the driver would publish now (noise, latency applied)."""
        q, qd, tau = self.sensors.joint_output()
        return JointReading(position=q, velocity=qd, effort=tau)

    def imu_reading(self) -> ImuReading:
        """The IMU readings imu_node would publish now (noise, latency applied)."""
        quat, gyro, accel = self.sensors.imu_output()
        return ImuReading(orientation=quat, angular_velocity=gyro, linear_acceleration=accel)

    def ground_truth(self) -> GroundTruth:
        """Exact torso pose and velocities (world and body frames)."""
        a, v = self.ids.root_qpos_adr, self.ids.root_dof_adr
        quat = self.data.qpos[a + 3:a + 7].copy()
        rot = quat_to_matrix(quat)
        lin_world = self.data.qvel[v:v + 3].copy()
        ang_body = self.data.qvel[v + 3:v + 6].copy()
        return GroundTruth(position=self.data.qpos[a:a + 3].copy(), orientation=quat,
                           linear_velocity_world=lin_world,
                           angular_velocity_world=rot @ ang_body,
                           linear_velocity_body=rot.T @ lin_world,
                           angular_velocity_body=ang_body)

    # --- video --------------------------------------------------------------------------

    def start_video(self, path: str | pathlib.Path, **options) -> VideoRecorder:
        """Record every control period from now on (options: width, height, fps).

        Raises VideoUnavailableError (with advice) where off-screen rendering is missing.
        """
        self.stop_video()
        self.video = VideoRecorder(self.model, path, control_period=self.config.control_period,
                                   **options)
        return self.video

    def stop_video(self) -> pathlib.Path | None:
        """Finish the video file, if one is being recorded; return its path."""
        video, self.video = self.video, None
        return video.close() if video is not None else None

    @property
    def applied_torque(self) -> np.ndarray:
        """Joint torques of the last physics step (N m, JOINT_NAMES order)."""
        return self._applied.copy()
