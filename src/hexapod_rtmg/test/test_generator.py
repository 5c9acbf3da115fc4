"""RTMG: stance/swing geometry, tripod timing, batching, robustness, reference velocities."""

import dataclasses
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hexapod_description.constants import (
    DEFAULT_JOINT_POS,
    HOME_FOOT_POS_BODY,
    HOME_TORSO_HEIGHT,
    JOINT_LOWER,
    JOINT_UPPER,
    LEG_PHASE_OFFSET,
    NUM_LEGS,
    TRIPOD_A,
    TRIPOD_B,
)
from hexapod_rtmg.generator import Rtmg, RtmgOutput
from hexapod_rtmg.params import RtmgParams

PARAMS = RtmgParams()
LIMITS = PARAMS.cmd_limits
SEEDS = st.integers(0, 2 ** 32 - 1)
# A command with every axis at least 30 % of its limit: well above the stand-still ramp.
moving_cmds = st.tuples(*(st.floats(0.3, 1.0).map(lambda x, lim=lim: x * lim)
                          for lim in LIMITS)).flatmap(
    lambda c: st.tuples(*(st.sampled_from([-v, v]) for v in c)))


def _leg_phase(phase: np.ndarray) -> np.ndarray:
    return np.mod(phase[:, None] + LEG_PHASE_OFFSET, 1.0)


def _global_phase_for(leg: int, leg_phase: np.ndarray) -> np.ndarray:
    """Global phases that put ``leg`` at ``leg_phase``."""
    return np.mod(leg_phase - LEG_PHASE_OFFSET[leg], 1.0)


def _stance_velocity(cmd: np.ndarray, feet: np.ndarray = HOME_FOOT_POS_BODY) -> np.ndarray:
    """docs/design.md §5: ``-(v_lin + [-y_i wz, x_i wz, 0])`` per robot and leg."""
    vx, vy, wz = (cmd[:, i:i + 1] for i in range(3))
    return -np.stack([vx - feet[:, 1] * wz, vy + feet[:, 0] * wz,
                      np.zeros((cmd.shape[0], NUM_LEGS))], axis=-1)


