"""Generate the MJCF robot, its terrain scenes and the URDF from ``constants.py``.

The XML files under ``mjcf/`` and ``urdf/`` are build products of this module, checked
into the tree so that any tool (MuJoCo's viewer, RViz, a URDF linter) can open them
without Python. Generating them keeps ``constants.py`` the single source of every
number; ``test_assets.py`` fails when a file is stale. After changing a constant:

    python -m hexapod_description.assets --write

The URDF's inertial blocks are read back from the compiled MJCF, so both files carry
the same mass properties by construction.
"""

from __future__ import annotations

import argparse
import logging
import math
import pathlib
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence

import mujoco
import numpy as np

from . import constants as c
from .model import HFIELD_NAME, SCENES, STAIRS_COURSES, StairsCourse

LOG = logging.getLogger(__name__)

# No double hyphen inside an XML comment, so the write flag is not spelled out here.
GENERATED_NOTE = (' Generated from constants.py by the module hexapod_description.assets; '
                  'do not edit. Regenerate with its write option (see its help). ')

# --- Shapes of the links (m). Plausible sizes of the printed parts and the servos;
# they set the inertias (uniform density per link) and the collision geometry. ---------
#: Coxa: the shoulder servo in its bracket, (along the coxa, along the shoulder axis,
#: vertical); XM430 case 46.5 x 34 x 28.5 mm plus horn and bracket on the axis side.
#: Sized so the outline at the home pose is BODY_ENVELOPE's 0.400 x 0.300 m.
COXA_BOX = (0.0465, 0.0414, 0.0285)
#: Centre of the coxa box along the coxa.
COXA_BOX_X = 0.027
#: Femur: bracket plus the elbow servo, (length, width, height).
FEMUR_BOX = (c.L_SHOULDER_ELBOW, 0.034, 0.0285)
#: Collision capsule radii of coxa and femur, and radius of the tibia rod.
COXA_CAPSULE_RADIUS = 0.014
FEMUR_CAPSULE_RADIUS = 0.014
TIBIA_RADIUS = 0.008
#: The tibia's collision capsule stops this far above the foot centre, so that the foot
#: sphere is the only part of the leg that touches flat ground.
TIBIA_CAPSULE_GAP = 2 * c.FOOT_RADIUS
#: Deck on the chassis (Jetson, U2D2, IMU): footprint; its height fills the envelope.
DECK_XY = (0.20, 0.14)
DECK_HEIGHT = c.BODY_ENVELOPE[2] - c.HOME_TORSO_HEIGHT - c.TORSO_SIZE[2] / 2
#: Rubber foot on floor: sliding, torsional, rolling friction.
FOOT_FRICTION = (1.0, 0.02, 0.01)
#: Tracking camera offset from the torso (m): ahead, to the right, above.
CAMERA_OFFSET = (0.7, -0.9, 0.5)

#: Heightfield of the rough scene: half extents (m), samples per side, base depth (m).
HFIELD_HALF_SIZE = 6.0
HFIELD_SAMPLES = 241
HFIELD_BASE = 0.1
#: Half width (y) of the stair courses (m).
STAIRS_HALF_WIDTH = 1.0


def _num(*values: float) -> str:
    """Format numbers compactly and reproducibly (10 significant digits, no '-0')."""
    out = []
    for v in values:
        text = format(float(v), '.10g')
        out.append('0' if text == '-0' else text)
    return ' '.join(out)


#: An attribute value of :func:`_el`: text as is, else numbers joined by spaces.
_Attr = str | float | Sequence[float] | np.ndarray


def _el(parent: ET.Element | None, tag: str, **attrs: _Attr) -> ET.Element:
    """Create an element with string attributes (``class_`` stands for ``class``)."""
    text = {k.rstrip('_'): (v if isinstance(v, str) else _num(*np.ravel(v)))
            for k, v in attrs.items()}
    return ET.Element(tag, text) if parent is None else ET.SubElement(parent, tag, text)


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space='  ')
    return ET.tostring(root, encoding='unicode') + '\n'


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _look_at_xyaxes(offset: Sequence[float]) -> tuple[float, ...]:
    """Camera x and y axes for a camera at ``offset`` looking at the origin, z up."""
    z = np.asarray(offset, dtype=float) / np.linalg.norm(offset)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return tuple(np.round(np.concatenate([x, y]), 6))


