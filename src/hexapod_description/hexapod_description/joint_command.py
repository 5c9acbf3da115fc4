"""Validation of joint command messages, shared by the sim bridge and its tests.

A command arrives as the fields of a ``sensor_msgs/JointState`` (``name`` plus the
``position``/``velocity``/``effort`` arrays). docs/design.md §3: a message that names an
unknown joint, has mismatched array lengths or holds a non-finite value is rejected
whole and never applied. This module also rejects duplicate names and a message that
leaves joints out, because a partial torque vector has no safe meaning (the missing
joints would keep a stale torque). No rclpy here: tests call it directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hexapod_description.constants import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS


class CommandError(ValueError):
    """A command message that must be rejected; ``reason`` is a short category."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class EffortCommand:
    """Joint torques (N m) in JOINT_NAMES order, before clipping."""

    effort: np.ndarray


@dataclass(frozen=True)
class PositionCommand:
    """Joint targets (rad) and feed-forward velocities (rad/s) in JOINT_NAMES order."""

    position: np.ndarray
    velocity: np.ndarray


def _order(names: Sequence[str]) -> np.ndarray:
    """Return, for each message slot, its index in JOINT_NAMES; reject bad name sets."""
    names = list(names)
    unknown = sorted({n for n in names if n not in JOINT_INDEX})
    if unknown:
        raise CommandError('unknown_joint', f'unknown joint names {unknown}')
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise CommandError('duplicate_joint', f'joint names repeated {dupes}')
    if len(names) != NUM_JOINTS:
        missing = [n for n in JOINT_NAMES if n not in set(names)]
        raise CommandError('missing_joint', f'all {NUM_JOINTS} joints required, missing {missing}')
    return np.array([JOINT_INDEX[n] for n in names], dtype=np.intp)


def _field(label: str, values: Sequence[float], count: int, required: bool) -> np.ndarray | None:
    """Check one array field: length 0 (absent) or ``count``; every value finite."""
    if len(values) == 0:
        if required:
            raise CommandError('missing_field', f'{label} is empty but required')
        return None
    if len(values) != count:
        raise CommandError('length_mismatch',
                           f'{label} has {len(values)} values for {count} names')
    array = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        bad = [i for i, v in enumerate(array) if not math.isfinite(v)]
        raise CommandError('non_finite', f'{label} holds non-finite values at {bad}')
    return array


def _fields(names, position, velocity, effort, required: str) -> dict[str, np.ndarray]:
    """Validate every field (even those this command kind ignores) and reorder them."""
    order = _order(names)
    out = {}
    for label, values in (('position', position), ('velocity', velocity), ('effort', effort)):
        array = _field(label, values, len(order), required=(label == required))
        if array is not None:
            reordered = np.empty(NUM_JOINTS, dtype=np.float64)
            reordered[order] = array
            out[label] = reordered
    return out


def parse_effort_command(names: Sequence[str], position: Sequence[float],
                         velocity: Sequence[float], effort: Sequence[float]) -> EffortCommand:
    """Validate a ``joint_effort_cmd`` message; raise CommandError when it must be rejected."""
    fields = _fields(names, position, velocity, effort, required='effort')
    return EffortCommand(effort=fields['effort'])


def parse_position_command(names: Sequence[str], position: Sequence[float],
                           velocity: Sequence[float], effort: Sequence[float]) -> PositionCommand:
    """Validate a ``joint_position_cmd`` message; the velocity feed-forward defaults to 0."""
    fields = _fields(names, position, velocity, effort, required='position')
    return PositionCommand(position=fields['position'],
                           velocity=fields.get('velocity', np.zeros(NUM_JOINTS)))
