"""Reward terms of docs/design.md §6 (paper Tables 5 and 6) as small named functions.

Each term maps a :class:`RewardState` of N robots to an ``(N,)`` array, positive by
construction; its weight and sign live in :class:`training.config.RewardConfig`, and the
environment logs every weighted term as ``reward/<name>`` (as MuJoCo Playground does).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from training.config import RewardConfig


@dataclasses.dataclass
class RewardState:
    """What the reward terms read, for N robots (body frame unless noted)."""

    lin_vel: np.ndarray  #: (N, 3) torso linear velocity, body frame (m/s)
    ang_vel: np.ndarray  #: (N, 3) torso angular velocity, body frame (rad/s)
    gravity: np.ndarray  #: (N, 3) projected gravity, body frame (unit)
    height: np.ndarray  #: (N,) torso height above the ground under it (m)
    command: np.ndarray  #: (N, 3) vx, vy, wz
    foot_pos: np.ndarray  #: (N, 6, 3) foot positions, body frame (m)
    foot_vel_world: np.ndarray  #: (N, 6, 3) foot velocities, world frame (m/s)
    foot_contact: np.ndarray  #: (N, 6) bool, the foot touches the ground
    foot_clearance: np.ndarray  #: (N, 6) lowest point of each foot above the ground under it (m)
    leg_collision: np.ndarray  #: (N,) bool, a non-foot link touches the ground
    action: np.ndarray  #: (N, 18) policy action a_t
    last_action: np.ndarray  #: (N, 18) a_{t-1}
    last_last_action: np.ndarray  #: (N, 18) a_{t-2}
    torque: np.ndarray  #: (N, 18) applied joint torque (N m)
    qvel: np.ndarray  #: (N, 18) joint velocities (rad/s)
    qacc: np.ndarray  #: (N, 18) joint accelerations over the control period (rad/s^2)
    ref_foot_pos: np.ndarray  #: (N, 6, 3) RTMG foot references, body frame
    ref_height: np.ndarray  #: (N,) RTMG torso height reference
    ref_gravity: np.ndarray  #: (N, 3) RTMG orientation reference as projected gravity
    ground_rise: np.ndarray  #: (N,) ground ahead (along the torso's travel) minus under it (m)
    #: (N,) ground ahead along the commanded direction minus under the torso (m)
    command_rise: np.ndarray
    #: (N,) w_z - w_cmd low-pass filtered over ``RewardConfig.yaw_drift_tau`` (rad/s): the
    #: yaw rate averaged over gait cycles, which a heading drifts by
    yaw_error_filtered: np.ndarray


def _roll_pitch(gravity: np.ndarray) -> np.ndarray:
    """(N, 2) roll and pitch (rad) of the body from its projected gravity."""
    roll = np.arctan2(-gravity[:, 1], -gravity[:, 2])
    pitch = np.arctan2(gravity[:, 0], np.hypot(gravity[:, 1], gravity[:, 2]))
    return np.stack([roll, pitch], axis=1)


def lin_vel_tracking(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-|v_xy - v_cmd|^2 / sigma)."""
    err = np.sum(np.square(s.lin_vel[:, :2] - s.command[:, :2]), axis=1)
    return np.exp(-err / c.lin_vel_sigma)


def ang_vel_tracking(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-(w_z - w_cmd)^2 / sigma)."""
    return np.exp(-np.square(s.ang_vel[:, 2] - s.command[:, 2]) / c.ang_vel_sigma)


def lin_vel_tracking_fine(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-|v_xy - v_cmd|^2 / sigma_fine): the narrow kernel that tells 0.06 from 0.1 m/s."""
    err = np.sum(np.square(s.lin_vel[:, :2] - s.command[:, :2]), axis=1)
    return np.exp(-err / c.lin_vel_fine_sigma)


def ang_vel_tracking_fine(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-(w_z - w_cmd)^2 / sigma_fine): straight lines, a yaw drift of 0.05 rad/s costs."""
    return np.exp(-np.square(s.ang_vel[:, 2] - s.command[:, 2]) / c.ang_vel_fine_sigma)


def yaw_drift(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-e_f^2 / sigma), e_f the gait-averaged yaw-rate error: the instantaneous
    kernels barely tell a 0.02 rad/s drift (what a randomised robot's straight walk turns
    by) from the tripod's own yaw swing, which is ten times larger."""
    return np.exp(-np.square(s.yaw_error_filtered) / c.yaw_drift_sigma)


def orientation_imitation(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-|theta - theta_imit|^2 / sigma), theta = (roll, pitch)."""
    err = np.sum(np.square(_roll_pitch(s.gravity) - _roll_pitch(s.ref_gravity)), axis=1)
    return np.exp(-err / c.orientation_sigma)


def height_imitation(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-(z - z_imit)^2 / sigma)."""
    return np.exp(-np.square(s.height - s.ref_height) / c.height_sigma)