# --- MJCF robot ------------------------------------------------------------------------

def _robot_defaults(root: ET.Element) -> None:
    """Default classes: the six legs are written once here and differ only in pose."""
    default = _el(root, 'default')
    robot = _el(default, 'default', class_='hexapod')
    # Visual geoms by default: no contacts; they carry the links' masses.
    _el(robot, 'geom', contype='0', conaffinity='0', group='2', material='printed')
    _el(robot, 'joint', type='hinge', armature=c.SERVO_ARMATURE, damping=c.SERVO_DAMPING,
        frictionloss=c.SERVO_FRICTIONLOSS)
    _el(robot, 'motor', ctrllimited='true',
        ctrlrange=(-c.SERVO_STALL_TORQUE, c.SERVO_STALL_TORQUE))
    _el(robot, 'site', group='4', rgba='0.9 0.2 0.2 0.5')
    for kind, axis in zip(c.JOINT_KINDS, ('0 0 1', '0 1 0', '0 1 0')):
        _el(_el(robot, 'default', class_=kind), 'joint', axis=axis,
            range=c.JOINT_KIND_LIMITS[kind])
    collision = _el(robot, 'default', class_='collision')
    # contype 1 meets the terrain's conaffinity 1; conaffinity 0 keeps robot geoms from
    # colliding with each other. Massless: the visual geoms carry the mass.
    _el(collision, 'geom', contype='1', conaffinity='0', group='3', condim='3',
        density='0', material='collision')
    _el(_el(collision, 'default', class_='foot'), 'geom', type='sphere',
        size=c.FOOT_RADIUS, pos=(0, 0, -c.L_ELBOW_FOOT), friction=FOOT_FRICTION)
    _el(_el(collision, 'default', class_='coxa_collision'), 'geom', type='capsule',
        size=COXA_CAPSULE_RADIUS,
        fromto=(COXA_BOX_X - COXA_BOX[0] / 2 + COXA_CAPSULE_RADIUS, 0, 0,
                COXA_BOX_X + COXA_BOX[0] / 2 - COXA_CAPSULE_RADIUS, 0, 0))
    _el(_el(collision, 'default', class_='femur_collision'), 'geom', type='capsule',
        size=FEMUR_CAPSULE_RADIUS, fromto=(0, 0, 0, c.L_SHOULDER_ELBOW, 0, 0))
    _el(_el(collision, 'default', class_='tibia_collision'), 'geom', type='capsule',
        size=TIBIA_RADIUS, fromto=(0, 0, 0, 0, 0, -(c.L_ELBOW_FOOT - TIBIA_CAPSULE_GAP)))
    _el(_el(robot, 'default', class_='coxa_visual'), 'geom', type='box',
        size=np.divide(COXA_BOX, 2), pos=(COXA_BOX_X, 0, 0), mass=c.MASS_COXA,
        material='servo')
    _el(_el(robot, 'default', class_='femur_visual'), 'geom', type='box',
        size=np.divide(FEMUR_BOX, 2), pos=(c.L_SHOULDER_ELBOW / 2, 0, 0),
        mass=c.MASS_FEMUR)
    _el(_el(robot, 'default', class_='tibia_visual'), 'geom', type='capsule',
        size=TIBIA_RADIUS, fromto=(0, 0, 0, 0, 0, -c.L_ELBOW_FOOT), mass=c.MASS_TIBIA)
    _el(_el(robot, 'default', class_='foot_visual'), 'geom', type='sphere',
        size=c.FOOT_RADIUS, pos=(0, 0, -c.L_ELBOW_FOOT), mass='0', material='rubber')
    _el(_el(robot, 'default', class_='foot_site'), 'site', type='sphere',
        size=1.5 * c.FOOT_RADIUS, pos=(0, 0, -c.L_ELBOW_FOOT))


