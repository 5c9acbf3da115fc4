"""make stairs bookkeeping: seeds, goals, per-run figures, aggregation, the reduction."""

import math

import pytest

from hexapod_bringup.scenario import Recording
from hexapod_bringup.stairs import (COURSE_SPEED, SEED_RANGES, Harness, aggregate, goal_x,
                                    reduction_pct, run_metrics, seed_physics, time_limit)
from hexapod_bringup.stairs import main as stairs_main
from hexapod_description.model import STAIRS_COURSES


def test_seeds_are_reproducible_distinct_and_inside_their_ranges() -> None:
    a, b = seed_physics(3), seed_physics(4)
    assert a == seed_physics(3) and a != b
    for key, (lo, hi) in SEED_RANGES.items():
        assert lo <= a[f'physics.{key}'] <= hi


def test_goal_is_past_the_last_edge_and_the_limit_allows_twice_the_nominal_time() -> None:
    for course, speed in COURSE_SPEED.items():
        assert goal_x(course) > STAIRS_COURSES[course].last_edge_x
        assert time_limit(course) >= 2 * goal_x(course) / speed


def descent(success: bool) -> Recording:
    """A torso that follows the stairs_down profile at 0.1 m/s with a 0.2 rad/s roll wobble."""
    course = STAIRS_COURSES['stairs_down']
    rec = Recording()
    end = goal_x('stairs_down') + 0.05 if success else 1.0
    n = int(end / 0.1 / 0.02)
    for k in range(n):
        t, x = k * 0.02, 0.1 * k * 0.02
        z = float(course.height_at(x)) + 0.135
        rec.append(t, (0.1, 0, 0), (x, 0, z), (0.1, 0, 0, 0.2 * math.sin(6 * t), 0.0), 1.0)
    return rec


def test_a_descent_on_the_stairs_profile_is_no_fall_and_succeeds_at_the_goal() -> None:
    ok = run_metrics(descent(True), 'stairs_down')
    assert ok['success'] and not ok['fell']
    assert ok['mean_forward_speed'] == pytest.approx(0.1, rel=1e-6)
    assert ok['rms_roll_rate'] == pytest.approx(0.2 / math.sqrt(2), rel=0.02)
    short = run_metrics(descent(False), 'stairs_down')
    assert not short['success'] and not short['fell']


def test_aggregate_and_reduction() -> None:
    runs = [{'success': s, 'torso_osc': o, 'rms_roll_rate': o / 2, 'rms_pitch_rate': o / 3,
             'mean_forward_speed': 0.1} for s, o in ((True, 0.4), (False, 0.6))]
    agg = aggregate(runs)
    assert agg['n_runs'] == 2 and agg['success_rate'] == 0.5
    assert agg['torso_osc_mean'] == pytest.approx(0.5)
    assert agg['torso_osc_std'] == pytest.approx(math.sqrt(0.02))
    assert reduction_pct({'torso_osc_mean': 0.34747}, {'torso_osc_mean': 0.46253}) == \
        pytest.approx(24.88, abs=0.01)


@pytest.mark.parametrize('controllers', [[], ['--controllers', 'baseline', 'policy'],
                                         ['--controllers', 'baseline']])
def test_hil_without_policy_only_is_refused_before_anything_runs(
        controllers, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        stairs_main(['--hil', '--out', str(tmp_path / 'out'), *controllers])
    assert stop.value.code == 2
    assert '--controllers policy' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_the_hil_harness_runs_the_robot_graph_and_the_default_one_the_bridge(tmp_path) -> None:
    hil = Harness(None, tmp_path, ('policy',), hil=True)
    sim = Harness(None, tmp_path, ('policy', 'baseline'))
    robot = {'hil_sim', 'driver_node', 'imu_node', 'policy_node'}
    assert {n.name for n in hil.graph('policy').nodes} >= robot
    assert 'sim_bridge' in {n.name for n in sim.graph('policy').nodes}
    assert 'rtmg_node' in {n.name for n in sim.graph('baseline').nodes}


def test_realtime_settings_replace_every_nodes_and_bad_ones_are_refused(tmp_path) -> None:
    h = Harness(None, tmp_path, ('policy',), hil=True, realtime='priority=0')
    assert {n.realtime for n in h.graph('policy').nodes} == {'priority=0'}
    assert any(n.realtime for n in Harness(None, tmp_path, ('policy',), hil=True)
               .graph('policy').nodes), "the graph file's own settings by default"
    assert stairs_main(['--hil', '--controllers', 'policy', '--realtime', 'priority=x',
                        '--out', str(tmp_path / 'out')]) == 2


@pytest.mark.parametrize('impulses', [['0'], ['2', '-1'], ['nan']])
def test_push_impulses_that_are_not_positive_are_refused_before_anything_runs(
        impulses, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        stairs_main(['--seeds', '0', '--push-impulses', *impulses,
                     '--out', str(tmp_path / 'out')])
    assert stop.value.code == 2
    assert '--push-impulses' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()