def position_imitation(s: RewardState, c: RewardConfig) -> np.ndarray:
    """exp(-sum_feet |p - p_imit|^2 / sigma), feet in the body frame."""
    err = np.sum(np.square(s.foot_pos - s.ref_foot_pos), axis=(1, 2))
    return np.exp(-err / c.position_sigma)


def base_orientation(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|g_xy|^2: tilt of the torso."""
    return np.sum(np.square(s.gravity[:, :2]), axis=1)


def collision(s: RewardState, c: RewardConfig) -> np.ndarray:
    """1 when a coxa, femur or tibia touches the ground."""
    return s.leg_collision.astype(np.float64)


def action_smoothing(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|a_t - a_{t-1}|^2."""
    return np.sum(np.square(s.action - s.last_action), axis=1)


def action_smoothing_2nd(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|a_t - 2 a_{t-1} + a_{t-2}|^2."""
    return np.sum(np.square(s.action - 2.0 * s.last_action + s.last_last_action), axis=1)


def vertical_velocity(s: RewardState, c: RewardConfig) -> np.ndarray:
    """v_z^2 of the torso."""
    return np.square(s.lin_vel[:, 2])


def base_angular_velocity(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|w_xy|^2: roll and pitch rates."""
    return np.sum(np.square(s.ang_vel[:, :2]), axis=1)


def climb_angular_velocity(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|w_xy|^2 while the ground ahead rises more than ``climb_rise``: the ascent's calm,
    without the pitch a descent needs (a rate penalty everywhere cost the descent)."""
    return np.sum(np.square(s.ang_vel[:, :2]), axis=1) * (s.ground_rise > c.climb_rise)


def climb_lin_vel_tracking(s: RewardState, c: RewardConfig) -> np.ndarray:
    """The fine linear-velocity kernel while the ground ahead along the command rises more
    than ``climb_rise``: keeping the speed up a riser pays on its own, where the blind
    policy slows to 80 % of the command (a stalled robot scores 0, so it pays to move)."""
    return lin_vel_tracking_fine(s, c) * (s.command_rise > c.climb_rise)


def torque(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|tau|^2."""
    return np.sum(np.square(s.torque), axis=1)


def joint_motion(s: RewardState, c: RewardConfig) -> np.ndarray:
    """|qdd|^2 + |qd|^2."""
    return np.sum(np.square(s.qacc), axis=1) + np.sum(np.square(s.qvel), axis=1)


def foot_slip(s: RewardState, c: RewardConfig) -> np.ndarray:
    """sum over feet in contact of |v_foot_xy| (world frame)."""
    speed = np.linalg.norm(s.foot_vel_world[:, :, :2], axis=2)
    return np.sum(speed * s.foot_contact, axis=1)


def foot_clearance(s: RewardState, c: RewardConfig) -> np.ndarray:
    """sum over feet of |v_foot_xy| x max(0, target - clearance): a foot that travels
    lower than ``clearance_target`` above the ground meets a riser with its toe."""
    speed = np.linalg.norm(s.foot_vel_world[:, :, :2], axis=2)
    deficit = np.maximum(c.clearance_target - s.foot_clearance, 0.0)
    return np.sum(speed * deficit, axis=1)


def foot_landing(s: RewardState, c: RewardConfig) -> np.ndarray:
    """sum over feet lower than ``landing_height`` of min(v_foot_z, 0)^2 (world frame): a
    foot that comes down fast jolts the torso when it lands, on a stair tread above all."""
    sinking = np.minimum(s.foot_vel_world[:, :, 2], 0.0)
    near = s.foot_clearance < c.landing_height
    return np.sum(np.square(sinking) * near, axis=1)


#: Every term by name: the keys of the weight tables in training.config.
TERMS: dict[str, Callable[[RewardState, RewardConfig], np.ndarray]] = {
    f.__name__: f for f in (
        lin_vel_tracking, ang_vel_tracking, lin_vel_tracking_fine, ang_vel_tracking_fine,
        yaw_drift, orientation_imitation, height_imitation,
        position_imitation, base_orientation, collision, action_smoothing,
        action_smoothing_2nd, vertical_velocity, base_angular_velocity,
        climb_angular_velocity, climb_lin_vel_tracking, torque,
        joint_motion, foot_slip, foot_clearance, foot_landing)}


def check_weights(config: RewardConfig) -> None:
    """Raise ``KeyError`` for a weight whose name is not a term."""
    unknown = set(config.weights) - set(TERMS)
    if unknown:
        raise KeyError(f'unknown reward terms {sorted(unknown)}; known: {sorted(TERMS)}')


def compute_rewards(state: RewardState, config: RewardConfig,
                    dt: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward (N,) and each weighted term, scaled by ``dt`` when configured."""
    scale = dt if config.scale_by_dt else 1.0
    total = np.zeros(state.command.shape[0])
    terms = {}
    for name, weight in config.weights.items():
        if weight == 0.0:
            continue
        value = weight * scale * TERMS[name](state, config)
        terms[name] = value
        total += value
    return total, terms
