"""PolicyController: the gait clock, the envelope and the previous-torque feedback."""

import math

import numpy as np
import pytest

from hexapod_description.constants import NUM_JOINTS, SERVO_NO_LOAD_SPEED, TORQUE_LIMIT
from hexapod_policy.controller import PolicyController
from hexapod_policy.observation import DEFAULT_SPEC, SLICE_CLOCK, SLICE_PREV_TORQUE
from hexapod_policy.runner import InferenceStatus, PolicyRunner
from hexapod_policy.testing import DEFAULT_CONTRACT, linear_model, nan_model

PERIOD, GAIT = 0.02, 1.0


def _controller(weight: np.ndarray, bias: np.ndarray | None = None,
                envelope: bool = True) -> PolicyController:
    runner = PolicyRunner(linear_model(weight, bias).SerializeToString(), DEFAULT_CONTRACT)
    return PolicyController(runner, PERIOD, GAIT, TORQUE_LIMIT, envelope)


def _inputs(qd: float = 0.0):
    return (np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0, 0.0]]), np.zeros((1, 3)),
            np.zeros((1, NUM_JOINTS)), np.full((1, NUM_JOINTS), qd))


def test_the_gait_starts_at_phase_zero_and_advances_one_period_per_step() -> None:
    weight = np.zeros((NUM_JOINTS, 65))
    weight[0, SLICE_CLOCK.start] = weight[1, SLICE_CLOCK.start + 1] = 1.0  # sin, cos -> N m
    ctl = _controller(weight, envelope=False)
    for k in range(3):
        assert ctl.step(*_inputs()) is InferenceStatus.OK
        angle = 2.0 * math.pi * k * PERIOD / GAIT
        assert ctl.tau[:2] == pytest.approx([math.sin(angle), math.cos(angle)], abs=1e-6)
    ctl.restart()
    ctl.step(*_inputs())
    assert ctl.tau[:2] == pytest.approx([0.0, 1.0], abs=1e-6)


def test_the_envelope_limits_the_torque_and_the_limited_torque_is_fed_back() -> None:
    weight = np.zeros((NUM_JOINTS, 65))
    weight[1, SLICE_PREV_TORQUE.start] = 1.0 / DEFAULT_SPEC.prev_torque_scale  # echo tau[0]
    bias = np.zeros(NUM_JOINTS)
    bias[0] = 3.0
    ctl = _controller(weight, bias)
    qd = 0.5 * SERVO_NO_LOAD_SPEED  # half the no-load speed: at most half the stall torque
    ctl.step(*_inputs(qd))
    limited = 0.5 * TORQUE_LIMIT[0]
    assert ctl.tau[0] == pytest.approx(limited)
    assert ctl.prev_tau[0, 0] == pytest.approx(limited)
    ctl.step(*_inputs(qd))
    assert ctl.tau[1] == pytest.approx(limited, rel=1e-5)  # what it sent, not what it asked
    ctl.sent(np.zeros(NUM_JOINTS))  # the node sent damping instead
    ctl.step(*_inputs(qd))
    assert ctl.tau[1] == pytest.approx(0.0, abs=1e-6)


def test_a_failed_inference_leaves_the_previous_torque_alone() -> None:
    runner = PolicyRunner(nan_model().SerializeToString(), DEFAULT_CONTRACT)
    ctl = PolicyController(runner, PERIOD, GAIT, TORQUE_LIMIT)
    ctl.sent(np.full(NUM_JOINTS, 0.25))
    assert ctl.step(*_inputs()) is InferenceStatus.NON_FINITE
    np.testing.assert_array_equal(ctl.prev_tau[0], 0.25)
