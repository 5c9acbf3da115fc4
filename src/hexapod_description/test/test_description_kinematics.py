"""URDF and MJCF describe the same robot: kinematics, link lengths, mass properties.

The URDF side is evaluated by a small numpy parser written here (origin xyz/rpy and
axis of each joint), independent of MuJoCo; the MJCF side by mujoco.mj_kinematics.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from hexapod_description import constants as c
from hexapod_description.model import load_model, urdf_path

N_CONFIGS = 200


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4
    axis: np.ndarray


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * skew + (1 - math.cos(angle)) * skew @ skew


def _transform(rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, pos
    return t


class Urdf:
    """The joint tree of a URDF file with forward kinematics from the root link."""

    def __init__(self, path) -> None:
        self.root = ET.parse(path).getroot()
        self.joints: dict[str, UrdfJoint] = {}
        for j in self.root.iter('joint'):
            origin = j.find('origin')
            xyz = _floats(origin.get('xyz') if origin is not None else None, '0 0 0')
            rpy = _floats(origin.get('rpy') if origin is not None else None, '0 0 0')
            axis = j.find('axis')
            joint = UrdfJoint(
                name=j.get('name'), kind=j.get('type'), parent=j.find('parent').get('link'),
                child=j.find('child').get('link'),
                origin=_transform(_rpy_matrix(*rpy), xyz),
                axis=_floats(axis.get('xyz') if axis is not None else None, '1 0 0'))
            self.joints[joint.child] = joint

    def link_pose(self, link: str, q: dict[str, float]) -> np.ndarray:
        """World pose of ``link`` with the root link at the origin."""
        chain = []
        while link in self.joints:
            chain.append(self.joints[link])
            link = self.joints[link].parent
        pose = np.eye(4)
        for joint in reversed(chain):
            motion = np.eye(4)
            if joint.kind in ('revolute', 'continuous'):
                motion[:3, :3] = _axis_angle(joint.axis, q.get(joint.name, 0.0))
            pose = pose @ joint.origin @ motion
        return pose

    def masses(self) -> dict[str, float]:
        return {link.get('name'): float(link.find('inertial/mass').get('value'))
                for link in self.root.iter('link') if link.find('inertial') is not None}

    def inertia(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """(COM in the link frame, 3x3 inertia about the COM in the link frame)."""
        inertial = next(lk for lk in self.root.iter('link')
                        if lk.get('name') == link).find('inertial')
        com = _floats(inertial.find('origin').get('xyz'), '0 0 0')
        i = {k: float(v) for k, v in inertial.find('inertia').attrib.items()}
        return com, np.array([[i['ixx'], i['ixy'], i['ixz']], [i['ixy'], i['iyy'], i['iyz']],
                              [i['ixz'], i['iyz'], i['izz']]])


@pytest.fixture(scope='module')
def urdf() -> Urdf:
    return Urdf(urdf_path())


@pytest.fixture(scope='module')
def robot() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = load_model('robot')
    return model, mujoco.MjData(model)


def _random_configs(n: int) -> np.ndarray:
    rng = np.random.default_rng(1234)
    return rng.uniform(c.JOINT_LOWER, c.JOINT_UPPER, size=(n, c.NUM_JOINTS))


def _mjcf_kinematics(robot, q: np.ndarray) -> mujoco.MjData:
    """Kinematics at joint angles ``q`` with the torso frame at the world origin."""
    model, data = robot
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0
    for name, value in zip(c.JOINT_NAMES, q):
        data.joint(name).qpos[0] = value
    mujoco.mj_kinematics(model, data)
    return data


def test_foot_positions_agree_at_random_angles(urdf, robot) -> None:
    worst = 0.0
    for q in _random_configs(N_CONFIGS):
        data = _mjcf_kinematics(robot, q)
        angles = dict(zip(c.JOINT_NAMES, q))
        for leg in c.LEG_NAMES:
            from_urdf = urdf.link_pose(f'{leg}_foot', angles)[:3, 3]
            worst = max(worst, float(np.linalg.norm(from_urdf - data.site(f'{leg}_foot').xpos)))
    assert worst < 1e-3, f'URDF and MJCF feet differ by up to {worst * 1e3:.3f} mm'


def test_rep105_frames_agree_with_the_messages(urdf, robot) -> None:
    """base_link (sim/odom child) and imu_link (imu/data frame) are the same frames in both
    files; the URDF is rooted at base_link, as robot_state_publisher and REP-105 expect."""
    children = {j.child for j in urdf.joints.values()}
    links = {link.get('name') for link in urdf.root.iter('link')}
    assert links - children == {'base_link'}
    assert urdf.joints['torso'].parent == 'base_link'
    data = _mjcf_kinematics(robot, c.DEFAULT_JOINT_POS)
    torso = data.body('torso')
    for frame in ('base_link', 'imu_link'):
        pose = urdf.link_pose(frame, {})
        site = data.site(frame)
        np.testing.assert_allclose(pose[:3, 3], site.xpos, atol=1e-12, err_msg=frame)
        np.testing.assert_allclose(pose[:3, :3], site.xmat.reshape(3, 3), atol=1e-12)
        np.testing.assert_allclose(site.xpos, torso.xpos, atol=1e-12)
    for leg in c.LEG_NAMES:
        assert f'{leg}_foot' in links and data.site(f'{leg}_foot').id >= 0


def test_joint_axes_agree(urdf, robot) -> None:
    """Same axis direction in the world for every joint, not only the same foot point."""
    model, _ = robot
    for q in _random_configs(20):
        data = _mjcf_kinematics(robot, q)
        angles = dict(zip(c.JOINT_NAMES, q))
        for name in c.JOINT_NAMES:
            joint = next(j for j in urdf.joints.values() if j.name == name)
            pose = urdf.link_pose(joint.child, angles)
            np.testing.assert_allclose(pose[:3, :3] @ joint.axis, data.joint(name).xaxis,
                                       atol=1e-9, err_msg=name)
            np.testing.assert_allclose(pose[:3, 3], data.joint(name).xanchor, atol=1e-9)


@pytest.mark.parametrize('source', ['urdf', 'mjcf'])
def test_link_lengths_are_table_1(urdf, robot, source) -> None:
    expected = (c.L_BASE_SHOULDER, c.L_SHOULDER_ELBOW, c.L_ELBOW_FOOT)
    for q in _random_configs(10):
        if source == 'mjcf':
            data = _mjcf_kinematics(robot, q)
        angles = dict(zip(c.JOINT_NAMES, q))
        for leg in c.LEG_NAMES:
            if source == 'urdf':
                points = [urdf.link_pose(f'{leg}_{p}', angles)[:3, 3]
                          for p in ('coxa', 'femur', 'tibia', 'foot')]
            else:
                points = [data.joint(f'{leg}_{j}').xanchor for j in c.JOINT_KINDS]
                points.append(data.site(f'{leg}_foot').xpos)
            lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
            np.testing.assert_allclose(lengths, expected, atol=1e-9)


def test_total_mass_is_3_6_kg(urdf, robot) -> None:
    model, _ = robot
    assert abs(model.body('torso').subtreemass[0] - c.TOTAL_MASS) < 1e-3
    assert abs(sum(urdf.masses().values()) - c.TOTAL_MASS) < 1e-3


def test_mass_budget_per_link(urdf, robot) -> None:
    model, _ = robot
    budget = {'coxa': c.MASS_COXA, 'femur': c.MASS_FEMUR, 'tibia': c.MASS_TIBIA}
    masses = urdf.masses()
    assert masses['torso'] == pytest.approx(c.MASS_TORSO, abs=1e-9)
    assert model.body('torso').mass[0] == pytest.approx(c.MASS_TORSO, abs=1e-9)
    for leg in c.LEG_NAMES:
        for part, mass in budget.items():
            assert masses[f'{leg}_{part}'] == pytest.approx(mass, abs=1e-9)
            assert model.body(f'{leg}_{part}').mass[0] == pytest.approx(mass, abs=1e-9)


def test_inertias_agree(urdf, robot) -> None:
    model, _ = robot
    bodies = ['torso'] + [f'{leg}_{p}' for leg in c.LEG_NAMES for p in ('coxa', 'femur', 'tibia')]
    for body in bodies:
        b = model.body(body)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, b.iquat)
        rot = rot.reshape(3, 3)
        com, inertia = urdf.inertia(body)
        np.testing.assert_allclose(com, b.ipos, atol=1e-9, err_msg=body)
        np.testing.assert_allclose(inertia, rot @ np.diag(b.inertia) @ rot.T, atol=1e-9,
                                   err_msg=body)
        assert np.all(np.linalg.eigvalsh(inertia) > 0), body


def test_joint_conventions_of_constants_docstring(robot) -> None:
    """+shoulder lowers the femur, +elbow folds the tibia in, +base turns CCW."""
    home = c.DEFAULT_JOINT_POS.copy()

    def foot_in_leg_frame(q: np.ndarray, leg: int) -> np.ndarray:
        data = _mjcf_kinematics(robot, q)
        p_body = data.site(f'{c.LEG_NAMES[leg]}_foot').xpos
        return c.LEG_ROTATIONS[leg] @ (p_body - c.LEG_TRANSLATIONS[leg])

    for leg, name in enumerate(c.LEG_NAMES):
        base = foot_in_leg_frame(home, leg)
        np.testing.assert_allclose(base, [c.HOME_FOOT_REACH, 0, -c.HOME_FOOT_DEPTH],
                                   atol=1e-9)
        q = home.copy()
        q[c.JOINT_INDEX[f'{name}_shoulder']] += 0.2
        assert foot_in_leg_frame(q, leg)[2] < base[2] - 0.01
        q = home.copy()
        q[c.JOINT_INDEX[f'{name}_elbow']] += 0.2
        assert foot_in_leg_frame(q, leg)[0] < base[0] - 0.01
        q = home.copy()
        q[c.JOINT_INDEX[f'{name}_base']] += 0.2
        assert foot_in_leg_frame(q, leg)[1] > 0.01
