"""Reward terms against hand-computed values, and the DecAP schedule."""

import math

import numpy as np
import pytest

from training.config import STAGE1_REWARDS, STAGE2_REWARDS, STAGE3_REWARDS, RewardConfig
from training.env import decap_decay
from training.rewards import TERMS, RewardState, check_weights, compute_rewards


def state(**overrides) -> RewardState:
    n = 1
    fields = dict(
        lin_vel=np.zeros((n, 3)), ang_vel=np.zeros((n, 3)),
        gravity=np.array([[0.0, 0.0, -1.0]]), height=np.array([0.135]),
        command=np.zeros((n, 3)), foot_pos=np.zeros((n, 6, 3)),
        foot_vel_world=np.zeros((n, 6, 3)), foot_contact=np.zeros((n, 6), dtype=bool),
        foot_clearance=np.zeros((n, 6)),
        leg_collision=np.zeros(n, dtype=bool), action=np.zeros((n, 18)),
        last_action=np.zeros((n, 18)), last_last_action=np.zeros((n, 18)),
        torque=np.zeros((n, 18)), qvel=np.zeros((n, 18)), qacc=np.zeros((n, 18)),
        ref_foot_pos=np.zeros((n, 6, 3)), ref_height=np.array([0.135]),
        ref_gravity=np.array([[0.0, 0.0, -1.0]]), ground_rise=np.zeros(n),
        command_rise=np.zeros(n), yaw_error_filtered=np.zeros(n))
    fields.update(overrides)
    return RewardState(**fields)


CFG = RewardConfig()


def term(name: str, s: RewardState) -> float:
    return float(TERMS[name](s, CFG)[0])


def test_tracking_kernels() -> None:
    s = state(lin_vel=np.array([[0.1, 0.0, 0.3]]), command=np.array([[0.2, 0.1, 0.5]]),
              ang_vel=np.array([[0.0, 0.0, 0.3]]))
    assert term('lin_vel_tracking', s) == pytest.approx(math.exp(-(0.01 + 0.01) / 0.02))
    assert term('ang_vel_tracking', s) == pytest.approx(math.exp(-0.04 / 0.04))


def test_yaw_drift_reads_the_filtered_yaw_error_not_the_instantaneous_rate() -> None:
    swinging = state(ang_vel=np.array([[0.0, 0.0, 0.2]]), yaw_error_filtered=np.zeros(1))
    drifting = state(yaw_error_filtered=np.array([0.02]))
    assert term('yaw_drift', swinging) == pytest.approx(1.0)
    assert term('yaw_drift', drifting) == pytest.approx(math.exp(-1.0))
    assert term('yaw_drift', state(yaw_error_filtered=np.array([-0.02]))) == pytest.approx(
        term('yaw_drift', drifting))


def test_imitation_kernels() -> None:
    tilt = 0.2  # roll of 0.2 rad: gravity in the body frame leans to -y... either sign works
    g = np.array([[0.0, -math.sin(tilt), -math.cos(tilt)]])
    s = state(gravity=g, height=np.array([0.10]),
              foot_pos=np.full((1, 6, 3), 0.01))
    assert term('orientation_imitation', s) == pytest.approx(math.exp(-tilt ** 2 / 0.1))
    assert term('height_imitation', s) == pytest.approx(math.exp(-0.035 ** 2 / 0.025))
    assert term('position_imitation', s) == pytest.approx(math.exp(-18 * 1e-4 / 0.025))
    assert term('base_orientation', s) == pytest.approx(math.sin(tilt) ** 2)


def test_regularisers() -> None:
    a = np.full((1, 18), 0.3)
    a1 = np.full((1, 18), 0.1)
    a2 = np.full((1, 18), -0.2)
    feet_v = np.zeros((1, 6, 3))
    feet_v[0, 0] = [0.3, 0.4, 1.0]  # 0.5 m/s horizontally; vertical motion is not slip
    feet_v[0, 1] = [1.0, 0.0, 0.0]  # not in contact: not slip
    contact = np.zeros((1, 6), dtype=bool)
    contact[0, 0] = True
    s = state(action=a, last_action=a1, last_last_action=a2,
              lin_vel=np.array([[0.0, 0.0, 0.2]]), ang_vel=np.array([[0.1, -0.2, 3.0]]),
              torque=np.full((1, 18), 2.0), qvel=np.full((1, 18), 1.0),
              qacc=np.full((1, 18), 10.0), foot_vel_world=feet_v, foot_contact=contact,
              leg_collision=np.array([True]))
    assert term('action_smoothing', s) == pytest.approx(18 * 0.04)
    assert term('action_smoothing_2nd', s) == pytest.approx(18 * (0.3 - 0.2 - 0.2) ** 2)
    assert term('vertical_velocity', s) == pytest.approx(0.04)
    assert term('base_angular_velocity', s) == pytest.approx(0.05)
    assert term('torque', s) == pytest.approx(18 * 4.0)
    assert term('joint_motion', s) == pytest.approx(18 * 100.0 + 18 * 1.0)
    assert term('foot_slip', s) == pytest.approx(0.5)
    assert term('collision', s) == 1.0


