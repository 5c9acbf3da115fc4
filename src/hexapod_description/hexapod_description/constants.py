"""Robot constants shared by every package: names, order, geometry, limits, default pose.

This module is the single source of truth for the numbers in docs/design.md §3 and §8. It
imports numpy only, so kinematics, observation and protocol code can use it without
rclpy. Every 18-vector in the project is leg-major in ``LEG_NAMES`` x ``JOINT_KINDS``.

Geometry conventions (checked by the round-trip and URDF/MJCF agreement tests):

* Body frame: REP-103, x forward, y left, z up, origin at the torso centre.
* Leg ``i`` is mounted at ``LEG_MOUNT_XY[i]`` (at torso-centre height) with yaw
  ``LEG_MOUNT_YAW[i]``. Its leg frame has x pointing outward along the leg's neutral
  direction, z up, and ``p_leg = R_i (p_body - t_i)`` with ``R_i = Rz(-yaw_i)``.
* ``base`` rotates about the leg-frame +z axis (positive = counter-clockwise seen from
  above). ``shoulder`` and ``elbow`` rotate about the +y axis of the link after the base
  yaw, so a positive shoulder angle lowers the femur and a positive elbow angle folds
  the tibia in under the femur. At all-zero angles the femur is horizontal and the
  tibia points straight down.
"""

from __future__ import annotations

import math

import numpy as np

#: Legs in the order used by every 18-vector (left/right, front/middle/rear).
LEG_NAMES: tuple[str, ...] = ('lf', 'lm', 'lr', 'rf', 'rm', 'rr')
#: Joints of one leg, proximal to distal.
JOINT_KINDS: tuple[str, ...] = ('base', 'shoulder', 'elbow')
#: The 18 joint names, leg-major: ``lf_base, lf_shoulder, lf_elbow, lm_base, ...``.
JOINT_NAMES: tuple[str, ...] = tuple(f'{leg}_{j}' for leg in LEG_NAMES for j in JOINT_KINDS)
NUM_LEGS = len(LEG_NAMES)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

#: Tripod groups by leg index: {lf, rm, lr} and {rf, lm, rr}.
TRIPOD_A: tuple[int, ...] = (LEG_NAMES.index('lf'), LEG_NAMES.index('rm'), LEG_NAMES.index('lr'))
TRIPOD_B: tuple[int, ...] = (LEG_NAMES.index('rf'), LEG_NAMES.index('lm'), LEG_NAMES.index('rr'))
#: Gait phase offset of each leg in cycles (tripod B half a cycle behind tripod A).
LEG_PHASE_OFFSET: np.ndarray = np.array(
    [0.0 if i in TRIPOD_A else 0.5 for i in range(NUM_LEGS)], dtype=np.float64)

# --- Link lengths, paper Table 1 (m) -------------------------------------------------
L_BASE_SHOULDER = 0.040  #: base (yaw) axis to shoulder (pitch) axis, horizontal
L_SHOULDER_ELBOW = 0.100  #: femur
L_ELBOW_FOOT = 0.145  #: tibia, elbow axis to the foot contact-sphere centre
FOOT_RADIUS = 0.010  #: radius of the foot contact sphere

#: Body envelope of Table 1 (length x width x height), read as the outline of the
#: chassis with its coxa servos (x, y) and the ground-to-top height (servos and
#: electronics on the deck) at the home pose (z).
BODY_ENVELOPE = (0.400, 0.300, 0.185)
#: Torso (chassis) box, full extents (m).
TORSO_SIZE = (0.300, 0.200, 0.060)

# --- Leg mounts on the torso (body frame) ----------------------------------------------
_D45 = math.pi / 4.0
#: Mount position (x, y) of each leg's base axis at torso-centre height (m).
LEG_MOUNT_XY: np.ndarray = np.array([
    [0.150, 0.100],    # lf
    [0.000, 0.100],    # lm
    [-0.150, 0.100],   # lr
    [0.150, -0.100],   # rf
    [0.000, -0.100],   # rm
    [-0.150, -0.100],  # rr
], dtype=np.float64)
#: Mount yaw of each leg's neutral direction (rad): front legs splayed 45 deg forward.
LEG_MOUNT_YAW: np.ndarray = np.array(
    [_D45, 2 * _D45, 3 * _D45, -_D45, -2 * _D45, -3 * _D45], dtype=np.float64)

# --- Mass budget (kg), summing to Table 1's 3.6 kg ------------------------------------
SERVO_MASS = 0.082  #: XM430-W350-R, ROBOTIS e-Manual
MASS_COXA = SERVO_MASS + 0.020  #: shoulder servo carried by the coxa bracket
MASS_FEMUR = SERVO_MASS + 0.030  #: elbow servo carried by the femur bracket
MASS_TIBIA = 0.040  #: 3D-printed tibia with rubber foot
#: Torso: frame, 6 base servos, 3S 5000 mAh LiPo, Jetson + carrier, IMU, U2D2, wiring.
MASS_TORSO = 3.6 - NUM_LEGS * (MASS_COXA + MASS_FEMUR + MASS_TIBIA)
TOTAL_MASS = 3.6

