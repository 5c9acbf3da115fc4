"""Load the hexapod's MuJoCo model and resolve its named parts (shared model API).

Every package that simulates the robot codes against this module: ``load_model`` gives
a compiled scene, ``ModelIds`` the addresses of the docs/design.md §3 names in the order of
``constants.JOINT_NAMES`` / ``constants.LEG_NAMES``, looked up by name so the MJCF may
change without silently breaking callers. Imports mujoco and numpy, no rclpy.
"""

from __future__ import annotations

import importlib.resources
import math
import numbers
import pathlib
from dataclasses import dataclass

import mujoco
import numpy as np

from . import constants as c
from .actuator import torque_speed_limit

__all__ = [
    'SCENES', 'HFIELD_NAME', 'MAX_ROUGH_HEIGHT', 'SPAWN_PATCH_RADII', 'ModelContractError',
    'ModelIds', 'STAIRS_COURSES', 'StairsCourse', 'ground_height', 'home_qpos', 'load_model',
    'mjcf_path', 'rough_heightfield', 'torque_speed_limit', 'urdf_path',
]

SCENES: tuple[str, ...] = ('flat', 'rough', 'stairs_down', 'stairs_up')
#: Name of the rough scene's heightfield asset and of its geom.
HFIELD_NAME = 'terrain'
#: Largest accepted ``rough_height`` (m): beyond it the robot (185 mm tall) is not walking.
MAX_ROUGH_HEIGHT = 0.2
#: Flat spawn patch of the rough terrain: fully flat within the inner radius, blended
#: into the bumps by the outer radius (m). The robot's feet reach ~0.3 m from its centre.
SPAWN_PATCH_RADII = (0.45, 0.9)
#: Correlation length of the bumps (m): Gaussian low-pass of white noise.
BUMP_LENGTH = 0.12

_PACKAGE = 'hexapod_description'


class ModelContractError(LookupError):
    """The model lacks a docs/design.md §3 name, or the named element has the wrong kind."""


@dataclass(frozen=True)
class StairsCourse:
    """A straight staircase along +x; the robot starts at x = 0 on level z = 0.

    Riser ``k`` (0-based) stands at ``edge_x(k)``; after it the ground is at
    ``(k + 1) * rise``. The last riser is followed by a landing of length ``landing``.
    A descending course (``rise < 0``) starts on a platform that begins at ``-back``.
    """

    first_edge_x: float  #: x of the first riser (m)
    rise: float  #: height change per step (m), > 0 up, < 0 down
    tread: float  #: run of a step (m)
    steps: int  #: number of risers
    landing: float  #: length of the end landing (m)
    back: float = 0.6  #: length of the start platform behind x = 0 (m)

    def edge_x(self, k: int) -> float:
        """x of riser ``k`` (0-based)."""
        return self.first_edge_x + k * self.tread

    @property
    def last_edge_x(self) -> float:
        """x of the last riser: past it the robot is on the end landing."""
        return self.edge_x(self.steps - 1)

    @property
    def end_x(self) -> float:
        """x where the end landing stops (end of the course geometry)."""
        return self.last_edge_x + self.landing

    @property
    def total_rise(self) -> float:
        """Height of the end landing above the start level (m)."""
        return self.steps * self.rise

    def height_at(self, x: np.ndarray | float) -> np.ndarray:
        """Ground height (m) under ``x`` on the course's centre line, vectorized."""
        x = np.asarray(x, dtype=np.float64)
        edges = self.first_edge_x + self.tread * np.arange(self.steps)
        passed = np.sum(x[..., None] >= edges, axis=-1)
        height = passed * self.rise
        floor = min(0.0, self.total_rise)
        outside = (x > self.end_x) | ((self.rise < 0) & (x < -self.back))
        return np.where(outside, floor, height)