def test_zero_command_stands_on_the_default_pose_at_every_phase():
    gen = Rtmg(num=1)
    phase = np.linspace(0.0, 1.0, 97, endpoint=False)
    out = gen.evaluate(phase, np.zeros((phase.size, 3)))
    np.testing.assert_allclose(out.q_ref, np.tile(DEFAULT_JOINT_POS, (phase.size, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(out.qd_ref, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.foot_pos, np.broadcast_to(HOME_FOOT_POS_BODY,
                                                             out.foot_pos.shape), atol=1e-12)
    assert out.reachable.all()


@settings(max_examples=40, deadline=None)
@given(moving_cmds)
def test_mid_stance_legs_are_on_the_default_pose(cmd):
    gen = Rtmg()
    for leg in range(NUM_LEGS):
        phase = _global_phase_for(leg, np.array([0.5 * PARAMS.duty_factor]))
        out = gen.evaluate(phase, np.array([cmd]))
        np.testing.assert_allclose(out.q_ref[0, 3 * leg:3 * leg + 3],
                                   DEFAULT_JOINT_POS[3 * leg:3 * leg + 3], atol=1e-12)


def test_base_references_are_level_at_home_height():
    out = Rtmg(num=3).step(np.zeros((3, 3)), 0.02)
    np.testing.assert_allclose(out.base_height, HOME_TORSO_HEIGHT, rtol=1e-12)
    np.testing.assert_array_equal(out.base_quat, np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)))
    np.testing.assert_array_equal(out.base_gravity, np.tile([0.0, 0.0, -1.0], (3, 1)))


def test_stance_height_offset_raises_the_base_reference():
    gen = Rtmg(RtmgParams(stance_height_offset=0.01, stance_width_offset=0.02))
    out = gen.evaluate(np.zeros(1), np.zeros((1, 3)))
    np.testing.assert_allclose(out.base_height, HOME_TORSO_HEIGHT + 0.01, rtol=1e-12)
    np.testing.assert_allclose(out.foot_pos[0, :, 2], HOME_FOOT_POS_BODY[:, 2] - 0.01)
    np.testing.assert_allclose(np.abs(out.foot_pos[0, :, 1]),
                               np.abs(HOME_FOOT_POS_BODY[:, 1]) + 0.02)


@settings(max_examples=30, deadline=None)
@given(moving_cmds, SEEDS)
def test_stance_feet_move_at_minus_v_plus_w_cross_r(cmd, seed):
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 1.0, 64)
    cmds = np.tile(cmd, (phase.size, 1))
    gen = Rtmg(num=phase.size)
    out = gen.evaluate(phase, cmds).copy()
    stance = ~out.in_swing
    expected = _stance_velocity(cmds)
    np.testing.assert_allclose(out.foot_vel[stance], expected[stance], atol=1e-12)
    # The positions really move at that rate, and the segment is centred on the foothold.
    dt = 1e-4
    later = gen.evaluate(phase + dt / PARAMS.gait_period, cmds)
    still = stance & ~later.in_swing
    np.testing.assert_allclose((later.foot_pos - out.foot_pos)[still] / dt,
                               expected[still], atol=1e-9)
    u = _leg_phase(phase) / PARAMS.duty_factor
    centred = HOME_FOOT_POS_BODY + expected * (PARAMS.stance_duration * (u - 0.5))[..., None]
    np.testing.assert_allclose(out.foot_pos[stance], centred[stance], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(moving_cmds)
def test_swing_joins_stance_with_continuous_position_and_horizontal_velocity(cmd):
    gen = Rtmg()
    duty, eps = PARAMS.duty_factor, 1e-9
    lift_speed = 3.0 * PARAMS.swing_height / PARAMS.swing_duration
    for leg in range(NUM_LEGS):
        # (before, after) pairs at lift-off and at touch-down (through the phase wrap); the
        # vertical speed steps up by 3 h / T_sw at both: 0 -> up, then down -> 0.
        for before, after in ((duty - eps, duty), (1.0 - eps, 0.0)):
            phase = _global_phase_for(leg, np.array([before, after]))
            out = gen.evaluate(phase, np.tile(cmd, (2, 1)))
            assert out.in_swing[0, leg] != out.in_swing[1, leg]
            np.testing.assert_allclose(out.foot_pos[0, leg], out.foot_pos[1, leg], atol=1e-9)
            dv = out.foot_vel[1, leg] - out.foot_vel[0, leg]
            np.testing.assert_allclose(dv[:2], 0.0, atol=1e-7)
            # The one inherent discontinuity: the Bezier's vertical take-off speed.
            np.testing.assert_allclose(dv[2], lift_speed, rtol=1e-6)


def test_swing_ends_on_the_stance_endpoints_and_clears_the_ground():
    cmd = np.array([[0.15, -0.05, 0.3]])
    gen = Rtmg()
    w = _stance_velocity(cmd)[0]
    half = 0.5 * PARAMS.stance_duration
    for leg in range(NUM_LEGS):
        liftoff, apex, touchdown = (
            gen.evaluate(_global_phase_for(leg, np.array([lp])), cmd).foot_pos[0, leg]
            for lp in (PARAMS.duty_factor, 0.5 * (1.0 + PARAMS.duty_factor), 1.0 - 1e-12))
        np.testing.assert_allclose(liftoff, HOME_FOOT_POS_BODY[leg] + w[leg] * half,
                                   atol=1e-12)
        np.testing.assert_allclose(touchdown, HOME_FOOT_POS_BODY[leg] - w[leg] * half,
                                   atol=1e-9)
        # Bezier apex: 3/4 of the control-point height above the stance plane.
        np.testing.assert_allclose(apex[2] - HOME_FOOT_POS_BODY[leg, 2],
                                   0.75 * PARAMS.swing_height, atol=1e-12)


def test_tripods_alternate_half_a_cycle_apart():
    phase = np.linspace(0.0, 1.0, 1000, endpoint=False)
    out = Rtmg(num=phase.size).evaluate(phase, np.tile([0.1, 0.0, 0.0], (phase.size, 1)))
    swing_a = out.in_swing[:, list(TRIPOD_A)]
    swing_b = out.in_swing[:, list(TRIPOD_B)]
    # Each tripod moves as one, the two are always opposite, each stands half the time.
    assert (swing_a == swing_a[:, :1]).all() and (swing_b == swing_b[:, :1]).all()
    assert (swing_a[:, 0] != swing_b[:, 0]).all()
    assert (~out.in_swing).sum(axis=1).tolist() == [3] * phase.size
    np.testing.assert_allclose((~swing_a[:, 0]).mean(), 0.5)
    np.testing.assert_allclose((~swing_b[:, 0]).mean(), 0.5)
    # Half a cycle later, tripod B does exactly what tripod A did.
    shifted = Rtmg(num=phase.size).evaluate(phase + 0.5, out.cmd)
    np.testing.assert_array_equal(shifted.in_swing[:, list(TRIPOD_B)], swing_a)


@settings(max_examples=20, deadline=None)
@given(SEEDS)
def test_batch_equals_single_calls(seed):
    rng = np.random.default_rng(seed)
    num = 7
    phase = rng.uniform(0.0, 1.0, num)
    cmds = rng.uniform(-1.5, 1.5, (num, 3)) * LIMITS
    batch = Rtmg(num=num).evaluate(phase, cmds).copy()
    single = Rtmg(num=1)
    for i in range(num):
        one = single.evaluate(phase[i:i + 1], cmds[i:i + 1])
        for field in dataclasses.fields(RtmgOutput):
            np.testing.assert_array_equal(getattr(one, field.name)[0],
                                          getattr(batch, field.name)[i], err_msg=field.name)
    # step() is evaluate() at the advanced clock phase.
    stepped = Rtmg(num=num)
    stepped.reset(phase=0.3)
    first = stepped.step(cmds, 0.02)
    direct = Rtmg(num=num).evaluate(np.full(num, 0.3 + 0.02 / PARAMS.gait_period), cmds)
    np.testing.assert_array_equal(first.q_ref, direct.q_ref)


def test_step_advances_the_clock_and_reset_restarts_masked_robots():
    gen = Rtmg(num=2)
    for _ in range(10):
        out = gen.step(np.zeros((2, 3)), 0.02)
    np.testing.assert_allclose(out.phase, 0.2 / PARAMS.gait_period)
    gen.reset(mask=np.array([False, True]), phase=0.75)
    np.testing.assert_allclose(gen.phase, [0.2 / PARAMS.gait_period, 0.75])
    np.testing.assert_array_equal(gen.step(np.zeros((2, 3)), 0.0).phase, gen.phase)


@settings(max_examples=25, deadline=None)
@given(SEEDS)
def test_no_nan_and_limits_hold_for_any_finite_command(seed):
    rng = np.random.default_rng(seed)
    num = 256
    scale = 10.0 ** rng.uniform(-3, 6, (num, 1))
    cmds = rng.normal(size=(num, 3)) * scale
    out = Rtmg(num=num).evaluate(rng.uniform(0.0, 1.0, num), cmds)
    for field in dataclasses.fields(RtmgOutput):
        assert np.isfinite(getattr(out, field.name)).all(), field.name
    assert (np.abs(out.cmd) <= LIMITS).all()
    np.testing.assert_array_equal(out.cmd, np.clip(cmds, -LIMITS, LIMITS))
    assert (out.q_ref >= JOINT_LOWER).all() and (out.q_ref <= JOINT_UPPER).all()
    # The whole command box is inside the workspace with the default parameters.
    assert out.reachable.all()


def test_out_of_reach_footholds_are_flagged_and_bounded():
    gen = Rtmg(RtmgParams(stance_width_offset=0.3), num=4)
    out = gen.evaluate(np.linspace(0.0, 1.0, 4, endpoint=False), np.tile(LIMITS, (4, 1)))
    assert not out.reachable.any()
    assert np.isfinite(out.q_ref).all() and np.isfinite(out.qd_ref).all()
    assert (out.q_ref >= JOINT_LOWER).all() and (out.q_ref <= JOINT_UPPER).all()


@settings(max_examples=30, deadline=None)
@given(moving_cmds, SEEDS)
def test_qd_ref_matches_finite_differences_of_q_ref(cmd, seed):
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 1.0, 200)
    # Keep away from lift-off and touch-down, where the vertical velocity jumps.
    lp = _leg_phase(phase)
    margin = 0.01
    smooth = ((np.abs(lp - PARAMS.duty_factor) > margin) & (lp > margin)
              & (lp < 1.0 - margin))
    cmds = np.tile(cmd, (phase.size, 1))
    gen = Rtmg(num=phase.size)
    h = 1e-6
    ahead = gen.evaluate(phase + h / PARAMS.gait_period, cmds).q_ref.copy()
    behind = gen.evaluate(phase - h / PARAMS.gait_period, cmds).q_ref.copy()
    now = gen.evaluate(phase, cmds)
    fd = ((ahead - behind) / (2 * h)).reshape(-1, NUM_LEGS, 3)
    np.testing.assert_allclose(now.qd_ref.reshape(-1, NUM_LEGS, 3)[smooth], fd[smooth],
                               atol=1e-5)


