"""Headings of quaternions: one formula for the training environment and the operator."""

import math

import numpy as np
import pytest

from hexapod_description.frames import heading_to_world, yaw_of, yaws_of


def _yaw_pitch(yaw: float, pitch: float, scale: float = 1.0) -> np.ndarray:
    """q = q_yaw * q_pitch, times ``scale`` (a quaternion off unit length)."""
    return scale * np.array([math.cos(yaw / 2) * math.cos(pitch / 2),
                             -math.sin(yaw / 2) * math.sin(pitch / 2),
                             math.cos(yaw / 2) * math.sin(pitch / 2),
                             math.sin(yaw / 2) * math.cos(pitch / 2)])


def test_the_heading_of_one_quaternion_and_of_a_batch_off_unit_length() -> None:
    half = math.sqrt(0.5)
    assert yaw_of((half, 0.0, 0.0, half)) == pytest.approx(math.pi / 2)
    assert yaw_of((1.0, 0.0, 0.0, 0.0)) == 0.0
    assert isinstance(yaw_of((1.0, 0.0, 0.0, 0.0)), float)
    batch = np.stack([_yaw_pitch(0.4, 0.0), _yaw_pitch(-2.9, 0.3, scale=2.0),
                      _yaw_pitch(math.pi - 0.01, -0.2, scale=0.5)])
    np.testing.assert_allclose(yaws_of(batch), [0.4, -2.9, math.pi - 0.01], atol=1e-12)


def test_a_command_turns_into_the_world_through_the_torsos_yaw() -> None:
    """Forward for a robot yawed +90 degrees is world +y; roll does not turn it, and a
    tilted torso off unit length keeps its heading (``command_rise`` looks along it)."""
    half = math.pi / 4
    quat = np.array([[1.0, 0.0, 0.0, 0.0], [math.cos(half), 0.0, 0.0, math.sin(half)],
                     [math.cos(0.1), math.sin(0.1), 0.0, 0.0],
                     _yaw_pitch(-math.pi / 3, 0.3, scale=2.0)])
    commands = np.array([[0.15, 0.0], [0.15, 0.05], [0.0, -0.1], [0.1, 0.0]])
    xy = heading_to_world(quat, commands)
    np.testing.assert_allclose(xy, [[0.15, 0.0], [-0.05, 0.15], [0.0, -0.1],
                                    [0.05, -0.1 * math.sin(math.pi / 3)]], atol=1e-12)
