"""Command-tracking measurement, the sweep's criteria and the v6 training-env additions."""

import csv
import dataclasses

import numpy as np
import pytest

from hexapod_description.constants import NUM_JOINTS
from hexapod_policy.observation import SLICE_JOINT_POS, SLICE_JOINT_VEL
from training.config import (CommandConfig, EnvConfig, RandomizationConfig, RewardConfig,
                             default_config)
from training.env import HexapodBatchEnv
from training.rewards import RewardState, ang_vel_tracking_fine, lin_vel_tracking_fine
from training.sweep import criteria, grid, summarise, table
from training.symmetry import PRIVILEGED_DIM
from training.tracking import TrackingResult, hold_commands

SMALL = dataclasses.replace(EnvConfig(), num_envs=8, episode_s=2.0)


def _stand(obs: np.ndarray) -> np.ndarray:
    """A joint PD to the default pose, read from the observation: holds the robot still."""
    return -50.0 * obs[:, SLICE_JOINT_POS] - 0.5 * obs[:, SLICE_JOINT_VEL] / 0.05


def test_single_axis_commands_move_along_one_axis_only() -> None:
    cfg = dataclasses.replace(SMALL, num_envs=64, commands=dataclasses.replace(
        CommandConfig(), single_axis_prob=1.0, standing_prob=0.0))
    env = HexapodBatchEnv(cfg, RewardConfig(weights={}), seed=1)
    assert np.all(np.count_nonzero(env.command, axis=1) == 1)
    assert set(np.flatnonzero(env.command)[::1] % 3) == {0, 1, 2}  # every axis drawn


def test_small_commands_are_scaled_into_the_low_part_of_the_range() -> None:
    commands = dataclasses.replace(CommandConfig(), standing_prob=0.0, small_command_prob=1.0,
                                   small_command_scale=(0.15, 0.45))
    env = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=64, commands=commands),
                          RewardConfig(weights={}), seed=4)
    limit = np.array([0.2, 0.1, 0.5])
    assert np.all(np.abs(env.command) <= 0.45 * limit + 1e-12)
    uniform = HexapodBatchEnv(dataclasses.replace(SMALL, num_envs=64, commands=dataclasses.replace(
        commands, small_command_prob=0.0)), RewardConfig(weights={}), seed=4)
    assert np.any(np.abs(uniform.command) > 0.45 * limit)


def test_a_robot_without_randomisation_has_the_nominal_physics() -> None:
    rand = dataclasses.replace(RandomizationConfig(), enabled=False)
    env = HexapodBatchEnv(dataclasses.replace(SMALL, randomization=rand),
                          RewardConfig(weights={}), seed=2)
    randomised = HexapodBatchEnv(SMALL, RewardConfig(weights={}), seed=2)
    for name, nominal in env._nominal.items():
        np.testing.assert_array_equal(env._dr[name][3], nominal)
    assert np.all(env.strength == 1.0)
    assert not np.allclose(randomised._dr['dof_damping'][3], env._nominal['dof_damping'])


def test_the_privileged_state_holds_the_true_body_velocity() -> None:
    env = HexapodBatchEnv(SMALL, RewardConfig(weights={}), seed=3)
    for _ in range(5):
        env.step(_stand(env._observe()))
    priv = env.privileged()
    assert priv.shape == (SMALL.num_envs, PRIVILEGED_DIM) and np.isfinite(priv).all()
    np.testing.assert_allclose(priv[:, :3] / 2.0, env.last_lin_body, atol=1e-5)


def test_a_robot_that_stands_still_tracks_nothing_and_stalls() -> None:
    commands = np.array([[0.1, 0.0, 0.0], [0.0, -0.06, 0.0], [0.0, 0.0, 0.3]])
    result = hold_commands(_stand, commands, hold_s=4.0, settle_s=1.0)
    assert not result.fell.any()
    assert np.all(np.abs(result.achieved) < 0.01)
    assert list(result.stalled) == [True, True, False]  # a pure turn cannot stall
    assert not result.within().all(axis=1).any()


def _perfect(commands: np.ndarray, achieved: np.ndarray | None = None) -> TrackingResult:
    m = len(commands)
    return TrackingResult(commands=commands,
                          achieved=commands.copy() if achieved is None else achieved,
                          fell=np.zeros(m, bool), stalled=np.zeros(m, bool),
                          torso_osc=np.zeros(m))


