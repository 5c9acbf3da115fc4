"""SimCore against the real MuJoCo model: commands, PD, watchdog, read-out, latency, reset."""

import math

import mujoco
import numpy as np
import pytest

from hexapod_description import model as hexmodel
from hexapod_description.constants import (DEFAULT_JOINT_POS, HOME_TORSO_HEIGHT, JOINT_INDEX,
                                           JOINT_LOWER, JOINT_NAMES, JOINT_UPPER, NUM_JOINTS,
                                           TORQUE_LIMIT, VELOCITY_LIMIT)
from hexapod_sim_bridge.sensors import SensorConfig
from hexapod_sim_bridge.sim_core import ControlState, ModelLoadError, SimConfig, SimCore


@pytest.fixture(scope='module')
def flat_model():
    return hexmodel.load_model('flat')


def make_core(model, **kw) -> SimCore:
    sensors = kw.pop('sensors', SensorConfig())
    return SimCore(SimConfig(sensors=sensors, **kw), model=model)


def run(core: SimCore, periods: int) -> None:
    for _ in range(periods):
        core.step_control_period()


def test_ids_are_looked_up_by_name(flat_model):
    core = make_core(flat_model)
    for i, name in enumerate(JOINT_NAMES):
        assert core.ids.qpos_adr[i] == flat_model.joint(name).qposadr[0]
        assert core.ids.dof_adr[i] == flat_model.joint(name).dofadr[0]
        assert flat_model.actuator(int(core.ids.actuator[i])).name == name
    assert core.ids.imu_site == flat_model.site('imu_link').id


def test_readings_are_in_joint_names_order(flat_model):
    core = make_core(flat_model)
    run(core, 10)
    reading = core.joint_reading()
    for name, i in JOINT_INDEX.items():
        assert reading.position[i] == core.data.qpos[flat_model.joint(name).qposadr[0]]
        assert reading.velocity[i] == core.data.qvel[flat_model.joint(name).dofadr[0]]


def test_substeps_follow_the_control_period_and_the_model_timestep(flat_model):
    core = make_core(flat_model)
    assert core.substeps == round(0.02 / flat_model.opt.timestep)
    run(core, 3)
    assert core.time == pytest.approx(3 * 0.02)
    assert core.steps == 3
    with pytest.raises(ValueError, match='multiple of the physics timestep'):
        make_core(flat_model, control_period=1.5 * flat_model.opt.timestep)


def test_effort_is_held_over_the_period_and_clipped_to_the_torque_limit(flat_model):
    core = make_core(flat_model, torque_speed_envelope=False)
    tau = np.linspace(-10.0, 10.0, NUM_JOINTS)
    applied = core.apply_effort(tau)
    np.testing.assert_allclose(applied, np.clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT))
    assert np.max(np.abs(applied)) == pytest.approx(TORQUE_LIMIT.max())
    core.step_control_period()
    assert core.state is ControlState.EFFORT
    np.testing.assert_allclose(core.applied_torque, applied)
    np.testing.assert_allclose(core.data.qfrc_actuator[core.ids.dof_adr], applied, atol=1e-9)
    np.testing.assert_allclose(core.joint_reading().effort, applied)


def test_effort_moves_a_joint_in_the_commanded_direction(flat_model):
    lifted = []
    for sign in (1.0, -1.0):
        core = make_core(flat_model)
        core.data.qpos[core.ids.root_qpos_adr + 2] = 1.0  # in the air: no ground reaction
        tau = np.zeros(NUM_JOINTS)
        tau[JOINT_INDEX['lf_elbow']] = sign * 1.0
        core.apply_effort(tau)
        run(core, 2)
        lifted.append(core.joint_reading().velocity[JOINT_INDEX['lf_elbow']])
    assert lifted[0] > 0.1 and lifted[1] < -0.1


