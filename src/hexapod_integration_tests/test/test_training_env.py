"""The batch environment: no NaN, DecAP at physics rate, the shared observation, smoke run."""

import dataclasses
import json
import pathlib
import shutil

import mujoco
import numpy as np
import pytest

from hexapod_description.constants import NUM_JOINTS, SERVO_STALL_TORQUE
from hexapod_policy.contract import PolicyContract
from hexapod_policy.observation import OBS_DIM, build_observation
from hexapod_policy.runner import PolicyRunner
from hexapod_rtmg.params import RtmgParams
from training.config import EnvConfig, RewardConfig, TerrainConfig, default_config
from training.env import HexapodBatchEnv

SMALL = dataclasses.replace(EnvConfig(), num_envs=6, episode_s=1.0)


@pytest.mark.parametrize('kind', ['flat', 'rough', 'mixed'])
def test_reset_and_step_produce_no_nan(kind: str) -> None:
    cfg = dataclasses.replace(SMALL, terrain=TerrainConfig(kind=kind, curriculum_levels=2))
    env = HexapodBatchEnv(cfg, RewardConfig(), seed=3)
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(80):  # 1.6 s: every robot times out or falls at least once
        obs, rew, done, extras = env.step(rng.normal(0, 2.0, (cfg.num_envs, NUM_JOINTS)))
        assert obs.shape == (cfg.num_envs, OBS_DIM) and np.isfinite(obs).all()
        assert np.isfinite(rew).all()
        dones += int(done.sum())
    assert dones >= cfg.num_envs
    assert all(np.isfinite(v) for v in extras['log'].values())


def test_decap_prior_is_a_pd_at_physics_rate_clipped_to_the_limit() -> None:
    env = HexapodBatchEnv(SMALL, RewardConfig(), seed=0)
    model, ids = env.model, env.ids
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.3, 0.3, NUM_JOINTS)
    qd = rng.uniform(-2, 2, NUM_JOINTS)
    q_ref = rng.uniform(-0.3, 0.3, NUM_JOINTS)
    qd_ref = rng.uniform(-2, 2, NUM_JOINTS)
    tau = rng.uniform(-1, 1, NUM_JOINTS)
    decay, kp, kd = 0.7, env.cfg.decap.kp, env.cfg.decap.kd
    data.qpos[ids.qpos_adr] = q
    data.qvel[ids.dof_adr] = qd
    # The same parametrisation as HexapodBatchEnv.step writes into ctrl and biasprm.
    data.ctrl[ids.actuator] = tau + decay * (kp * q_ref + kd * qd_ref)
    model.actuator_biasprm[ids.actuator, 1] = -decay * kp
    model.actuator_biasprm[ids.actuator, 2] = -decay * kd
    mujoco.mj_forward(model, data)
    want = np.clip(tau + decay * (kp * (q_ref - q) + kd * (qd_ref - qd)),
                   -SERVO_STALL_TORQUE, SERVO_STALL_TORQUE)
    np.testing.assert_allclose(data.actuator_force[ids.actuator], want, atol=1e-9)


def test_training_observation_is_the_policy_node_module() -> None:
    cfg = dataclasses.replace(SMALL, randomization=dataclasses.replace(
        SMALL.randomization, obs_noise_level=0.0))
    env = HexapodBatchEnv(cfg, RewardConfig(), seed=5)
    for _ in range(10):
        obs, *_ = env.step(np.zeros((cfg.num_envs, NUM_JOINTS)))
    sd = env.sensordata
    ids = env.ids
    q, qd = env.qpos[:, ids.qpos_adr], env.qvel[:, ids.dof_adr]
    want = build_observation(sd[:, ids.imu_gyro_adr:ids.imu_gyro_adr + 3],
                             sd[:, ids.imu_quat_adr:ids.imu_quat_adr + 4], env.command, q, qd,
                             env.prev_torque, env.rtmg.phase)
    np.testing.assert_array_equal(obs, want)


