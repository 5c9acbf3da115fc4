"""Command validation: a bad message is rejected whole with a reason, a good one reordered."""

import math

import numpy as np
import pytest

from hexapod_description.constants import JOINT_NAMES, NUM_JOINTS
from hexapod_description.joint_command import (CommandError, parse_effort_command,
                                               parse_position_command)

NAMES = list(JOINT_NAMES)
VALUES = [0.1 * i for i in range(NUM_JOINTS)]


def test_effort_in_joint_order_is_taken_as_is():
    cmd = parse_effort_command(NAMES, [], [], VALUES)
    np.testing.assert_array_equal(cmd.effort, VALUES)


def test_effort_in_any_name_order_is_reordered_by_name():
    order = list(reversed(range(NUM_JOINTS)))
    cmd = parse_effort_command([NAMES[i] for i in order], [], [], [VALUES[i] for i in order])
    np.testing.assert_array_equal(cmd.effort, VALUES)


def test_position_velocity_feed_forward_is_optional():
    cmd = parse_position_command(NAMES, VALUES, [], [])
    np.testing.assert_array_equal(cmd.position, VALUES)
    np.testing.assert_array_equal(cmd.velocity, np.zeros(NUM_JOINTS))
    cmd = parse_position_command(NAMES, VALUES, VALUES, [])
    np.testing.assert_array_equal(cmd.velocity, VALUES)


@pytest.mark.parametrize('names, position, velocity, effort, reason', [
    (NAMES[:-1] + ['lf_knee'], [], [], VALUES, 'unknown_joint'),
    (NAMES[:-1] + [NAMES[0]], [], [], VALUES, 'duplicate_joint'),
    (NAMES[:-1], [], [], VALUES[:-1], 'missing_joint'),
    (NAMES, [], [], VALUES[:-1], 'length_mismatch'),
    (NAMES, [0.0] * 3, [], VALUES, 'length_mismatch'),
    (NAMES, [], [], VALUES[:5] + [math.nan] + VALUES[6:], 'non_finite'),
    (NAMES, [], [], VALUES[:5] + [math.inf] + VALUES[6:], 'non_finite'),
    (NAMES, [], [], [], 'missing_field'),
])
def test_bad_effort_commands_are_rejected_with_a_reason(names, position, velocity, effort,
                                                        reason):
    with pytest.raises(CommandError) as info:
        parse_effort_command(names, position, velocity, effort)
    assert info.value.reason == reason


@pytest.mark.parametrize('position, velocity, reason', [
    ([], [], 'missing_field'),
    (VALUES, VALUES[:3], 'length_mismatch'),
    (VALUES, [math.nan] + VALUES[1:], 'non_finite'),
    ([-math.inf] + VALUES[1:], [], 'non_finite'),
])
def test_bad_position_commands_are_rejected_with_a_reason(position, velocity, reason):
    with pytest.raises(CommandError) as info:
        parse_position_command(NAMES, position, velocity, [])
    assert info.value.reason == reason


def test_unknown_joint_message_names_the_joint():
    with pytest.raises(CommandError, match='lf_knee'):
        parse_effort_command(NAMES[:-1] + ['lf_knee'], [], [], VALUES)
