"""The 65-dim policy observation (docs/design.md §4): layout, scales, clip and training noise.

This is the one module that both training and ``policy_node`` build observations with,
so the two cannot drift apart. It imports numpy and the robot constants only (no rclpy,
no torch). Every function is batch-first: inputs are ``(N, ...)`` arrays and an optional
preallocated ``out`` of shape ``(N, OBS_DIM)`` lets the 50 Hz loop build an observation
without allocating a new vector per step.

Layout (slices are named below; no other module indexes the observation by number):

======  ==================================================================  ====
slice   content                                                             dims
======  ==================================================================  ====
0:3     base angular velocity, body frame (IMU gyro), rad/s                 3
3:6     projected gravity: world (0, 0, -1) rotated into the body frame     3
6:9     command (vx, vy, wz), m/s and rad/s                                 3
9:27    joint positions minus ``DEFAULT_JOINT_POS``, rad                    18
27:45   joint velocities, rad/s                                             18
45:63   the previous control step's torque command after clipping, N m      18
63:65   gait clock ``sin 2 pi phi, cos 2 pi phi``                           2
======  ==================================================================  ====

Quaternions are ``(w, x, y, z)`` (scalar first, as MuJoCo's ``qpos`` and
``geometry_msgs/Quaternion`` read in that order) and give the orientation of the body in
the world frame.

Each slice is multiplied by its scale, then the whole vector is clipped to
``[-clip, clip]``. Training noise is uniform, ``U(-1, 1) * noise * scale * level``, added
to the scaled vector (so noise magnitudes are stated in physical units), then re-clipped.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Mapping

import numpy as np

from hexapod_description.constants import DEFAULT_JOINT_POS, NUM_JOINTS, SERVO_STALL_TORQUE
from hexapod_rtmg.gait import gait_clock_features

#: Bump whenever the meaning or order of any slice changes; the ONNX carries it.
OBS_LAYOUT_VERSION = 'hexapod-obs-v1'

SLICE_ANG_VEL = slice(0, 3)
SLICE_GRAVITY = slice(3, 6)
SLICE_COMMAND = slice(6, 9)
SLICE_JOINT_POS = slice(9, 9 + NUM_JOINTS)
SLICE_JOINT_VEL = slice(SLICE_JOINT_POS.stop, SLICE_JOINT_POS.stop + NUM_JOINTS)
SLICE_PREV_TORQUE = slice(SLICE_JOINT_VEL.stop, SLICE_JOINT_VEL.stop + NUM_JOINTS)
SLICE_CLOCK = slice(SLICE_PREV_TORQUE.stop, SLICE_PREV_TORQUE.stop + 2)

#: Named slices in layout order.
OBS_SLICES: Mapping[str, slice] = {
    'ang_vel': SLICE_ANG_VEL,
    'gravity': SLICE_GRAVITY,
    'command': SLICE_COMMAND,
    'joint_pos': SLICE_JOINT_POS,
    'joint_vel': SLICE_JOINT_VEL,
    'prev_torque': SLICE_PREV_TORQUE,
    'clock': SLICE_CLOCK,
}
OBS_DIM = SLICE_CLOCK.stop
ACTION_DIM = NUM_JOINTS


@dataclasses.dataclass(frozen=True)
class ObservationSpec:
    """Scales, clip and training-noise magnitudes of the observation, one place for all.

    Scales bring each slice to order one so no input dominates the first layer; the
    values follow legged_gym / MuJoCo Playground practice for angular velocity (0.25),
    joint velocity (0.05) and commands (2.0 linear, 0.25 angular). Noise magnitudes are
    in physical units (before scaling) and are what training adds; deployment adds none.
    """

    #: Gyro scale, 1/(rad/s). 4 rad/s (a hard stumble) maps to 1.
    ang_vel_scale: float = 0.25
    #: Projected-gravity scale (unit vector already).
    gravity_scale: float = 1.0
    #: Command scales for (vx, vy, wz): 1/(m/s), 1/(m/s), 1/(rad/s).
    command_scale: tuple[float, float, float] = (2.0, 2.0, 0.25)
    #: Joint position offset scale, 1/rad.
    joint_pos_scale: float = 1.0
    #: Joint velocity scale, 1/(rad/s); the no-load speed 4.5 rad/s maps to about 0.23.
    joint_vel_scale: float = 0.05
    #: Previous torque scale, 1/(N m): the stall torque maps to 1.
    prev_torque_scale: float = 1.0 / SERVO_STALL_TORQUE
    #: Gait clock scale (sin/cos already in [-1, 1]).
    clock_scale: float = 1.0
    #: The scaled vector is clipped to [-clip, clip] (a guard against sensor spikes).
    clip: float = 100.0
    #: Uniform gyro noise, rad/s.
    ang_vel_noise: float = 0.2
    #: Uniform projected-gravity noise (unitless).
    gravity_noise: float = 0.05
    #: Command noise (commands are exact).
    command_noise: float = 0.0
    #: Uniform joint position noise, rad (about 6.5 ticks of 4096 per turn, plus backlash).
    joint_pos_noise: float = 0.01
    #: Uniform joint velocity noise, rad/s (velocity from the servo is coarse and lagged).
    joint_vel_noise: float = 1.5
    #: Previous-torque noise (the node knows its own command exactly).
    prev_torque_noise: float = 0.0
    #: Gait clock noise (the clock is exact).
    clock_noise: float = 0.0

    def __post_init__(self) -> None:
        values = dataclasses.astuple(self)
        if not all(np.all(np.isfinite(v)) for v in values):
            raise ValueError(f'observation spec values must be finite: {self}')
        if self.clip <= 0.0:
            raise ValueError(f'observation clip must be > 0, got {self.clip}')
        negative = [f.name for f in dataclasses.fields(self)
                    if f.name.endswith('_noise') and getattr(self, f.name) < 0.0]
        if negative:
            raise ValueError(f'noise magnitudes must be >= 0: {negative}')

    def _per_dim(self, suffix: str) -> np.ndarray:
        """Expand the per-slice ``<slice>_<suffix>`` fields into a (OBS_DIM,) vector."""
        vec = np.empty(OBS_DIM, dtype=np.float64)
        for name, sl in OBS_SLICES.items():
            vec[sl] = getattr(self, f'{name}_{suffix}')
        vec.setflags(write=False)
        return vec

    @functools.cached_property
    def scale_vector(self) -> np.ndarray:
        """Per-dimension scale (OBS_DIM,), read-only."""
        return self._per_dim('scale')

    @functools.cached_property
    def noise_vector(self) -> np.ndarray:
        """Per-dimension noise half-width in scaled units (OBS_DIM,), read-only."""
        vec = self._per_dim('noise') * self.scale_vector
        vec.setflags(write=False)
        return vec


#: The spec training and deployment use unless told otherwise.
DEFAULT_SPEC = ObservationSpec()


def _check(name: str, arr: np.ndarray, num: int, width: int | None) -> np.ndarray:
    """Return ``arr`` as an array, raising ``ValueError`` naming ``name`` on a bad shape."""
    arr = np.asarray(arr)
    expected = (num,) if width is None else (num, width)
    if arr.shape != expected:
        raise ValueError(f'{name} must have shape {expected}, got {arr.shape}')
    return arr


def _clip_in_place(arr: np.ndarray, bound: float) -> None:
    """``arr = clip(arr, -bound, bound)``; minimum/maximum beat np.clip on small arrays."""
    np.minimum(arr, bound, out=arr)
    np.maximum(arr, -bound, out=arr)


def quat_rotate_inverse(quat: np.ndarray, vec: np.ndarray,
                        out: np.ndarray | None = None) -> np.ndarray:
    """Rotate world vectors ``vec`` (N, 3) into the body frame of ``quat`` (N, 4) w,x,y,z.

    Computes ``R(q)^T v``. The quaternion need not be unit: the result is divided by
    ``|q|^2``, which is the rotation of the normalised quaternion.
    """
    quat = np.asarray(quat, dtype=np.float64)
    vec = np.asarray(vec, dtype=np.float64)
    if out is None:
        out = np.empty(np.broadcast_shapes(quat.shape[:-1], vec.shape[:-1]) + (3,))
    w = quat[..., 0:1]
    u = quat[..., 1:4]
    norm2 = np.sum(quat * quat, axis=-1, keepdims=True)
    # v' = v (2w^2 - |q|^2) - 2 w (u x v) + 2 u (u . v), all over |q|^2 (inverse rotation).
    res = (vec * (2.0 * w * w - norm2) - 2.0 * w * np.cross(u, vec)
           + 2.0 * u * np.sum(u * vec, axis=-1, keepdims=True)) / norm2
    out[...] = res
    return out


def _gravity_form() -> np.ndarray:
    """(16, 3) matrix F with ``R(q)^T (0, 0, -1) = vec(q q^T) @ F / |q|^2`` (w, x, y, z)."""
    form: np.ndarray = np.zeros((4, 4, 3))
    w, x, y, z = range(4)
    form[w, y, 0] = form[y, w, 0] = 1.0  # 2 (w y - x z)
    form[x, z, 0] = form[z, x, 0] = -1.0
    form[y, z, 1] = form[z, y, 1] = -1.0  # -2 (y z + w x)
    form[w, x, 1] = form[x, w, 1] = -1.0
    form[[w, x, y, z], [w, x, y, z], 2] = (-1.0, 1.0, 1.0, -1.0)  # -w^2 + x^2 + y^2 - z^2
    form = form.reshape(16, 3)
    form.setflags(write=False)
    return form


_GRAVITY_FORM = _gravity_form()


def quat_to_projected_gravity(quat: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Projected gravity (N, 3): world ``(0, 0, -1)`` in the body frame of ``quat`` (w,x,y,z).

    Upright gives ``(0, 0, -1)``; a z component rising towards ``+1`` means the robot is
    tipping over (the supervisor's fall test). ``R(q)^T (0, 0, -1)`` is a quadratic form
    in ``q``, evaluated as one outer product and one matrix product (few numpy calls,
    which is what costs at N = 1); dividing by ``|q|^2`` makes a non-unit ``q`` harmless.
    """
    quat = np.asarray(quat, dtype=np.float64)
    lead = quat.shape[:-1]
    if out is None:
        out = np.empty(lead + (3,))
    outer = (quat[..., :, None] * quat[..., None, :]).reshape(lead + (16,))
    norm2 = outer[..., ::5].sum(axis=-1, keepdims=True)  # the diagonal: w^2 + ... + z^2
    np.divide(outer @ _GRAVITY_FORM, norm2, out=out, casting='same_kind')
    return out