def test_weights_signs_and_dt_scaling() -> None:
    # every term is weighted in some stage (foot clearance from stage 2, landing and yaw
    # drift in stage 3)
    assert set(STAGE1_REWARDS) | set(STAGE2_REWARDS) | set(STAGE3_REWARDS) == set(TERMS)
    assert not any(k.endswith('_imitation') for k in STAGE2_REWARDS)
    assert STAGE1_REWARDS['torque'] < 0 < STAGE1_REWARDS['lin_vel_tracking']
    s = state(torque=np.full((1, 18), 1.0))
    total, terms = compute_rewards(s, RewardConfig(weights={'torque': -0.01}), dt=0.02)
    assert total[0] == pytest.approx(-0.01 * 18 * 0.02)
    assert set(terms) == {'torque'}
    with pytest.raises(KeyError, match='no_such_term'):
        check_weights(RewardConfig(weights={'no_such_term': 1.0}))


def test_decap_schedule() -> None:
    assert decap_decay(0, 0.99, 100) == 1.0
    assert decap_decay(100, 0.99, 100) == pytest.approx(0.99)
    # docs/design.md §5: the prior falls to 1 % near t = 45,800 policy steps.
    assert decap_decay(45_800, 0.99, 100) == pytest.approx(0.01, rel=0.02)


def test_foot_clearance_penalises_moving_feet_below_the_target_only() -> None:
    feet_v = np.zeros((1, 6, 3))
    feet_v[0, 0] = [0.3, 0.4, 0.0]  # 0.5 m/s at 2 cm: 0.5 x (0.05 - 0.02)
    feet_v[0, 1] = [0.0, 0.0, 0.8]  # lifting straight up: no horizontal travel, no cost
    feet_v[0, 2] = [0.4, 0.0, 0.0]  # above the target: no cost
    feet_v[0, 3] = [0.0, 0.0, 0.0]  # standing on the ground: no cost
    clearance = np.array([[0.02, 0.0, 0.07, 0.0, 0.0, 0.0]])
    s = state(foot_vel_world=feet_v, foot_clearance=clearance)
    assert CFG.clearance_target == 0.05
    assert term('foot_clearance', s) == pytest.approx(0.5 * 0.03)
    assert STAGE2_REWARDS['foot_clearance'] < 0.0 and 'foot_clearance' not in STAGE1_REWARDS


def test_foot_landing_penalises_sinking_feet_near_the_ground_only() -> None:
    feet_v = np.zeros((1, 6, 3))
    feet_v[0, 0] = [0.2, 0.0, -0.3]  # sinking 0.3 m/s at 1 cm: 0.09
    feet_v[0, 1] = [0.0, 0.0, 0.5]  # lifting off near the ground: no cost
    feet_v[0, 2] = [0.0, 0.0, -0.6]  # sinking, but still 5 cm up: no cost
    feet_v[0, 3] = [0.0, 0.0, -0.1]  # sinking 0.1 m/s at 1.9 cm: 0.01
    clearance = np.array([[0.01, 0.005, 0.05, 0.019, 0.0, 0.0]])
    s = state(foot_vel_world=feet_v, foot_clearance=clearance)
    assert CFG.landing_height == 0.02
    assert term('foot_landing', s) == pytest.approx(0.09 + 0.01)
    assert 'foot_landing' not in STAGE1_REWARDS and 'foot_landing' not in STAGE2_REWARDS


def test_climb_angular_velocity_counts_only_where_the_ground_ahead_rises() -> None:
    rates = np.array([[0.3, 0.4, 0.2]])  # |w_xy|^2 = 0.25; the yaw rate does not count
    climbing = state(ang_vel=rates, ground_rise=np.array([0.036]))
    assert term('climb_angular_velocity', climbing) == pytest.approx(0.25)
    for rise in (0.005, 0.0, -0.036):  # a low lip, flat ground, a descent: no cost
        flat = state(ang_vel=rates, ground_rise=np.array([rise]))
        assert term('climb_angular_velocity', flat) == 0.0


def test_climb_lin_vel_tracking_pays_the_fine_kernel_only_where_the_command_climbs() -> None:
    fields = dict(lin_vel=np.array([[0.12, 0.0, 0.0]]), command=np.array([[0.15, 0.0, 0.0]]))
    fine = math.exp(-0.03 ** 2 / CFG.lin_vel_fine_sigma)
    assert term('climb_lin_vel_tracking',
                state(command_rise=np.array([0.036]), **fields)) == pytest.approx(fine)
    # travelling up (ground_rise) does not count: the command's direction does
    for rise in (0.005, 0.0, -0.036):
        assert term('climb_lin_vel_tracking', state(command_rise=np.array([rise]),
                                                    ground_rise=np.array([0.036]),
                                                    **fields)) == 0.0