@pytest.mark.parametrize('envelope', [True, False])
def test_torque_speed_envelope_limits_torque_at_speed(flat_model, envelope):
    core = make_core(flat_model, torque_speed_envelope=envelope)
    core.data.qpos[core.ids.root_qpos_adr + 2] = 1.0
    i = JOINT_INDEX['lf_elbow']
    core.data.qvel[core.ids.dof_adr[i]] = 0.8 * VELOCITY_LIMIT[i]
    tau = np.zeros(NUM_JOINTS)
    tau[i] = TORQUE_LIMIT[i]
    core.apply_effort(tau)
    core.step_control_period()
    assert core.data.qvel[core.ids.dof_adr[i]] > 0.5 * VELOCITY_LIMIT[i]
    if envelope:  # hi = stall * (1 - qd / w0) < stall / 2 while qd > w0 / 2
        assert 0.0 <= core.applied_torque[i] < 0.5 * TORQUE_LIMIT[i]
    else:
        assert core.applied_torque[i] == pytest.approx(TORQUE_LIMIT[i])


def test_position_pd_holds_the_home_pose(flat_model):
    core = make_core(flat_model, hold_home_until_command=False)
    core.apply_position(DEFAULT_JOINT_POS)
    for _ in range(50):  # keep commanding, as rtmg_node does at 50 Hz
        core.apply_position(DEFAULT_JOINT_POS)
        core.step_control_period()
    assert core.state is ControlState.POSITION
    assert np.max(np.abs(core.joint_reading().position - DEFAULT_JOINT_POS)) < 0.05
    assert core.ground_truth().position[2] == pytest.approx(HOME_TORSO_HEIGHT, abs=0.02)
    assert np.max(np.abs(core.applied_torque)) < TORQUE_LIMIT.max()


def test_position_pd_tracks_a_target_and_clips_it_to_the_joint_limits(flat_model):
    core = make_core(flat_model)
    core.data.qpos[core.ids.root_qpos_adr + 2] = 1.0
    target = DEFAULT_JOINT_POS.copy()
    target[JOINT_INDEX['lf_base']] = 0.3
    target[JOINT_INDEX['rf_base']] = 5.0  # beyond the stop
    q, qd = core.apply_position(target, np.full(NUM_JOINTS, 100.0))
    assert q[JOINT_INDEX['rf_base']] == JOINT_UPPER[JOINT_INDEX['rf_base']]
    assert np.all(q <= JOINT_UPPER) and np.all(q >= JOINT_LOWER)
    assert np.all(np.abs(qd) < 100.0)
    core.apply_position(target)
    for _ in range(25):
        core.apply_position(target)
        core.step_control_period()
    assert core.joint_reading().position[JOINT_INDEX['lf_base']] == pytest.approx(0.3, abs=0.03)


def test_hold_before_the_first_command_and_off_when_configured(flat_model):
    assert make_core(flat_model).state is ControlState.HOLD
    core = make_core(flat_model, hold_home_until_command=False)
    assert core.state is ControlState.OFF
    run(core, 5)
    np.testing.assert_array_equal(core.applied_torque, np.zeros(NUM_JOINTS))


def test_watchdog_damps_then_turns_torque_off(flat_model):
    core = make_core(flat_model, command_timeout_periods=3, damping_periods=4)
    core.apply_effort(np.full(NUM_JOINTS, 0.5))
    states = []
    torques = []
    for _ in range(10):
        core.step_control_period()
        states.append(core.state)
        torques.append(core.applied_torque)
    assert states[:3] == [ControlState.EFFORT] * 3
    assert states[3:7] == [ControlState.DAMPING] * 4
    assert states[7:] == [ControlState.OFF] * 3
    assert np.any(np.abs(torques[3]) > 0.0)
    qd = core.data.qvel[core.ids.dof_adr]
    np.testing.assert_array_equal(torques[-1], np.zeros(NUM_JOINTS))
    assert np.all(np.isfinite(qd))
    core.apply_effort(np.zeros(NUM_JOINTS))  # a new command re-arms it
    assert core.state is ControlState.EFFORT and core.periods_since_command == 0