#: The paper's courses: simulation descent (60 mm rise, 300 mm tread) and the
#: hardware ascent (36 mm rise, 265 mm tread), five risers each.
STAIRS_COURSES: dict[str, StairsCourse] = {
    'stairs_down': StairsCourse(first_edge_x=0.5, rise=-0.060, tread=0.300, steps=5,
                                landing=1.5),
    'stairs_up': StairsCourse(first_edge_x=0.5, rise=0.036, tread=0.265, steps=5,
                              landing=1.0),
}


def _package_file(*parts: str) -> pathlib.Path:
    path = pathlib.Path(str(importlib.resources.files(_PACKAGE).joinpath(*parts)))
    if not path.is_file():
        raise FileNotFoundError(f'{_PACKAGE} asset missing: {path} '
                                '(run python -m hexapod_description.assets --write)')
    return path


def mjcf_path(name: str = 'robot') -> pathlib.Path:
    """Path of ``mjcf/hexapod.xml`` (``'robot'``) or of ``mjcf/scene_<name>.xml``."""
    if name == 'robot':
        return _package_file('mjcf', 'hexapod.xml')
    if name not in SCENES:
        raise ValueError(f"unknown MJCF {name!r}; expected 'robot' or one of {SCENES}")
    return _package_file('mjcf', f'scene_{name}.xml')


def urdf_path() -> pathlib.Path:
    """Path of ``urdf/hexapod.urdf``."""
    return _package_file('urdf', 'hexapod.urdf')


def rough_heightfield(nrow: int, ncol: int, half_size: tuple[float, float],
                      seed: int) -> tuple[np.ndarray, float]:
    """Seeded smooth bumps on a grid, normalised to [0, 1], flat around the origin.

    White noise from ``numpy.random.default_rng(seed)`` is low-passed (Gaussian, length
    BUMP_LENGTH), then mapped through its empirical CDF: a monotone map that keeps the
    bumps smooth but spreads the heights uniformly over the range, so the whole
    peak-to-valley height is in play rather than a few rare extremes. Row ``r`` lies at
    ``y = (2 r / (nrow - 1) - 1) * half_size[1]`` and column ``j`` at
    ``x = (2 j / (ncol - 1) - 1) * half_size[0]`` (MuJoCo's heightfield layout).

    Returns:
        ``(data, level)``: the (nrow, ncol) elevations and the normalised elevation of
        the flat spawn patch (the scene shifts the field so that it lies at z = 0).
    """
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((nrow, ncol))
    dy, dx = 2 * half_size[1] / (nrow - 1), 2 * half_size[0] / (ncol - 1)
    ky = np.fft.fftfreq(nrow, d=dy)[:, None]
    kx = np.fft.rfftfreq(ncol, d=dx)[None, :]
    gain = np.exp(-2 * (math.pi * BUMP_LENGTH) ** 2 * (kx ** 2 + ky ** 2))
    field = np.fft.irfft2(np.fft.rfft2(noise) * gain, s=(nrow, ncol))
    ranks = np.empty(field.size)
    ranks[np.argsort(field, axis=None)] = np.arange(field.size)
    field = ranks.reshape(field.shape) / (field.size - 1)
    y = np.linspace(-half_size[1], half_size[1], nrow)[:, None]
    x = np.linspace(-half_size[0], half_size[0], ncol)[None, :]
    inner, outer = SPAWN_PATCH_RADII
    s = np.clip((np.hypot(x, y) - inner) / (outer - inner), 0.0, 1.0)
    weight = s * s * (3 - 2 * s)  # smoothstep: 0 on the patch, 1 outside
    level = 0.5
    field = level + weight * (field - level)
    low, high = float(field.min()), float(field.max())
    return (field - low) / (high - low), (level - low) / (high - low)


def _check_rough_args(rough_height: float, seed: int) -> None:
    if (isinstance(rough_height, bool) or not isinstance(rough_height, numbers.Real)
            or not math.isfinite(rough_height)
            or not 0.0 <= rough_height <= MAX_ROUGH_HEIGHT):
        raise ValueError(f'rough_height must be a finite number in [0, {MAX_ROUGH_HEIGHT}] '
                         f'm, got {rough_height!r}')
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f'seed must be a non-negative integer, got {seed!r}')