def test_the_sweep_criteria_pass_perfect_tracking_and_name_each_failure() -> None:
    commands = grid()
    rough = np.array([[0.15, 0.0, 0.0], [0.0, 0.08, 0.0]])
    good = {'nominal': summarise(_perfect(commands)),
            'randomized': summarise(_perfect(np.repeat(commands, 2, axis=0)), robots=2),
            'rough': summarise(_perfect(rough))}
    assert all(criteria(good).values())
    veer = commands.copy()
    veer[:, 2] += 0.02  # a yaw drift of 0.02 rad/s under every command
    drifting = dict(good, nominal=summarise(_perfect(commands, achieved=veer)))
    verdict = criteria(drifting)
    # within the per-point floor of 0.03 rad/s, but not a straight line (0.01 rad/s)
    assert not verdict['nominal_straight_lines'] and verdict['nominal_every_point_within']
    lopsided = commands.copy()
    lopsided[commands[:, 1] > 0, 1] *= 0.8  # strafes left 20 % slower than right
    verdict = criteria(dict(good, nominal=summarise(_perfect(commands, achieved=lopsided))))
    assert not verdict['nominal_mirror'] and verdict['nominal_straight_lines']
    # the README's table of a sweep file: each grid command's achieved velocity
    slow_left = summarise(_perfect(commands, achieved=lopsided))
    lines = table(dict(good, nominal=slow_left)).splitlines()
    assert '| left 0.04 / 0.06 / 0.08 / 0.1 m/s | 0.032 / 0.048 / 0.064 / 0.080 | ' \
        '0.040 / 0.060 / 0.080 / 0.100 |' in lines
    assert '| combined (0.1, -0.05, -0.2) | 0.100 / -0.050 / -0.200 | ' \
        '0.100 / -0.050 / -0.200 |' in lines
    assert slow_left['points_within_mean'] == 31  # 0.06-0.1 m/s left fall short
    assert '| grid points within tolerance | 31 of 34 | 34 of 34 |' in lines
    assert '| worst mirror pair (left/right, +/- yaw) | 20.0 % | 0.0 % |' in lines


def test_fine_kernels_tell_a_small_shortfall_from_perfect_tracking() -> None:
    n = 3
    state = RewardState(**{f.name: np.zeros((n, 3)) for f in dataclasses.fields(RewardState)
                           if f.name in ('lin_vel', 'ang_vel', 'gravity', 'command')},
                        **{f.name: None for f in dataclasses.fields(RewardState)
                           if f.name not in ('lin_vel', 'ang_vel', 'gravity', 'command')})
    state.command[:] = [0.1, 0.0, 0.3]
    state.lin_vel[:, 0] = [0.1, 0.09, 0.06]
    state.ang_vel[:, 2] = [0.3, 0.27, 0.2]
    cfg = RewardConfig()
    np.testing.assert_allclose(lin_vel_tracking_fine(state, cfg),
                               np.exp(-np.array([0.0, 0.01, 0.04]) ** 2 / 0.001))
    np.testing.assert_allclose(ang_vel_tracking_fine(state, cfg),
                               np.exp(-np.array([0.0, 0.03, 0.1]) ** 2 / 0.005))
    assert lin_vel_tracking_fine(state, cfg)[2] < 0.25


def test_history_keeps_every_column_when_eval_keys_appear(tmp_path) -> None:
    pytest.importorskip('torch')
    from training.runner import StageRunner

    path = tmp_path / 'history.csv'
    StageRunner._append_history(path, {'iteration': 1, 'loss': 0.5})
    StageRunner._append_history(path, {'iteration': 2, 'loss': 0.4, 'eval/yaw_drift': 0.01})
    StageRunner._append_history(path, {'iteration': 3, 'loss': 0.3})
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert [r['eval/yaw_drift'] for r in rows] == ['', '0.01', '']
    assert [r['loss'] for r in rows] == ['0.5', '0.4', '0.3']


def test_v6_config_mirrors_where_it_says_and_every_stage_logs_tracking() -> None:
    stages = default_config().stages
    assert all(s.ppo.eval_interval > 0 and s.ppo.privileged_critic for s in stages)
    assert {s.ppo.symmetry for s in stages} <= {'none', 'loss', 'augment'}
    assert NUM_JOINTS == 18