def test_damping_torque_opposes_the_joint_velocity(flat_model):
    core = make_core(flat_model, command_timeout_periods=1, damping_periods=50,
                     torque_speed_envelope=False)
    core.data.qpos[core.ids.root_qpos_adr + 2] = 1.0
    core.data.qvel[core.ids.dof_adr] = 2.0
    core.apply_effort(np.zeros(NUM_JOINTS))
    run(core, 2)
    assert core.state is ControlState.DAMPING
    qd = core.data.qvel[core.ids.dof_adr]
    moving = np.abs(qd) > 0.1
    assert moving.any()
    assert np.all(np.sign(core.applied_torque[moving]) == -np.sign(qd[moving]))


def test_non_finite_or_misshaped_commands_raise(flat_model):
    core = make_core(flat_model)
    with pytest.raises(ValueError, match='non-finite'):
        core.apply_effort(np.full(NUM_JOINTS, math.nan))
    with pytest.raises(ValueError, match='shape'):
        core.apply_position(np.zeros(5))
    assert core.state is ControlState.HOLD


def test_imu_at_rest_reads_plus_g_up_and_level_orientation(flat_model):
    core = make_core(flat_model)
    run(core, 50)
    imu = core.imu_reading()
    g = float(np.linalg.norm(flat_model.opt.gravity))
    np.testing.assert_allclose(imu.linear_acceleration, [0.0, 0.0, g], atol=0.05)
    np.testing.assert_allclose(imu.angular_velocity, np.zeros(3), atol=0.01)
    assert abs(imu.orientation[0]) > 0.999
    assert np.linalg.norm(imu.orientation) == pytest.approx(1.0)


def test_imu_orientation_follows_the_torso_quaternion(flat_model):
    core = make_core(flat_model)
    a = core.ids.root_qpos_adr
    yaw, roll = 0.7, 0.3
    q_yaw = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    q_roll = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    mujoco.mju_mulQuat(core.data.qpos[a + 3:a + 7], np.array(q_yaw), np.array(q_roll))
    core.data.qpos[a + 2] = 1.0
    core.step_control_period()
    truth = core.ground_truth().orientation
    assert abs(truth[3]) > 0.2  # the yaw is still there after one period of free fall
    np.testing.assert_allclose(core.imu_reading().orientation, truth * np.sign(truth[0]),
                               atol=1e-9)


@pytest.mark.parametrize('latency', [1, 3])
def test_latency_delays_readings_by_whole_periods(flat_model, latency):
    direct = make_core(flat_model)
    lagging = SensorConfig(joint_latency_periods=latency, imu_latency_periods=latency)
    delayed = make_core(flat_model, sensors=lagging)
    tau = 0.3 * np.sin(np.arange(NUM_JOINTS))
    direct_log, delayed_log = [], []
    for _ in range(8):
        for core, log in ((direct, direct_log), (delayed, delayed_log)):
            core.apply_effort(tau)
            core.step_control_period()
            log.append(np.concatenate([core.joint_reading().position,
                                       core.imu_reading().angular_velocity]))
    for k in range(latency, 8):
        np.testing.assert_array_equal(delayed_log[k], direct_log[k - latency])
    assert not np.array_equal(delayed_log[latency], direct_log[latency])


def test_sensor_noise_is_seeded_and_reproducible(flat_model):
    noisy = SensorConfig(seed=5, joint_position_noise=0.01, gyro_noise=0.01, accel_bias=0.1)

    def trace(sensors):
        core = make_core(flat_model, sensors=sensors)
        run(core, 5)
        return np.concatenate([core.joint_reading().position,
                               core.imu_reading().linear_acceleration])

    np.testing.assert_array_equal(trace(noisy), trace(noisy))
    assert not np.array_equal(trace(noisy), trace(SensorConfig()))


