"""Left-right mirror of the hexapod: observations, actions and privileged state.

The robot is symmetric about its sagittal (x-z) plane. Mirroring maps leg ``lf`` to
``rf``, ``lm`` to ``rm`` and ``lr`` to ``rr`` (and back). In each leg's own frame (x out
along the leg, z up) the mirror flips the leg-frame y axis, so the base joint (a yaw
about z) changes sign while the shoulder and elbow (rotations about the link's y axis)
keep theirs: a reflection conjugates ``Ry(theta)`` into itself. Body vectors flip y,
pseudo-vectors (angular velocity) flip x and z, the command becomes
``(vx, -vy, -wz)``. The tripod gait puts ``lf`` and ``rf`` half a cycle apart, so the
mirrored robot's gait clock is half a cycle on: ``(sin, cos) -> (-sin, -cos)``.

``tests/test_training_symmetry.py`` checks every sign against MuJoCo (a mirrored qpos
gives mirrored feet) and against the RTMG (a mirrored command gives mirrored references).
The rsl-rl hook :func:`mirror_augmentation` feeds rsl-rl's symmetry extension (mirror
loss and/or data augmentation, Mittal et al., ICRA 2024).
"""

from __future__ import annotations

import numpy as np

from hexapod_description.constants import JOINT_KINDS, LEG_NAMES, NUM_JOINTS
from hexapod_policy.observation import OBS_DIM, OBS_SLICES

#: ``MIRROR_LEG[i]`` is the leg that leg ``i`` becomes in the mirror.
MIRROR_LEG: np.ndarray = np.array(
    [LEG_NAMES.index(('r' if n[0] == 'l' else 'l') + n[1:]) for n in LEG_NAMES])
#: Joint permutation and sign of an 18-vector under the mirror.
JOINT_PERM: np.ndarray = np.array(
    [MIRROR_LEG[i // len(JOINT_KINDS)] * len(JOINT_KINDS) + i % len(JOINT_KINDS)
     for i in range(NUM_JOINTS)])
JOINT_SIGN: np.ndarray = np.array(
    [-1.0 if JOINT_KINDS[i % len(JOINT_KINDS)] == 'base' else 1.0 for i in range(NUM_JOINTS)])

#: Sign of each component of the named observation slices that are not joint vectors.
_VECTOR_SIGNS = {
    'ang_vel': (-1.0, 1.0, -1.0),   # pseudo-vector: roll and yaw rates flip
    'gravity': (1.0, -1.0, 1.0),    # vector: y flips
    'command': (1.0, -1.0, -1.0),   # vx, -vy, -wz
    'clock': (-1.0, -1.0),          # half a gait cycle on
}
_JOINT_SLICES = ('joint_pos', 'joint_vel', 'prev_torque')


def _obs_map() -> tuple[np.ndarray, np.ndarray]:
    """(perm, sign) with ``mirror(obs)[..., k] = sign[k] * obs[..., perm[k]]``."""
    perm = np.arange(OBS_DIM)
    sign = np.ones(OBS_DIM)
    for name, sl in OBS_SLICES.items():
        if name in _JOINT_SLICES:
            perm[sl] = sl.start + JOINT_PERM
            sign[sl] = JOINT_SIGN
        else:
            sign[sl] = _VECTOR_SIGNS[name]
    return perm, sign


OBS_PERM, OBS_SIGN = _obs_map()

#: Privileged critic state, in this order (``HexapodBatchEnv.privileged``).
PRIVILEGED_LAYOUT: tuple[tuple[str, int], ...] = (
    ('lin_vel', 3), ('height', 1), ('foot_contact', 6), ('foot_clearance', 6),
    ('contact_friction', 1), ('mass_delta', 1))
PRIVILEGED_DIM = sum(n for _, n in PRIVILEGED_LAYOUT)


def _privileged_map() -> tuple[np.ndarray, np.ndarray]:
    perm = np.arange(PRIVILEGED_DIM)
    sign = np.ones(PRIVILEGED_DIM)
    start = 0
    for name, width in PRIVILEGED_LAYOUT:
        if name == 'lin_vel':
            sign[start + 1] = -1.0
        elif width == len(LEG_NAMES):
            perm[start:start + width] = start + MIRROR_LEG
        start += width
    return perm, sign


PRIVILEGED_PERM, PRIVILEGED_SIGN = _privileged_map()


def mirror_obs(obs):
    """Mirror policy observations (..., 65): numpy arrays or torch tensors."""
    return obs[..., OBS_PERM] * _like(OBS_SIGN, obs)


def mirror_actions(actions):
    """Mirror joint torques or actions (..., 18)."""
    return actions[..., JOINT_PERM] * _like(JOINT_SIGN, actions)


def mirror_privileged(state):
    """Mirror privileged critic states (..., PRIVILEGED_DIM)."""
    return state[..., PRIVILEGED_PERM] * _like(PRIVILEGED_SIGN, state)


def _like(sign: np.ndarray, ref):
    """``sign`` as the array type of ``ref`` (numpy, or a torch tensor on its device)."""
    if isinstance(ref, np.ndarray):
        return sign.astype(ref.dtype)
    import torch
    return torch.as_tensor(sign, dtype=ref.dtype, device=ref.device)


_GROUP_MIRRORS = {'policy': mirror_obs, 'privileged': mirror_privileged}


def mirror_augmentation(env=None, obs=None, actions=None):
    """rsl-rl symmetry hook: each batch followed by its mirror image (2x the rows).

    ``obs`` is a TensorDict of observation groups (``policy``, optionally
    ``privileged``); ``actions`` a tensor (B, 18). Either may be None.
    """
    import torch

    obs_out = None
    if obs is not None:
        obs_out = obs.repeat(2)
        half = obs.batch_size[0]
        for key in obs.keys():
            obs_out[key][half:] = _GROUP_MIRRORS[key](obs[key])
    act_out = None
    if actions is not None:
        act_out = torch.cat([actions, mirror_actions(actions)], dim=0)
    return obs_out, act_out