def test_smoke_training_of_every_stage_exports_a_policy_the_node_accepts(
        tmp_path: pathlib.Path) -> None:
    pytest.importorskip('torch')  # training.train exports with torch
    from training.train import main

    assert main(['--smoke', '--run-dir', str(tmp_path)]) == 0
    assert [s.name for s in default_config().stages] == ['stage1', 'stage2', 'stage3']
    for stage in ('stage1', 'stage2', 'stage3'):
        summary = json.loads((tmp_path / stage / 'summary.json').read_text())
        assert summary['iterations'] == default_config(smoke=True).stages[0].ppo.max_iterations
        assert summary['export_max_abs_error'] <= 1e-5
    assert (tmp_path / 'reward_stage1.png').is_file()
    # The soup: stage 3 again with each further seed from stage 2's weights, then the mean.
    smoke = default_config(smoke=True)
    assert smoke.soup_seeds == default_config().soup_seeds == (2,)
    seeded = tmp_path / 'stage3_seed2'
    assert json.loads((seeded / 'summary.json').read_text())['iterations'] == \
        smoke.stages[-1].ppo.max_iterations
    assert (tmp_path / 'reward_stage3_seed2.png').is_file()
    import onnx
    from onnx import numpy_helper

    def weights(path: pathlib.Path) -> dict[str, np.ndarray]:
        return {i.name: numpy_helper.to_array(i) for i in onnx.load(str(path)).graph.initializer}
    first, second = weights(tmp_path / 'stage3' / 'policy.onnx'), weights(seeded / 'policy.onnx')
    soup = weights(tmp_path / 'soup' / 'policy.onnx')
    floats = [k for k, v in first.items() if v.dtype.kind == 'f' and v.size > 1]
    assert any(not np.array_equal(first[k], second[k]) for k in floats)  # another seed
    for k in floats:
        np.testing.assert_allclose(soup[k], (first[k] + second[k]) / 2, rtol=1e-6, atol=1e-7)
    calibrated = tmp_path / 'calibration' / 'policy.onnx'
    for path in (tmp_path / 'stage3' / 'policy.onnx', calibrated):
        runner = PolicyRunner(path, PolicyContract.build(gait_period=RtmgParams().gait_period))
        runner.obs[:] = 0.1
        assert runner.run().value == 'ok'

    def meta_of(path: pathlib.Path) -> dict[str, str]:
        return {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    meta = meta_of(calibrated)
    assert 'training.command_map' in meta and meta['hexapod.obs_layout_version']
    assert meta['training.seed'] == '1+2'
    assert meta_of(seeded / 'policy.onnx')['training.seed'] == '2'
    # the operator is held to the range the map was fitted over, inside the trained one
    trained = json.loads(meta_of(tmp_path / 'stage3' / 'policy.onnx')['hexapod.command_limit'])
    smoke_map = default_config(smoke=True).calibration
    assert json.loads(meta['hexapod.command_limit']) == pytest.approx({
        'vx': min(trained['vx'], max(smoke_map.vx_levels)),
        'vy': min(trained['vy'], max(smoke_map.vy_levels)),
        'wz': min(trained['wz'], max(smoke_map.wz_levels))})
    assert json.loads(meta['hexapod.command_limit']) != trained
    # the file is the soup's network behind its map, nothing else
    from training.calibrate import CommandMap, with_map
    from training.export import contract_for
    from training.tracking import onnx_policy
    cmap = CommandMap.from_json(meta['training.command_map'])
    contract = contract_for(default_config(smoke=True).stages[-1].env)
    obs = np.random.default_rng(0).normal(0.0, 1.0, (64, OBS_DIM)).astype(np.float32)
    np.testing.assert_allclose(
        onnx_policy(calibrated, contract)(obs),
        with_map(onnx_policy(tmp_path / 'soup' / 'policy.onnx', contract), cmap)(obs),
        atol=1e-4)
    fitted = calibrated.stat().st_mtime_ns
    # Resuming a finished run trains nothing more and keeps the files.
    assert main(['--smoke', '--run-dir', str(tmp_path)]) == 0
    assert calibrated.stat().st_mtime_ns == fitted
    # A soup whose further seed was never trained names what is missing.
    from training.train import final_network
    shutil.rmtree(seeded)
    with pytest.raises(FileNotFoundError, match='stage3_seed2.*--stages stage3'):
        final_network(smoke, tmp_path)


def test_a_stage_whose_config_changed_is_neither_skipped_nor_resumed(tmp_path) -> None:
    pytest.importorskip('torch')  # training.train exports with torch
    from training.train import StageConfigMismatch, check_stage_config, main

    stage = default_config(smoke=True).stages[1]
    check_stage_config(stage, tmp_path / 'stage2')  # first time: recorded
    check_stage_config(stage, tmp_path / 'stage2')  # unchanged: fine
    changed = dataclasses.replace(stage, ppo=dataclasses.replace(stage.ppo, max_iterations=7))
    with pytest.raises(StageConfigMismatch, match=r'ppo\.max_iterations.*--restart stage2'):
        check_stage_config(changed, tmp_path / 'stage2')
    # An option the code gained after the stage was trained is no change at its default,
    # and is one at any other value.
    recorded = tmp_path / 'stage2' / 'stage_config.json'
    tree = json.loads(recorded.read_text())
    del tree['env']['commands']['small_command_prob']
    recorded.write_text(json.dumps(tree))
    check_stage_config(stage, tmp_path / 'stage2')
    smaller = dataclasses.replace(stage, env=dataclasses.replace(stage.env, commands=(
        dataclasses.replace(stage.env.commands, small_command_prob=0.5))))
    with pytest.raises(StageConfigMismatch, match='small_command_prob'):
        check_stage_config(smaller, tmp_path / 'stage2')
    # --restart discards the named stage and the ones after it, keeps the earlier.
    (tmp_path / 'stage1').mkdir()
    (tmp_path / 'stage1' / 'keep').write_text('x')
    for later in ('stage3_seed2', 'stage3_seed5', 'soup'):  # fine-tunes of what is discarded
        (tmp_path / later).mkdir()
    with pytest.raises(SystemExit):  # no such stage: nothing is discarded
        main(['--smoke', '--run-dir', str(tmp_path), '--restart', 'stage9'])
    assert (tmp_path / 'stage2' / 'stage_config.json').exists()
    assert main(['--smoke', '--run-dir', str(tmp_path), '--restart', 'stage2',
                 '--stages', 'stage1']) == 0
    assert not (tmp_path / 'stage2').exists()
    assert not any((tmp_path / n).exists() for n in ('stage3_seed2', 'stage3_seed5', 'soup'))
    assert (tmp_path / 'stage1' / 'keep').exists() and (tmp_path / 'stage1' / 'final.pt').exists()


def test_the_env_counts_its_physics_time_for_the_in_run_ceiling() -> None:
    env = HexapodBatchEnv(SMALL, RewardConfig(), seed=0)
    before = env.physics_s
    for _ in range(5):
        env.step(np.zeros((SMALL.num_envs, NUM_JOINTS)))
    assert env.physics_s > before


@pytest.mark.parametrize('columns, share, stairs', [
    (4, 0.5, [1, 3]), (4, 0.75, [1, 2, 3]), (4, 0.25, [3]), (4, 0.0, []),
    (6, 4 / 6, [1, 2, 4, 5]), (6, 0.5, [1, 3, 5]), (1, 1.0, [0])])
def test_the_stair_share_picks_evenly_spread_stair_columns(columns: int, share: float,
                                                           stairs: list) -> None:
    """``stair_share`` of each level's ``columns`` carry stair boxes, and only those."""
    from training.terrain import build_terrain

    terrain = build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2, columns=columns,
                                          stair_share=share))
    names = [mujoco.mj_id2name(terrain.model, mujoco.mjtObj.mjOBJ_GEOM, g)
             for g in range(terrain.model.ngeom)]
    picked = sorted({int(n.split('_')[2]) for n in names if n and n.startswith('stairs_1_')})
    assert picked == stairs and terrain.columns == columns
    assert terrain.elevation.shape[1] == columns * terrain.elevation.shape[0] // 2