def test_ground_truth_world_and_body_velocities_agree(flat_model):
    core = make_core(flat_model)
    a, v = core.ids.root_qpos_adr, core.ids.root_dof_adr
    yaw = math.pi / 2
    core.data.qpos[a + 3:a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    core.data.qpos[a + 2] = 1.0
    core.data.qvel[v:v + 3] = [1.0, 0.0, 0.0]
    core.data.qvel[v + 3:v + 6] = [0.0, 0.0, 0.5]
    truth = core.ground_truth()
    np.testing.assert_allclose(truth.linear_velocity_body, [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(truth.angular_velocity_world, [0.0, 0.0, 0.5], atol=1e-12)
    assert truth.position[2] == 1.0


def test_reset_returns_home_and_keeps_time_monotonic(flat_model):
    core = make_core(flat_model)
    core.apply_effort(np.full(NUM_JOINTS, 1.0))
    run(core, 20)
    moved = core.joint_reading().position
    t_before = core.time
    core.reset()
    assert core.time == pytest.approx(t_before)
    assert core.state is ControlState.HOLD
    np.testing.assert_allclose(core.joint_reading().position, DEFAULT_JOINT_POS, atol=1e-9)
    assert not np.allclose(moved, DEFAULT_JOINT_POS, atol=1e-3)
    np.testing.assert_allclose(core.ground_truth().position,
                               hexmodel.home_qpos(flat_model)[:3], atol=1e-9)
    run(core, 1)
    assert core.time > t_before


def test_divergence_resets_home_and_is_counted(flat_model, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    core = make_core(flat_model)
    run(core, 3)
    core.apply_effort(np.zeros(NUM_JOINTS))
    core.data.qvel[core.ids.dof_adr[0]] = 1e12  # beyond MuJoCo's mjMAXVAL
    t_before = core.time
    core.step_control_period()
    assert core.divergences == 1
    assert core.time > t_before
    assert core.state is ControlState.HOLD
    np.testing.assert_allclose(core.joint_reading().position, DEFAULT_JOINT_POS, atol=1e-9)
    np.testing.assert_allclose(core.ground_truth().position,
                               hexmodel.home_qpos(flat_model)[:3], atol=1e-9)
    run(core, 2)
    assert core.divergences == 1 and np.all(np.isfinite(core.data.qpos))
    assert 'QVEL' in (tmp_path / 'MUJOCO_LOG.TXT').read_text()


def test_scene_by_name_and_by_path():
    core = SimCore(SimConfig(scene=str(hexmodel.mjcf_path('flat'))))
    assert core.model.nu == NUM_JOINTS
    with pytest.raises(ModelLoadError, match='neither one of'):
        SimCore(SimConfig(scene='moon'))
    with pytest.raises(ModelLoadError, match='does not exist'):
        SimCore(SimConfig(scene='/nonexistent/scene.xml'))


def test_model_without_the_needed_names_is_refused(tmp_path):
    path = tmp_path / 'empty.xml'
    path.write_text('<mujoco><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>')
    with pytest.raises(ModelLoadError, match='lacks a name'):
        SimCore(SimConfig(scene=str(path)))


@pytest.mark.parametrize('kw, match', [
    (dict(kp=-1.0), 'kp'), (dict(control_period=0.0), 'control_period'),
    (dict(command_timeout_periods=0), 'command_timeout_periods'), (dict(scene=''), 'scene'),
    (dict(kd=math.inf), 'kd'),
])
def test_bad_config_is_refused_with_its_name(kw, match):
    with pytest.raises(ValueError, match=match):
        SimConfig(**kw)


def test_rough_scene_loads_with_its_height_and_seed():
    core = SimCore(SimConfig(scene='rough', rough_height=0.02, terrain_seed=3))
    run(core, 5)
    assert np.all(np.isfinite(core.joint_reading().position))