def test_standstill_ramp_lowers_swing_height_continuously():
    gen = Rtmg()
    leg = TRIPOD_A[0]
    apex_phase = _global_phase_for(leg, np.array([0.5 * (1.0 + PARAMS.duty_factor)]))
    scales = np.linspace(0.0, 2.0 * PARAMS.standstill_deadband, 201)
    heights = np.array([
        gen.evaluate(apex_phase, np.array([[s * PARAMS.max_vx, 0.0, 0.0]])).foot_pos[0, leg, 2]
        for s in scales]) - HOME_FOOT_POS_BODY[leg, 2]
    assert heights[0] == 0.0
    np.testing.assert_allclose(heights[scales >= PARAMS.standstill_deadband],
                               0.75 * PARAMS.swing_height)
    assert (np.diff(heights) >= 0.0).all()
    assert np.abs(np.diff(heights)).max() < 0.05 * PARAMS.swing_height
    no_ramp = Rtmg(RtmgParams(standstill_deadband=0.0))
    tiny = no_ramp.evaluate(apex_phase, np.array([[1e-6, 0.0, 0.0]])).foot_pos[0, leg, 2]
    np.testing.assert_allclose(tiny - HOME_FOOT_POS_BODY[leg, 2], 0.75 * PARAMS.swing_height,
                               atol=1e-9)


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_non_finite_command_raises_and_leaves_the_clock_alone(bad):
    gen = Rtmg(num=3)
    cmds = np.zeros((3, 3))
    cmds[2, 1] = bad
    with pytest.raises(ValueError, match='robot index 2'):
        gen.step(cmds, 0.02)
    np.testing.assert_array_equal(gen.phase, 0.0)
    with pytest.raises(ValueError, match='robot index 2'):
        gen.evaluate(np.zeros(3), cmds)