def build_observation(ang_vel: np.ndarray, quat: np.ndarray, command: np.ndarray,
                      joint_pos: np.ndarray, joint_vel: np.ndarray, prev_torque: np.ndarray,
                      phase: np.ndarray, *, spec: ObservationSpec = DEFAULT_SPEC,
                      out: np.ndarray | None = None) -> np.ndarray:
    """Build scaled, clipped observations (N, OBS_DIM) from raw physical quantities.

    Args:
        ang_vel: (N, 3) body-frame angular velocity, rad/s.
        quat: (N, 4) body orientation in the world, (w, x, y, z).
        command: (N, 3) commanded (vx, vy, wz).
        joint_pos: (N, 18) joint positions in ``JOINT_NAMES`` order, rad.
        joint_vel: (N, 18) joint velocities, rad/s.
        prev_torque: (N, 18) previous clipped torque command, N m.
        phase: (N,) gait phase in cycles (``GaitClock.phase``).
        spec: scales and clip.
        out: optional preallocated (N, OBS_DIM) array (float32 or float64) to fill.

    Returns:
        ``out`` (or a new float32 array) holding the observation.
    """
    phase = np.asarray(phase)
    if phase.ndim != 1:
        raise ValueError(f'phase must have shape (N,), got {phase.shape}')
    num = phase.shape[0]
    if out is None:
        out = np.empty((num, OBS_DIM), dtype=np.float32)
    elif out.shape != (num, OBS_DIM):
        raise ValueError(f'out must have shape {(num, OBS_DIM)}, got {out.shape}')
    out[:, SLICE_ANG_VEL] = _check('ang_vel', ang_vel, num, 3)
    quat_to_projected_gravity(_check('quat', quat, num, 4), out=out[:, SLICE_GRAVITY])
    out[:, SLICE_COMMAND] = _check('command', command, num, 3)
    np.subtract(_check('joint_pos', joint_pos, num, NUM_JOINTS), DEFAULT_JOINT_POS,
                out=out[:, SLICE_JOINT_POS], casting='same_kind')
    out[:, SLICE_JOINT_VEL] = _check('joint_vel', joint_vel, num, NUM_JOINTS)
    out[:, SLICE_PREV_TORQUE] = _check('prev_torque', prev_torque, num, NUM_JOINTS)
    gait_clock_features(phase, out=out[:, SLICE_CLOCK])
    np.multiply(out, spec.scale_vector, out=out, casting='same_kind')
    _clip_in_place(out, spec.clip)
    return out


