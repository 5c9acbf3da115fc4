"""training.stairs_failures: failures set against each seed's robot."""

from __future__ import annotations

import json
import math

import pytest

from hexapod_bringup.stairs import seed_physics
from training.stairs_failures import collect, main, summary


def _run(seed: int, success: bool, physics: dict | None = None) -> dict:
    run = {'seed': seed, 'success': success}
    if physics is not None:
        run['physics'] = physics
    return run


def _robot(joint_friction: float) -> dict:
    return {'foot_friction': 0.8, 'motor_strength': 1.0, 'joint_friction_scale': joint_friction,
            'damping_scale': 1.0, 'armature_scale': 1.0, 'base_mass_delta': 0.0}


def test_a_failure_that_follows_a_parameter_shows_and_the_others_do_not(tmp_path) -> None:
    runs = [_run(k, k < 6, _robot(0.8 + 0.05 * k)) for k in range(10)]
    path = tmp_path / 'stairs.json'
    path.write_text(json.dumps({'courses': {'stairs_up': {'policy': {'runs': runs}}}}))
    rows = collect([path])['stairs_up']
    stats = summary(rows)
    assert stats['joint_friction_scale']['failed_mean'] > stats['joint_friction_scale'][
        'passed_mean']
    assert stats['joint_friction_scale']['spearman_with_failing'] == pytest.approx(
        0.8528, abs=1e-3)  # 4 failures at the 4 highest of 10: (7.5 - 2.5) / 2.872 x 0.49
    assert math.isnan(stats['foot_friction']['spearman_with_failing']), \
        'a parameter equal on every robot says nothing'
    assert main([str(path)]) == 0


def test_older_files_without_the_robot_redraw_it_from_the_seed(tmp_path) -> None:
    path = tmp_path / 'old.json'
    path.write_text(json.dumps({'courses': {'stairs_down': {'policy': {
        'runs': [_run(3, False), _run(4, True)]}}}}))
    (_, physics, ok), _ = collect([path])['stairs_down']
    assert not ok
    assert physics['joint_friction_scale'] == pytest.approx(
        seed_physics(3)['physics.joint_friction_scale'])