@pytest.mark.parametrize('cmd', [np.zeros(3), np.zeros((2, 3)), np.zeros((1, 2))])
def test_badly_shaped_command_raises(cmd):
    with pytest.raises(ValueError, match='shape'):
        Rtmg(num=1).step(cmd, 0.02)


@pytest.mark.parametrize('dt', [-0.01, np.nan])
def test_bad_dt_raises(dt):
    with pytest.raises(ValueError, match='dt'):
        Rtmg().step(np.zeros((1, 3)), dt)


@pytest.mark.parametrize('kwargs', [
    {'gait_period': 0.0}, {'gait_period': np.nan}, {'duty_factor': 1.0},
    {'duty_factor': 0.0}, {'swing_height': -0.01}, {'max_vx': 0.0},
    {'standstill_deadband': -1.0}, {'stance_width_offset': np.inf},
    {'footholds': ((0.0, 0.0, 0.0),) * 5}, {'footholds': 'abc'},
])
def test_invalid_params_raise(kwargs):
    with pytest.raises(ValueError):
        RtmgParams(**kwargs)


def test_params_are_frozen_and_hashable():
    params = RtmgParams(footholds=HOME_FOOT_POS_BODY.tolist())
    assert params == RtmgParams()
    assert hash(params) == hash(RtmgParams())
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.gait_period = 2.0  # type: ignore[misc]


def test_output_indexing_selects_robots():
    phase = np.array([0.1, 0.4, 0.7])
    out = Rtmg(num=3).evaluate(phase, np.tile([0.1, 0.0, 0.2], (3, 1)))
    picked = out[np.array([False, True, True])]
    np.testing.assert_array_equal(picked.phase, phase[1:])
    np.testing.assert_array_equal(picked.q_ref, out.q_ref[1:])
    np.testing.assert_array_equal(out[0].foot_pos, out.foot_pos[:1])


def test_step_returns_its_own_buffers_and_evaluate_fresh_ones():
    gen = Rtmg(num=2)
    first = gen.step(np.zeros((2, 3)), 0.02)
    assert gen.step(np.zeros((2, 3)), 0.02) is first
    fresh = gen.evaluate(np.zeros(2), np.zeros((2, 3)))
    assert fresh is not first and not np.shares_memory(fresh.q_ref, first.q_ref)


@pytest.mark.parametrize('num', [1, 256])
def test_a_step_allocates_almost_nothing(num):
    """Preallocated planes: a step's transient numpy memory is about one (N, 6) plane."""
    gen = Rtmg(num=num)
    cmd = np.random.default_rng(0).uniform(-1.0, 1.0, (num, 3)) * LIMITS
    gen.step(cmd, 0.02)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        gen.step(cmd, 0.02)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    plane = num * NUM_LEGS * 8
    assert peak < 3 * plane + 8192, (peak, plane)