def _load_rough(rough_height: float, seed: int) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(mjcf_path('rough')))
    hfield = spec.hfield(HFIELD_NAME)
    geom = spec.geom(HFIELD_NAME)
    if hfield is None or geom is None:
        raise ModelContractError(f"scene 'rough' lacks hfield/geom {HFIELD_NAME!r}")
    size = list(hfield.size)
    if rough_height > 0.0:
        data, level = rough_heightfield(hfield.nrow, hfield.ncol, (size[0], size[1]), seed)
        hfield.size = [size[0], size[1], rough_height, size[3]]
    else:  # a heightfield needs a positive height scale; all-zero data keeps it flat
        data, level = np.zeros((hfield.nrow, hfield.ncol)), 0.0
        hfield.size = [size[0], size[1], 1e-6, size[3]]
    hfield.userdata = data.astype(np.float32).ravel()
    geom.pos = [0.0, 0.0, -level * rough_height]
    return spec.compile()


def load_model(scene: str = 'flat', *, rough_height: float = 0.03,
               seed: int = 0) -> mujoco.MjModel:
    """Compile a scene (one of ``SCENES``, or ``'robot'`` for the robot alone).

    For ``'rough'`` the heightfield is generated from ``numpy.random.default_rng(seed)``
    with peak-to-valley height ``rough_height`` (m) and a flat patch at z = 0 around the
    spawn point; the other scenes ignore both arguments.

    Raises:
        ValueError: unknown scene, or ``rough_height``/``seed`` out of range.
    """
    if scene == 'rough':
        _check_rough_args(rough_height, seed)
        return _load_rough(float(rough_height), int(seed))
    return mujoco.MjModel.from_xml_path(str(mjcf_path(scene)))


def home_qpos(model: mujoco.MjModel) -> np.ndarray:
    """qpos of the ``home`` keyframe: torso at HOME_TORSO_HEIGHT, DEFAULT_JOINT_POS."""
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, 'home')
    if key < 0:
        raise ModelContractError("model has no keyframe 'home'")
    return model.key_qpos[key].copy()


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        kind = obj.name.removeprefix('mjOBJ_').lower()
        raise ModelContractError(f'model has no {kind} named {name!r}')
    return index


def _sensor_adr(model: mujoco.MjModel, name: str, kind: mujoco.mjtSensor, dim: int) -> int:
    index = _id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if model.sensor_type[index] != kind or model.sensor_dim[index] != dim:
        raise ModelContractError(f'sensor {name!r} must be a {kind.name} of dim {dim}')
    return int(model.sensor_adr[index])