def test_a_parked_run_comes_back_with_its_newest_checkpoint(tmp_path) -> None:
    from training.park import restore, save

    run = tmp_path / 'run'
    stage = run / 'stage1'
    (stage / 'tb').mkdir(parents=True)
    (run / 'config.json').write_text('{}')
    for name in ('stage_config.json', 'history.csv', 'model_00050.pt', 'model_00100.pt',
                 'tb/events'):
        (stage / name).write_text(name)
    parked = tmp_path / 'parked'
    save(run, parked)
    assert sorted(p.name for p in (parked / 'stage1').iterdir()) == [
        'history.csv', 'model_00100.pt', 'stage_config.json', 'tb']
    back = tmp_path / 'back'
    restore(parked, back)
    assert (back / 'stage1' / 'model_00100.pt').read_text() == 'model_00100.pt'
    with pytest.raises(FileExistsError):
        restore(parked, back)


def test_reach_holds_both_signs_and_tells_a_walker_from_a_stander(tmp_path) -> None:
    import json

    from training.evaluate import SHIPPED
    from training.export import contract_for
    from training.reach import main, reach
    from training.tracking import onnx_policy

    rows = reach(_stand, 'vx', (0.2,), hold_s=4.0)
    assert [r['command'] for r in rows] == [0.2, -0.2]
    assert all(abs(r['achieved']) < 0.02 and not r['fell'] for r in rows)  # stands
    walker = reach(onnx_policy(SHIPPED, contract_for(EnvConfig())), 'vx', (0.2,), hold_s=4.0)
    assert walker[0]['achieved'] > 0.1 and walker[1]['achieved'] < -0.1  # v5 walks both ways
    out = tmp_path / 'reach.json'
    assert main([str(SHIPPED), '--axis', 'wz', '--levels', '0.3', '--hold-s', '3',
                 '--out', str(out)]) == 0
    report = json.loads(out.read_text())
    assert report['axis'] == 'wz' and [r['command'] for r in report['rows']] == [0.3, -0.3]


def test_an_evaluation_can_hold_every_command_with_the_same_randomised_robots() -> None:
    from training.config import RewardConfig
    from training.env import HexapodBatchEnv
    from training.tracking import eval_config

    env = HexapodBatchEnv(eval_config(6, 2.0, randomized=True), RewardConfig(weights={}), seed=4)
    foot = env.ids.foot_geom[0]

    def physics() -> np.ndarray:
        return np.concatenate([env.strength, env._dr['geom_friction'][:, foot, :1],
                               env._dr['body_mass'][:, env.ids.torso_body, None]], axis=1)
    drawn = physics()
    assert not np.allclose(drawn[:3], drawn[3:])  # six robots of their own
    env.share_physics(3)
    shared = physics()
    np.testing.assert_array_equal(shared[3:], drawn[:3])  # two commands, the same three robots
    np.testing.assert_array_equal(shared[:3], drawn[:3])


@pytest.mark.parametrize('argv, seed', [([], 2026), (['--seed', '7'], 7)])
def test_the_sweep_draws_make_evals_robots_unless_given_a_seed(monkeypatch, argv, seed) -> None:
    """``--seed`` with ``--sweep`` draws other randomised robots and bumps (to check a
    policy on robots it was not calibrated or judged on); without it, make eval's."""
    import training.sweep
    from training import evaluate

    class Drawn(Exception):
        pass

    def fake_sweep(policy, **kwargs):
        raise Drawn(kwargs['seed'])
    monkeypatch.setattr(training.sweep, 'run_sweep', fake_sweep)
    with pytest.raises(Drawn) as drawn:
        evaluate.main(['--sweep', str(evaluate.SHIPPED), *argv])
    assert drawn.value.args == (seed,)


def test_the_straight_walk_report_names_the_worst_mean_and_the_spread() -> None:
    from training.straight import COMMANDS, yaw_figures

    assert (COMMANDS[:, 2] == 0).all() and (np.count_nonzero(COMMANDS, axis=1) == 1).all()
    wz = np.zeros((len(COMMANDS), 4))
    wz[3] = [0.02, 0.02, -0.01, 0.01]  # mean 0.01, one robot 0.02
    wz[6] = [-0.03, 0.03, -0.03, 0.03]  # mean 0, spread 0.03
    figures = yaw_figures(wz)
    assert figures['mean_abs_max'] == pytest.approx(0.01)
    assert figures['any_robot_abs_max'] == pytest.approx(0.03)
    assert figures['mean_per_command'][3] == pytest.approx(0.01)
    expected_std = (np.std([0.02, 0.02, -0.01, 0.01]) + 0.03) / len(COMMANDS)
    assert figures['robot_std_mean'] == pytest.approx(expected_std, abs=1e-4)


def test_the_straight_walk_tool_refuses_a_missing_model(tmp_path) -> None:
    from training.straight import main

    with pytest.raises(SystemExit) as stop:
        main([str(tmp_path / 'none.onnx')])
    assert stop.value.code == 2