def add_noise(obs: np.ndarray, rng: np.random.Generator, *, level: float = 1.0,
              spec: ObservationSpec = DEFAULT_SPEC, out: np.ndarray | None = None) -> np.ndarray:
    """Add training noise to scaled observations (N, OBS_DIM), then clip again.

    The noise is ``U(-1, 1) * spec.noise_vector * level`` drawn from ``rng``, so a seeded
    Generator reproduces it exactly. ``out`` may be ``obs`` itself.
    """
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] != OBS_DIM:
        raise ValueError(f'obs must have shape (N, {OBS_DIM}), got {obs.shape}')
    if not np.isfinite(level) or level < 0.0:
        raise ValueError(f'noise level must be a finite number >= 0, got {level}')
    if out is None:
        out = np.empty_like(obs)
    noise = rng.uniform(-1.0, 1.0, size=obs.shape)
    noise *= spec.noise_vector * level
    np.add(obs, noise, out=out, casting='same_kind')
    _clip_in_place(out, spec.clip)
    return out


def split_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Views of ``obs`` (..., OBS_DIM) by slice name, for logging and tests."""
    obs = np.asarray(obs)
    if obs.shape[-1] != OBS_DIM:
        raise ValueError(f'observation must end in {OBS_DIM} dims, got {obs.shape}')
    return {name: obs[..., sl] for name, sl in OBS_SLICES.items()}