def _collision_geoms(model: mujoco.MjModel, bodies: list[int]) -> np.ndarray:
    """Geoms of ``bodies`` that take part in collisions, body by body, in id order."""
    active = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    return np.array([g for b in bodies for g in np.flatnonzero(model.geom_bodyid == b)
                     if active[g]], dtype=np.int64)


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=np.int64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ModelIds:
    """Ids and addresses of the docs/design.md §3 names; arrays in JOINT_NAMES / LEG_NAMES order.

    The arrays are read-only: one instance is shared by every caller of a model.
    """

    qpos_adr: np.ndarray  #: (18,) qpos address of each joint
    dof_adr: np.ndarray  #: (18,) dof address of each joint
    actuator: np.ndarray  #: (18,) torque actuator of each joint (same name)
    root_qpos_adr: int  #: free joint 'root': [adr:adr+3] position, [adr+3:adr+7] quat wxyz
    root_dof_adr: int  #: [adr:adr+3] linear velocity (world), [adr+3:adr+6] angular (body)
    torso_body: int
    imu_site: int  #: site 'imu_link' (imu/data's frame) at the torso centre, torso axes
    foot_site: np.ndarray  #: (6,) sites '<leg>_foot' at the foot-sphere centres
    foot_geom: np.ndarray  #: (6,) collision spheres '<leg>_foot_geom'
    torso_geoms: np.ndarray  #: collision geoms of the torso
    leg_link_geoms: np.ndarray  #: collision geoms of coxa/femur/tibia, feet excluded
    floor_geoms: np.ndarray  #: terrain collision geoms (empty for the robot alone)
    imu_quat_adr: int  #: sensordata address of framequat 'imu_quat' (4, wxyz)
    imu_gyro_adr: int  #: sensordata address of gyro 'imu_gyro' (3, rad/s)
    imu_accel_adr: int  #: sensordata address of accelerometer 'imu_accel' (3, m/s^2)

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> 'ModelIds':
        """Resolve every name; raise ModelContractError naming the first one missing."""
        obj = mujoco.mjtObj
        joints = [_id(model, obj.mjOBJ_JOINT, n) for n in c.JOINT_NAMES]
        actuators = [_id(model, obj.mjOBJ_ACTUATOR, n) for n in c.JOINT_NAMES]
        for name, jnt, act in zip(c.JOINT_NAMES, joints, actuators):
            if (model.actuator_trntype[act] != mujoco.mjtTrn.mjTRN_JOINT
                    or model.actuator_trnid[act, 0] != jnt):
                raise ModelContractError(f'actuator {name!r} does not drive joint {name!r}')
        root = _id(model, obj.mjOBJ_JOINT, 'root')
        torso = _id(model, obj.mjOBJ_BODY, 'torso')
        if (model.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE
                or model.jnt_bodyid[root] != torso):
            raise ModelContractError("joint 'root' must be the free joint of body 'torso'")
        foot_geom = _frozen([_id(model, obj.mjOBJ_GEOM, f'{leg}_foot_geom')
                             for leg in c.LEG_NAMES])
        leg_bodies = [_id(model, obj.mjOBJ_BODY, f'{leg}_{part}')
                      for leg in c.LEG_NAMES for part in ('coxa', 'femur', 'tibia')]
        leg_links = _collision_geoms(model, leg_bodies)
        sens = mujoco.mjtSensor
        return cls(
            qpos_adr=_frozen(model.jnt_qposadr[joints]),
            dof_adr=_frozen(model.jnt_dofadr[joints]),
            actuator=_frozen(actuators),
            root_qpos_adr=int(model.jnt_qposadr[root]),
            root_dof_adr=int(model.jnt_dofadr[root]),
            torso_body=torso,
            imu_site=_id(model, obj.mjOBJ_SITE, 'imu_link'),
            foot_site=_frozen([_id(model, obj.mjOBJ_SITE, f'{leg}_foot')
                               for leg in c.LEG_NAMES]),
            foot_geom=foot_geom,
            torso_geoms=_frozen(_collision_geoms(model, [torso])),
            leg_link_geoms=_frozen(leg_links[~np.isin(leg_links, foot_geom)]),
            floor_geoms=_frozen(_collision_geoms(model, [0])),
            imu_quat_adr=_sensor_adr(model, 'imu_quat', sens.mjSENS_FRAMEQUAT, 4),
            imu_gyro_adr=_sensor_adr(model, 'imu_gyro', sens.mjSENS_GYRO, 3),
            imu_accel_adr=_sensor_adr(model, 'imu_accel', sens.mjSENS_ACCELEROMETER, 3),
        )


def ground_height(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float,
                  z_top: float = 2.0) -> float:
    """Terrain height under (x, y): a downward ray against geom group 0 (the terrain).

    ``data`` must hold current kinematics (mj_forward or mj_kinematics). Robot geoms
    are in groups 2 and 3, so they never shadow the terrain.

    Raises:
        LookupError: the ray from ``z_top`` hits no terrain.
    """
    groups = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    groups[0] = 1
    geom = np.array([-1], dtype=np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, z_top]), np.array([0.0, 0.0, -1.0]),
                         groups, 1, -1, geom)
    if geom[0] < 0:
        raise LookupError(f'no terrain under ({x:.3f}, {y:.3f})')
    return z_top - dist