def test_six_columns_give_three_climbing_one_descending_and_two_rough_tiles() -> None:
    """The stage-3 mix that four columns cannot hold: the descent is the last stair tile."""
    from training.terrain import build_terrain

    terrain = build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2, columns=6,
                                          stair_share=4 / 6, descent_share=0.25))
    assert terrain.landing.shape == (2, 6)
    assert [c for c in range(6) if terrain.landing[1, c] > 0] == [5]
    assert terrain.landing[0].max() == 0.0  # level 0 has no rise


def test_robots_on_climbing_tiles_get_the_courses_command_at_its_probability() -> None:
    """``climb_course_prob`` 1: every robot on a climbing tile walks forward at the course's
    speed with at most a steering yaw rate; those on rough and descending tiles keep the
    full draw (backward, sideways, fast turns among them)."""
    from training.config import CommandConfig

    terrain = TerrainConfig(kind='mixed', curriculum_levels=2, columns=6,
                            stair_share=4 / 6, descent_share=0.25)  # climbing: 1, 2, 4
    commands = dataclasses.replace(CommandConfig(), climb_course_prob=1.0, standing_prob=0.0)
    env = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=64, terrain=terrain,
                                              commands=commands), RewardConfig(), seed=3)
    assert env.terrain.climbing.tolist() == [False, True, True, False, True, False]
    on = env.terrain.climbing[env.column]
    assert on.any() and (~on).any()
    cmd = env.command
    assert np.all((cmd[on, 0] >= 0.12) & (cmd[on, 0] <= 0.2))
    assert np.all(cmd[on, 1] == 0.0) and np.all(np.abs(cmd[on, 2]) <= 0.1)
    off = cmd[~on]
    assert (off[:, 0] < 0.0).any() and (np.abs(off[:, 1]) > 0.0).all()
    assert (np.abs(off[:, 2]) > 0.1).any()