def _leg(torso: ET.Element, leg: int) -> None:
    name = c.LEG_NAMES[leg]
    coxa = _el(torso, 'body', name=f'{name}_coxa', pos=(*c.LEG_MOUNT_XY[leg], 0.0),
               quat=_yaw_quat(c.LEG_MOUNT_YAW[leg]))
    _el(coxa, 'joint', name=f'{name}_base', class_='base')
    _el(coxa, 'geom', name=f'{name}_coxa_geom', class_='coxa_collision')
    _el(coxa, 'geom', class_='coxa_visual')
    femur = _el(coxa, 'body', name=f'{name}_femur', pos=(c.L_BASE_SHOULDER, 0, 0))
    _el(femur, 'joint', name=f'{name}_shoulder', class_='shoulder')
    _el(femur, 'geom', name=f'{name}_femur_geom', class_='femur_collision')
    _el(femur, 'geom', class_='femur_visual')
    tibia = _el(femur, 'body', name=f'{name}_tibia', pos=(c.L_SHOULDER_ELBOW, 0, 0))
    _el(tibia, 'joint', name=f'{name}_elbow', class_='elbow')
    _el(tibia, 'geom', name=f'{name}_tibia_geom', class_='tibia_collision')
    _el(tibia, 'geom', name=f'{name}_foot_geom', class_='foot')
    _el(tibia, 'geom', class_='tibia_visual')
    _el(tibia, 'geom', class_='foot_visual')
    _el(tibia, 'site', name=f'{name}_foot', class_='foot_site')


def robot_mjcf() -> str:
    """The robot-only MJCF (``mjcf/hexapod.xml``)."""
    root = _el(None, 'mujoco', model='hexapod')
    root.append(ET.Comment(GENERATED_NOTE))
    _el(root, 'compiler', angle='radian', autolimits='true')
    _el(root, 'option', timestep='0.005', integrator='implicitfast')
    asset = _el(root, 'asset')
    for name, rgba in (('printed', '0.85 0.85 0.8 1'), ('servo', '0.15 0.15 0.17 1'),
                       ('rubber', '0.05 0.05 0.05 1'), ('deck', '0.1 0.35 0.2 1'),
                       ('collision', '0.9 0.4 0.1 0.4')):
        _el(asset, 'material', name=name, rgba=rgba)
    _robot_defaults(root)

    world = _el(root, 'worldbody')
    torso = _el(world, 'body', name='torso', pos=(0, 0, c.HOME_TORSO_HEIGHT),
                childclass='hexapod')
    _el(torso, 'freejoint', name='root')
    _el(torso, 'camera', name='track', mode='trackcom', pos=CAMERA_OFFSET,
        xyaxes=_look_at_xyaxes(CAMERA_OFFSET))
    _el(torso, 'geom', name='torso_geom', class_='collision', type='box',
        size=np.divide(c.TORSO_SIZE, 2))
    _el(torso, 'geom', name='torso_visual', type='box', size=np.divide(c.TORSO_SIZE, 2),
        mass=c.MASS_TORSO)
    _el(torso, 'geom', name='deck_visual', type='box', mass='0', material='deck',
        size=(DECK_XY[0] / 2, DECK_XY[1] / 2, DECK_HEIGHT / 2),
        pos=(0, 0, c.TORSO_SIZE[2] / 2 + DECK_HEIGHT / 2))
    # REP-105 / REP-120 frames, named as the messages name them: base_link (sim/odom's
    # child frame) and imu_link (imu/data's frame_id), both at the torso origin, torso axes.
    _el(torso, 'site', name='base_link', type='sphere', size='0.005')
    _el(torso, 'site', name='imu_link', type='box', size='0.01 0.01 0.005')
    for leg in range(c.NUM_LEGS):
        _leg(torso, leg)

    actuator = _el(root, 'actuator')
    for joint in c.JOINT_NAMES:
        _el(actuator, 'motor', name=joint, joint=joint, class_='hexapod')
    sensor = _el(root, 'sensor')
    _el(sensor, 'framequat', name='imu_quat', objtype='site', objname='imu_link')
    _el(sensor, 'gyro', name='imu_gyro', site='imu_link')
    _el(sensor, 'accelerometer', name='imu_accel', site='imu_link')
    for leg_name in c.LEG_NAMES:
        _el(sensor, 'touch', name=f'{leg_name}_foot_touch', site=f'{leg_name}_foot')
    keyframe = _el(root, 'keyframe')
    _el(keyframe, 'key', name='home',
        qpos=(0, 0, c.HOME_TORSO_HEIGHT, 1, 0, 0, 0, *c.DEFAULT_JOINT_POS),
        ctrl=np.zeros(c.NUM_JOINTS))
    return _to_text(root)


