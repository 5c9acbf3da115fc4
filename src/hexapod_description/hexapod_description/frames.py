"""Headings of torso quaternions, shared by the training environment, the course operator
and the tests (one formula, not three copies of it).

No rclpy.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def yaws_of(quat_wxyz: np.ndarray) -> np.ndarray:
    """Headings (N,) (rad) about world z of quaternions (N, 4) ``(w, x, y, z)``. The
    formula is scale-free, so a quaternion a little off unit length (a float32 message, a
    sum of integrated rates) gives the same heading; a tilted torso's heading is the yaw
    of its z-y-x Euler angles."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64).T
    return np.arctan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def yaw_of(quat_wxyz: Sequence[float] | np.ndarray) -> float:
    """Heading (rad) of one quaternion ``(w, x, y, z)``, as :func:`yaws_of`."""
    return float(yaws_of(np.asarray(quat_wxyz, dtype=np.float64)[None])[0])


def heading_to_world(quat_wxyz: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Horizontal vectors ``xy`` (N, 2) of the heading frame (a velocity command's) in the
    world frame, through the yaw of the torso quaternions (N, 4)."""
    yaw = yaws_of(quat_wxyz)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]], axis=1)