def test_a_terrain_without_columns_is_refused() -> None:
    from training.terrain import build_terrain

    with pytest.raises(ValueError, match='columns'):
        build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2, columns=0))


@pytest.mark.parametrize('field', ['stair_share', 'descent_share'])
@pytest.mark.parametrize('share', [-0.1, 1.5])
def test_a_share_outside_zero_to_one_is_refused(field: str, share: float) -> None:
    from training.terrain import build_terrain

    with pytest.raises(ValueError, match=field):
        build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2, **{field: share}))


@pytest.mark.parametrize('rise', [(-0.01, 0.04), (0.05, 0.03)])
def test_a_stair_rise_below_zero_or_falling_with_the_level_is_refused(rise) -> None:
    from training.terrain import build_terrain

    with pytest.raises(ValueError, match='stair_rise'):
        build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2, stair_rise=rise))


def test_training_stairs_are_boxes_with_vertical_risers_at_the_logged_heights() -> None:
    """Stair tiles are box geoms, as the evaluation courses are (a heightfield riser is a
    5 cm ramp); the elevation grid that the height reward reads agrees with them."""
    from training.terrain import STAIR_LANDING, STAIR_TREAD, build_terrain

    rise = 0.045  # the hardest level's rise, not the default's
    terrain = build_terrain(TerrainConfig(kind='mixed', curriculum_levels=2,
                                          stair_rise=(0.01, rise)))
    model = terrain.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    center = terrain.tile_center(np.array([1]), np.array([1]))[0]  # hardest level, stairs

    def ray_height(x: float) -> tuple[float, str]:
        geom = np.array([-1], dtype=np.int32)
        dist = mujoco.mj_ray(model, data, np.array([center[0] + x, center[1] + 0.1, 2.0]),
                             np.array([0.0, 0.0, -1.0]), np.array([1, 0, 0, 0, 0, 0], np.uint8),
                             1, -1, geom)
        return 2.0 - dist, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(geom[0]))

    riser = STAIR_LANDING + STAIR_TREAD  # between step 1 and step 2
    below, name_below = ray_height(riser - 0.005)
    above, name_above = ray_height(riser + 0.005)
    assert name_below.startswith('stairs_') and name_above.startswith('stairs_')
    # a full rise within 1 cm of x: vertical, not a ramp
    assert below == pytest.approx(rise, abs=1e-6)
    assert above == pytest.approx(2 * rise, abs=1e-6)
    for x in (0.0, 0.3, 0.74, 1.3, 2.14, 3.02):  # mid-tread: the logged height is the box's
        expected = terrain.ground_height(center[None] + np.array([[x, 0.1]]))[0]
        assert ray_height(x)[0] == pytest.approx(expected, abs=1e-6), x
    # the landing is the flat heightfield at z = 0
    assert ray_height(0.0) == (pytest.approx(0.0, abs=1e-6), 'terrain')