# --- MJCF scenes -----------------------------------------------------------------------

def _scene_root(name: str) -> tuple[ET.Element, ET.Element, ET.Element]:
    """Common scene part: the robot, a sky, light, and the terrain default class."""
    root = _el(None, 'mujoco', model=f'hexapod_{name}')
    root.append(ET.Comment(GENERATED_NOTE))
    _el(root, 'include', file='hexapod.xml')
    _el(root, 'statistic', center='0.3 0 0.1', extent='1.2')
    visual = _el(root, 'visual')
    _el(visual, 'global', offwidth='1280', offheight='720', azimuth='120', elevation='-20')
    _el(visual, 'headlight', diffuse='0.6 0.6 0.6', ambient='0.3 0.3 0.3', specular='0 0 0')
    default = _el(root, 'default')
    # Terrain accepts contacts from the robot (contype 1) and is in geom group 0, which
    # ground_height() ray-casts against.
    _el(_el(default, 'default', class_='terrain'), 'geom', contype='0', conaffinity='1',
        group='0', condim='3', material='ground')
    asset = _el(root, 'asset')
    _el(asset, 'texture', type='skybox', builtin='gradient', rgb1='0.3 0.5 0.7',
        rgb2='0 0 0', width='512', height='3072')
    _el(asset, 'texture', type='2d', name='grid', builtin='checker', mark='edge',
        rgb1='0.2 0.3 0.4', rgb2='0.1 0.2 0.3', markrgb='0.8 0.8 0.8', width='300',
        height='300')
    _el(asset, 'material', name='ground', texture='grid', texuniform='true',
        texrepeat='5 5', reflectance='0.05')
    world = _el(root, 'worldbody')
    _el(world, 'light', pos='0 0 3', dir='0 0 -1', directional='true')
    return root, asset, world


def _stairs(world: ET.Element, course: StairsCourse) -> None:
    """Floor plane at the lowest level and one box per level above it."""
    floor_z = min(0.0, course.total_rise)
    _el(world, 'geom', name='floor', class_='terrain', type='plane', size='0 0 0.05',
        pos=(0, 0, floor_z))
    # Levels above the floor: (name, x from, x to, top height).
    levels = []
    if course.rise < 0:
        levels.append(('start_landing', -course.back, course.first_edge_x, 0.0))
    for k in range(course.steps):
        x0 = course.edge_x(k)
        x1 = course.edge_x(k + 1) if k + 1 < course.steps else course.end_x
        levels.append((f'step_{k + 1}', x0, x1, (k + 1) * course.rise))
    for name, x0, x1, top in levels:
        if top - floor_z <= 0.0:
            continue  # the floor itself is this level
        half = ((x1 - x0) / 2, STAIRS_HALF_WIDTH, (top - floor_z) / 2)
        _el(world, 'geom', name=name, class_='terrain', type='box', size=half,
            pos=((x0 + x1) / 2, 0, floor_z + half[2]))


