"""Every docs/design.md §3 name exists in the MJCF, and ModelIds resolves them in order."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hexapod_description import constants as c
from hexapod_description.model import (SCENES, ModelContractError, ModelIds, home_qpos,
                                       load_model, mjcf_path)


@pytest.fixture(scope='module')
def model() -> mujoco.MjModel:
    return load_model('flat')


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> set[str]:
    return {mujoco.mj_id2name(model, obj, i) for i in range(count)}


def test_design_names_exist(model) -> None:
    obj = mujoco.mjtObj
    bodies = {'torso'} | {f'{leg}_{p}' for leg in c.LEG_NAMES for p in ('coxa', 'femur', 'tibia')}
    assert bodies <= _names(model, obj.mjOBJ_BODY, model.nbody)
    assert set(c.JOINT_NAMES) | {'root'} <= _names(model, obj.mjOBJ_JOINT, model.njnt)
    assert {'imu_link', 'base_link'} | {f'{leg}_foot' for leg in c.LEG_NAMES} <= _names(
        model, obj.mjOBJ_SITE, model.nsite)
    assert {f'{leg}_foot_geom' for leg in c.LEG_NAMES} <= _names(model, obj.mjOBJ_GEOM,
                                                                 model.ngeom)
    assert set(c.JOINT_NAMES) == _names(model, obj.mjOBJ_ACTUATOR, model.nu)
    touch = {f'{leg}_foot_touch' for leg in c.LEG_NAMES}
    sensors = {'imu_quat', 'imu_gyro', 'imu_accel'} | touch
    assert sensors <= _names(model, obj.mjOBJ_SENSOR, model.nsensor)
    assert 'track' in _names(model, obj.mjOBJ_CAMERA, model.ncam)
    assert model.opt.timestep == 0.005
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_model_ids_follow_joint_names_order(model) -> None:
    ids = ModelIds.from_model(model)
    for i, name in enumerate(c.JOINT_NAMES):
        joint = model.joint(name)
        assert ids.qpos_adr[i] == joint.qposadr[0]
        assert ids.dof_adr[i] == joint.dofadr[0]
        assert model.actuator(int(ids.actuator[i])).name == name
        assert model.actuator_trnid[ids.actuator[i], 0] == joint.id
    for i, leg in enumerate(c.LEG_NAMES):
        assert model.site(int(ids.foot_site[i])).name == f'{leg}_foot'
        assert model.geom(int(ids.foot_geom[i])).name == f'{leg}_foot_geom'
    assert model.body(ids.torso_body).name == 'torso'
    assert model.site(ids.imu_site).name == 'imu_link'
    assert ids.root_qpos_adr == model.joint('root').qposadr[0]
    assert ids.root_dof_adr == model.joint('root').dofadr[0]
    assert ids.imu_quat_adr == model.sensor('imu_quat').adr[0]
    assert ids.imu_gyro_adr == model.sensor('imu_gyro').adr[0]
    assert ids.imu_accel_adr == model.sensor('imu_accel').adr[0]
    with pytest.raises(ValueError, match='read-only'):
        ids.qpos_adr[0] = 0  # shared between callers, so frozen like the dataclass


def test_model_ids_geom_groups(model) -> None:
    ids = ModelIds.from_model(model)
    torso = model.body('torso').id
    assert len(ids.torso_geoms) >= 1
    assert all(model.geom_bodyid[g] == torso for g in ids.torso_geoms)
    assert not set(ids.leg_link_geoms) & set(ids.foot_geom)
    leg_bodies = {model.body(f'{leg}_{p}').id for leg in c.LEG_NAMES
                  for p in ('coxa', 'femur', 'tibia')}
    assert {int(model.geom_bodyid[g]) for g in ids.leg_link_geoms} == leg_bodies
    assert [model.geom(int(g)).name for g in ids.floor_geoms] == ['floor']
    robot_only = ModelIds.from_model(load_model('robot'))
    assert robot_only.floor_geoms.size == 0


def test_collision_filter_robot_against_terrain_only(model) -> None:
    """No robot geom pair can collide; every robot collision geom can hit the floor."""
    ids = ModelIds.from_model(model)
    robot = np.concatenate([ids.torso_geoms, ids.leg_link_geoms, ids.foot_geom])

    def can_collide(a: int, b: int) -> bool:
        return bool((model.geom_contype[a] & model.geom_conaffinity[b])
                    or (model.geom_contype[b] & model.geom_conaffinity[a]))

    floor = int(ids.floor_geoms[0])
    assert all(can_collide(int(g), floor) for g in robot)
    for g in range(model.ngeom):
        for h in range(g + 1, model.ngeom):
            if model.geom_bodyid[g] != 0 and model.geom_bodyid[h] != 0:
                assert not can_collide(g, h), (model.geom(g).name, model.geom(h).name)


@pytest.mark.parametrize('scene', SCENES)
def test_model_ids_resolve_in_every_scene(scene) -> None:
    ids = ModelIds.from_model(load_model(scene))
    assert ids.floor_geoms.size >= 1


def test_actuators_are_torque_motors_with_stall_limits(model) -> None:
    for name in c.JOINT_NAMES:
        act = model.actuator(name)
        assert act.ctrllimited[0] == 1
        np.testing.assert_allclose(act.ctrlrange, [-c.SERVO_STALL_TORQUE, c.SERVO_STALL_TORQUE])
        assert act.gear[0] == 1.0
        assert act.biastype[0] == mujoco.mjtBias.mjBIAS_NONE  # no position feedback
        joint = model.joint(name)
        kind = name.split('_', 1)[1]
        np.testing.assert_allclose(joint.range, c.JOINT_KIND_LIMITS[kind])
        assert joint.armature[0] == c.SERVO_ARMATURE
        assert joint.damping[0] == c.SERVO_DAMPING
        assert joint.frictionloss[0] == c.SERVO_FRICTIONLOSS


def test_home_keyframe(model) -> None:
    qpos = home_qpos(model)
    ids = ModelIds.from_model(model)
    assert qpos[ids.root_qpos_adr + 2] == pytest.approx(c.HOME_TORSO_HEIGHT)
    np.testing.assert_array_equal(qpos[ids.root_qpos_adr + 3:ids.root_qpos_adr + 7],
                                  [1, 0, 0, 0])
    np.testing.assert_allclose(qpos[ids.qpos_adr], c.DEFAULT_JOINT_POS)
    np.testing.assert_array_equal(model.key('home').ctrl, np.zeros(c.NUM_JOINTS))


def _spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(mjcf_path('robot')))


def test_model_ids_names_the_missing_actuator() -> None:
    spec = _spec()
    spec.actuator('rm_elbow').name = 'rm_knee'
    with pytest.raises(ModelContractError, match="actuator named 'rm_elbow'"):
        ModelIds.from_model(spec.compile())


def test_model_ids_rejects_actuator_on_wrong_joint() -> None:
    spec = _spec()
    spec.actuator('lf_base').target = 'lf_elbow'
    with pytest.raises(ModelContractError, match="'lf_base' does not drive"):
        ModelIds.from_model(spec.compile())


def test_model_ids_rejects_wrong_sensor_kind() -> None:
    spec = _spec()
    spec.delete(spec.sensor('imu_gyro'))
    spec.add_sensor(name='imu_gyro', type=mujoco.mjtSensor.mjSENS_VELOCIMETER,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname='imu_link')
    with pytest.raises(ModelContractError, match="sensor 'imu_gyro'"):
        ModelIds.from_model(spec.compile())


def test_home_qpos_without_keyframe() -> None:
    spec = _spec()
    spec.delete(spec.key('home'))
    with pytest.raises(ModelContractError, match="keyframe 'home'"):
        home_qpos(spec.compile())