def test_descent_tiles_stand_their_landing_on_top_and_spawn_their_robots_there() -> None:
    """``descent_share`` of the stair tiles fall outward from a raised landing (a box, so
    the physics has it), one rise per tread down to z = 0 at the edge; the robots of such
    a tile start on its landing, the others where they always did."""
    from training.terrain import STAIR_LANDING, STAIR_STEPS, STAIR_TREAD, build_terrain

    config = TerrainConfig(kind='mixed', curriculum_levels=2, stair_share=0.5,
                           descent_share=0.5)  # stair columns 1 and 3: 3 descends
    terrain = build_terrain(config)
    rise = config.stair_rise[1]
    top = STAIR_STEPS * rise
    assert terrain.landing.tolist() == [[0.0] * 4, [0.0, 0.0, 0.0, top]]
    data = mujoco.MjData(terrain.model)
    mujoco.mj_forward(terrain.model, data)
    for column, at_centre in ((3, top), (1, 0.0)):
        center = terrain.tile_center(np.array([1]), np.array([column]))[0]
        dist = mujoco.mj_ray(terrain.model, data, np.array([center[0], center[1], 2.0]),
                             np.array([0.0, 0.0, -1.0]), np.array([1, 0, 0, 0, 0, 0], np.uint8),
                             1, -1, np.array([-1], dtype=np.int32))
        assert 2.0 - dist == pytest.approx(at_centre, abs=1e-6)
        first = terrain.ground_height(center[None] + [[STAIR_LANDING + STAIR_TREAD / 2, 0.0]])
        expected = top - rise if column == 3 else rise
        assert first[0] == pytest.approx(expected, abs=1e-6)
    env = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=32, terrain=config),
                          RewardConfig(), seed=0)
    env.level[:] = 1
    env.reset(np.arange(env.num))
    z = env.qpos[:, env.ids.root_qpos_adr + 2]
    on_top = env.column == 3
    assert on_top.any() and (~on_top).any()
    assert np.all(z[on_top] > top + 0.1) and np.all(z[~on_top] < 0.3)


def test_the_ground_rise_looks_ahead_along_the_torsos_travel() -> None:
    """Facing a riser the ground ahead rises by it; walking away from it, or standing,
    it does not (``climb_angular_velocity`` counts only the first)."""
    from training.terrain import STAIR_LANDING, STAIR_TREAD

    cfg = dataclasses.replace(SMALL, num_envs=3,
                              terrain=TerrainConfig(kind='mixed', curriculum_levels=2))
    env = HexapodBatchEnv(cfg, RewardConfig(), seed=0)
    center = env.terrain.tile_center(np.array([1]), np.array([1]))[0]
    # on step 1, 0.05 m before the riser to step 2 (the look-ahead is 0.12 m; the grid's
    # bilinear riser spans the 0.05 m after it)
    x = center[0] + STAIR_LANDING + STAIR_TREAD - 0.05
    pos = np.array([[x, center[1] + 0.1, 0.2]] * 3)
    vel = np.array([[0.15, 0.0, 0.0], [-0.15, 0.0, 0.0], [0.01, 0.0, 0.0]])
    under = env.terrain.ground_height(pos[:, :2])
    rise = env._ground_rise(pos, vel[:, :2], under)
    assert rise[0] == pytest.approx(cfg.terrain.stair_rise[1], abs=1e-6)
    assert rise[1] <= 0.0 and rise[2] == 0.0