def scene_mjcf(name: str) -> str:
    """A scene MJCF (``mjcf/scene_<name>.xml``) that includes the robot."""
    if name not in SCENES:
        raise ValueError(f'unknown scene {name!r}; expected one of {SCENES}')
    root, asset, world = _scene_root(name)
    if name == 'flat':
        _el(world, 'geom', name='floor', class_='terrain', type='plane', size='0 0 0.05')
    elif name == 'rough':
        # Elevations are zero here (a flat field); load_model() fills them, seeded.
        _el(asset, 'hfield', name=HFIELD_NAME, nrow=str(HFIELD_SAMPLES),
            ncol=str(HFIELD_SAMPLES),
            size=(HFIELD_HALF_SIZE, HFIELD_HALF_SIZE, 0.03, HFIELD_BASE))
        _el(world, 'geom', name=HFIELD_NAME, class_='terrain', type='hfield',
            hfield=HFIELD_NAME)
    else:
        _stairs(world, STAIRS_COURSES[name])
    return _to_text(root)


# --- URDF ------------------------------------------------------------------------------

def _inertial_block(link: ET.Element, model: mujoco.MjModel, body: str) -> None:
    """URDF inertial of MJCF body ``body``: mass, COM and full inertia in the link frame."""
    b = model.body(body)
    rot: np.ndarray = np.zeros(9)
    mujoco.mju_quat2Mat(rot, b.iquat)
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(b.inertia) @ rot.T
    inertial = _el(link, 'inertial')
    _el(inertial, 'origin', xyz=b.ipos, rpy='0 0 0')
    _el(inertial, 'mass', value=b.mass)
    _el(inertial, 'inertia', ixx=inertia[0, 0], ixy=inertia[0, 1], ixz=inertia[0, 2],
        iyy=inertia[1, 1], iyz=inertia[1, 2], izz=inertia[2, 2])


def _shape(link: ET.Element, tag: str, xyz: Iterable[float], rpy: Iterable[float],
           geometry: str, **dims: _Attr) -> None:
    element = _el(link, tag)
    _el(element, 'origin', xyz=tuple(xyz), rpy=tuple(rpy))
    _el(_el(element, 'geometry'), geometry, **dims)


def _visual_and_collision(link: ET.Element, xyz: Iterable[float], rpy: Iterable[float],
                          geometry: str, **dims: _Attr) -> None:
    for tag in ('visual', 'collision'):
        _shape(link, tag, tuple(xyz), tuple(rpy), geometry, **dims)


def _revolute(robot: ET.Element, name: str, parent: str, child: str,
              xyz: Iterable[float], rpy: Iterable[float], axis: str, kind: str) -> None:
    joint = _el(robot, 'joint', name=name, type='revolute')
    _el(joint, 'parent', link=parent)
    _el(joint, 'child', link=child)
    _el(joint, 'origin', xyz=tuple(xyz), rpy=tuple(rpy))
    _el(joint, 'axis', xyz=axis)
    lower, upper = c.JOINT_KIND_LIMITS[kind]
    _el(joint, 'limit', lower=lower, upper=upper, effort=c.SERVO_STALL_TORQUE,
        velocity=c.SERVO_NO_LOAD_SPEED)
    _el(joint, 'dynamics', damping=c.SERVO_DAMPING, friction=c.SERVO_FRICTIONLOSS)


def _fixed(robot: ET.Element, name: str, parent: str, child: str,
           xyz: Iterable[float]) -> None:
    joint = _el(robot, 'joint', name=name, type='fixed')
    _el(joint, 'parent', link=parent)
    _el(joint, 'child', link=child)
    _el(joint, 'origin', xyz=tuple(xyz), rpy='0 0 0')