# --- Joint limits ------------------------------------------------------------------------
#: Position limits per joint kind (rad), mechanical stops of the printed brackets.
JOINT_KIND_LIMITS: dict[str, tuple[float, float]] = {
    'base': (-0.9, 0.9),
    'shoulder': (-1.5, 1.5),
    'elbow': (-1.5, 2.0),
}
JOINT_LOWER: np.ndarray = np.array(
    [JOINT_KIND_LIMITS[j][0] for _ in LEG_NAMES for j in JOINT_KINDS], dtype=np.float64)
JOINT_UPPER: np.ndarray = np.array(
    [JOINT_KIND_LIMITS[j][1] for _ in LEG_NAMES for j in JOINT_KINDS], dtype=np.float64)

#: XM430-W350 at 11.1 V (ROBOTIS e-Manual performance graph): stall torque and no-load
#: speed. 12 V figures are 4.1 N m and 46 rpm.
SERVO_STALL_TORQUE = 3.8  #: N m
SERVO_NO_LOAD_SPEED = 43.0 * 2.0 * math.pi / 60.0  #: rad/s (43 rpm)
#: Per-joint torque limit used for clipping everywhere (N m).
TORQUE_LIMIT: np.ndarray = np.full(NUM_JOINTS, SERVO_STALL_TORQUE, dtype=np.float64)
#: Per-joint speed limit (rad/s).
VELOCITY_LIMIT: np.ndarray = np.full(NUM_JOINTS, SERVO_NO_LOAD_SPEED, dtype=np.float64)

# --- Default standing pose ----------------------------------------------------------------
#: Home angles of one leg (base, shoulder, elbow): femur 11.5 deg up, tibia vertical.
HOME_LEG_ANGLES = (0.0, -0.2, 0.2)
DEFAULT_JOINT_POS: np.ndarray = np.tile(np.array(HOME_LEG_ANGLES, dtype=np.float64), NUM_LEGS)
#: Foot height below the mount plane at the home pose (m), from the leg's FK.
HOME_FOOT_DEPTH = (L_SHOULDER_ELBOW * math.sin(HOME_LEG_ANGLES[1])
                   + L_ELBOW_FOOT * math.cos(HOME_LEG_ANGLES[1] + HOME_LEG_ANGLES[2]))
#: Foot reach from the base axis at the home pose (m).
HOME_FOOT_REACH = (L_BASE_SHOULDER + L_SHOULDER_ELBOW * math.cos(HOME_LEG_ANGLES[1])
                   - L_ELBOW_FOOT * math.sin(HOME_LEG_ANGLES[1] + HOME_LEG_ANGLES[2]))
#: Torso-centre height above flat ground at the home pose (m).
HOME_TORSO_HEIGHT = HOME_FOOT_DEPTH + FOOT_RADIUS


def leg_rotation(leg: int) -> np.ndarray:
    """Return ``R_i`` (3x3) that maps body-frame vectors into leg ``leg``'s frame."""
    c, s = math.cos(LEG_MOUNT_YAW[leg]), math.sin(LEG_MOUNT_YAW[leg])
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


#: Stacked ``R_i`` (6, 3, 3) and ``t_i`` (6, 3) of ``p_leg = R_i (p_body - t_i)``.
LEG_ROTATIONS: np.ndarray = np.stack([leg_rotation(i) for i in range(NUM_LEGS)])
LEG_TRANSLATIONS: np.ndarray = np.concatenate(
    [LEG_MOUNT_XY, np.zeros((NUM_LEGS, 1))], axis=1)

#: Home foot positions in the body frame (6, 3), the RTMG's nominal footholds.
HOME_FOOT_POS_BODY: np.ndarray = LEG_TRANSLATIONS + np.einsum(
    'lji,j->li', LEG_ROTATIONS, np.array([HOME_FOOT_REACH, 0.0, -HOME_FOOT_DEPTH]))


def joint_vector(values: dict[str, float], default: float = 0.0) -> np.ndarray:
    """Build an 18-vector in ``JOINT_NAMES`` order from a name -> value mapping."""
    unknown = set(values) - set(JOINT_NAMES)
    if unknown:
        raise KeyError(f'unknown joint names: {sorted(unknown)}')
    return np.array([values.get(n, default) for n in JOINT_NAMES], dtype=np.float64)


# --- Actuator dynamics (XM430-W350-R, 353.5:1 gearbox); sources in the package README --
#: Gear reduction of the XM430-W350 (ROBOTIS e-Manual).
SERVO_GEAR_RATIO = 353.5
#: Reflected rotor + gear-train inertia at the output (kg m^2): rotor inertia of the
#: coreless motor times the squared gear ratio, ~1e-7 kg m^2 x 353.5^2 (README).
SERVO_ARMATURE = 0.010
#: Viscous friction at the output (N m s/rad). Back-EMF is not in it: in current mode
#: the servo's current loop cancels it until the voltage saturates, which
#: ``torque_speed_limit`` models instead.
SERVO_DAMPING = 0.02
#: Coulomb (dry) friction of the gearbox at the output (N m).
SERVO_FRICTIONLOSS = 0.10