def test_the_yaw_error_filter_averages_over_its_time_constant_and_restarts_per_command(
        ) -> None:
    """``yaw_drift`` reads w_z - w_cmd low-pass filtered over ``yaw_drift_tau``, from the
    torso rate the step measured; a new command starts the filter again at 0."""
    tau = 0.5
    rewards = RewardConfig(weights={'yaw_drift': 1.0}, yaw_drift_tau=tau)
    env = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=2, episode_s=5.0), rewards,
                          seed=0)
    env.episode_steps[:] = 0  # no episode ends inside the test
    env.command[:] = [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
    env.yaw_error_lp[:] = 0.0
    expected = np.zeros(2)
    for _ in range(10):
        env.step(np.zeros((2, NUM_JOINTS)))
        rate = env._root()[3][:, 2]
        expected += env.dt / tau * (rate - env.command[:, 2] - expected)
    np.testing.assert_allclose(env.yaw_error_lp, expected, rtol=1e-9)
    assert env.yaw_error_lp[0] < -0.1  # the unmet turn command shows as a negative error
    env._sample_commands(np.array([0]))
    assert env.yaw_error_lp[0] == 0.0 and env.yaw_error_lp[1] != 0.0


def test_the_climb_speed_term_pays_where_the_command_faces_a_riser() -> None:
    """The env wires ``command_rise`` through the torso's heading: of three robots before a
    riser, the one commanded towards it and the one turned round and commanded backwards
    towards it are paid by ``climb_lin_vel_tracking``; the one commanded away is not."""
    from training.terrain import STAIR_LANDING, STAIR_TREAD

    terrain = TerrainConfig(kind='mixed', curriculum_levels=2)  # column 1: stairs
    rewards = RewardConfig(weights={'climb_lin_vel_tracking': 1.0},
                           lin_vel_fine_sigma=100.0)  # the kernel ~1: only the gate counts
    env = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=3, terrain=terrain), rewards,
                          seed=0)
    center = env.terrain.tile_center(np.array([1]), np.array([1]))[0]
    x = center[0] + STAIR_LANDING + STAIR_TREAD - 0.05  # on step 1, before step 2's riser
    a, idx = env.ids.root_qpos_adr, np.arange(3)
    env.qpos[:, a:a + 2] = [x, center[1] + 0.1]
    env.qpos[:, a + 2] = env.home[a + 2] + terrain.stair_rise[1] + 0.005
    env.qpos[:, a + 3:a + 7] = [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    env.batch.forward(idx)
    env.command[:] = [[0.15, 0.0, 0.0], [-0.15, 0.0, 0.0], [-0.15, 0.0, 0.0]]
    env.step(np.zeros((3, NUM_JOINTS)))
    paid = env.episode_sums['climb_lin_vel_tracking']
    assert paid[0] > 0.0 and paid[2] > 0.0 and paid[1] == 0.0


def test_a_fine_tune_starts_its_robots_spread_over_the_curriculum() -> None:
    """Stage 3 continues stage 2's terrain curriculum instead of restarting it on level 0."""
    def levels(initial_level_max: int) -> np.ndarray:
        terrain = TerrainConfig(kind='mixed', curriculum_levels=3,
                                initial_level_max=initial_level_max)
        return HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=64, terrain=terrain),
                               RewardConfig(), seed=0).level
    assert not levels(0).any()
    spread = levels(9)  # clipped to the hardest level, 2
    assert set(spread.tolist()) == {0, 1, 2}
    stage3 = next(s for s in default_config().stages if s.name == 'stage3')
    assert stage3.env.terrain.initial_level_max > 0


def test_an_action_latency_holds_the_previous_torque_for_its_physics_steps() -> None:
    """A latency of a whole period applies nothing new in the first period (the robot
    moves as one commanded zero); half a period moves it between the two."""
    from training.config import DecapConfig, RandomizationConfig

    nominal = dataclasses.replace(
        SMALL, decap=DecapConfig(enabled=False),
        randomization=dataclasses.replace(RandomizationConfig(), enabled=False,
                                          obs_noise_level=0.0))
    period = nominal.control_dt

    def joints_after(latency: float, action: float, steps: int = 1) -> np.ndarray:
        env = HexapodBatchEnv(dataclasses.replace(nominal, action_latency_s=(latency,) * 2),
                              RewardConfig(), seed=4)
        for _ in range(steps):
            env.step(np.full((nominal.num_envs, NUM_JOINTS), action))
        return env.qpos[:, env.ids.qpos_adr].copy()

    at_once, idle = joints_after(0.0, 1.0), joints_after(0.0, 0.0)
    np.testing.assert_allclose(joints_after(period, 1.0), idle, atol=1e-12)
    half = joints_after(period / 2, 1.0)
    for other in (at_once, idle):
        assert np.abs(half - other).max() > 1e-4
    # From the second period on the delayed robot is driven too.
    assert np.abs(joints_after(period, 1.0, steps=2) - joints_after(0.0, 0.0, steps=2)
                  ).max() > 1e-4


def test_shipping_puts_the_runs_reward_curves_beside_the_policy(tmp_path, monkeypatch) -> None:
    pytest.importorskip('torch')  # training.train exports with torch
    import training.train as train

    ship_dir, run_dir = tmp_path / 'models', tmp_path / 'run'
    ship_dir.mkdir()
    run_dir.mkdir()
    (ship_dir / 'reward_stage2.png').write_bytes(b'the previous policy')
    (ship_dir / 'policy.onnx').write_bytes(b'kept')
    for name in ('stage1', 'stage3', 'stage3_seed2'):
        (run_dir / f'reward_{name}.png').write_bytes(name.encode())
    monkeypatch.setattr(train, 'SHIP_DIR', ship_dir)
    train.install_curves(run_dir)
    assert sorted(p.name for p in ship_dir.iterdir()) == [
        'policy.onnx', 'reward_stage1.png', 'reward_stage3.png', 'reward_stage3_seed2.png']
    assert (ship_dir / 'reward_stage3.png').read_bytes() == b'stage3'