def urdf(robot_xml: str | None = None) -> str:
    """The URDF of the same robot; inertials come from the compiled ``robot_xml``."""
    model = mujoco.MjModel.from_xml_string(robot_xml or robot_mjcf())
    robot = _el(None, 'robot', name='hexapod')
    robot.append(ET.Comment(GENERATED_NOTE))
    # REP-105: base_link is the root (no inertia, as KDL wants of a root), the torso body
    # hangs on it at the same pose and keeps the MJCF body's name.
    _el(robot, 'link', name='base_link')
    torso = _el(robot, 'link', name='torso')
    _fixed(robot, 'base_joint', 'base_link', 'torso', (0, 0, 0))
    _inertial_block(torso, model, 'torso')
    _visual_and_collision(torso, (0, 0, 0), (0, 0, 0), 'box', size=c.TORSO_SIZE)
    _el(robot, 'link', name='imu_link')
    _fixed(robot, 'imu_joint', 'torso', 'imu_link', (0, 0, 0))
    down = (0.0, math.pi, 0.0)  # URDF cylinders lie along z; the tibia points down
    along_x = (0.0, math.pi / 2, 0.0)
    for leg, name in enumerate(c.LEG_NAMES):
        coxa, femur, tibia, foot = (f'{name}_{part}'
                                    for part in ('coxa', 'femur', 'tibia', 'foot'))
        link = _el(robot, 'link', name=coxa)
        _inertial_block(link, model, coxa)
        _visual_and_collision(link, (COXA_BOX_X, 0, 0), (0, 0, 0), 'box', size=COXA_BOX)
        _revolute(robot, f'{name}_base', 'torso', coxa, (*c.LEG_MOUNT_XY[leg], 0.0),
                  (0, 0, c.LEG_MOUNT_YAW[leg]), '0 0 1', 'base')
        link = _el(robot, 'link', name=femur)
        _inertial_block(link, model, femur)
        _visual_and_collision(link, (c.L_SHOULDER_ELBOW / 2, 0, 0), along_x, 'cylinder',
                              radius=FEMUR_CAPSULE_RADIUS, length=c.L_SHOULDER_ELBOW)
        _revolute(robot, f'{name}_shoulder', coxa, femur, (c.L_BASE_SHOULDER, 0, 0),
                  (0, 0, 0), '0 1 0', 'shoulder')
        link = _el(robot, 'link', name=tibia)
        _inertial_block(link, model, tibia)
        length = c.L_ELBOW_FOOT - TIBIA_CAPSULE_GAP
        _visual_and_collision(link, (0, 0, -length / 2), down, 'cylinder',
                              radius=TIBIA_RADIUS, length=length)
        _revolute(robot, f'{name}_elbow', femur, tibia, (c.L_SHOULDER_ELBOW, 0, 0),
                  (0, 0, 0), '0 1 0', 'elbow')
        link = _el(robot, 'link', name=foot)
        _visual_and_collision(link, (0, 0, 0), (0, 0, 0), 'sphere', radius=c.FOOT_RADIUS)
        _fixed(robot, f'{name}_foot_joint', tibia, foot, (0, 0, -c.L_ELBOW_FOOT))
    return '<?xml version="1.0"?>\n' + _to_text(robot)


# --- Files -----------------------------------------------------------------------------

def generated_files() -> dict[str, str]:
    """Every generated file, by path relative to the package directory."""
    robot = robot_mjcf()
    files = {'mjcf/hexapod.xml': robot, 'urdf/hexapod.urdf': urdf(robot)}
    files.update({f'mjcf/scene_{name}.xml': scene_mjcf(name) for name in SCENES})
    return files


def stale_files(package_dir: pathlib.Path) -> list[str]:
    """Generated files under ``package_dir`` that are missing or differ."""
    stale = []
    for rel, text in generated_files().items():
        path = package_dir / rel
        if not path.is_file() or path.read_text() != text:
            stale.append(rel)
    return stale


def main(argv: list[str] | None = None) -> int:
    """Write or check the generated files (default: check, exit 1 if any is stale)."""
    parser = argparse.ArgumentParser(
        prog='python -m hexapod_description.assets', description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--write', action='store_true', help='write the files')
    parser.add_argument('--dir', type=pathlib.Path,
                        default=pathlib.Path(__file__).resolve().parent,
                        help='package directory (default: this module\'s)')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    if args.write:
        for rel, text in generated_files().items():
            path = args.dir / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            LOG.info('wrote %s', path)
        return 0
    stale = stale_files(args.dir)
    for rel in stale:
        LOG.error('stale: %s (run with --write)', args.dir / rel)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
