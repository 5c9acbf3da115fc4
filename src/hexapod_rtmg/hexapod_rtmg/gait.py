"""Gait clock: the RTMG phase shared by the generator, the observation and training.

The phase ``phi`` is a fraction of a gait cycle in ``[0, 1)``, one per robot (batch-first).
Leg ``i`` is at phase ``(phi + LEG_PHASE_OFFSET[i]) mod 1``; it is in stance for the first
``duty`` of its cycle and in swing for the rest. The observation carries
``(sin 2 pi phi, cos 2 pi phi)`` (docs/design.md §4, slice 63:65).
"""

from __future__ import annotations

import numpy as np

from hexapod_description.constants import LEG_PHASE_OFFSET


class GaitClock:
    """A batch of gait phases advanced by elapsed time.

    Args:
        period: gait cycle period in seconds (> 0).
        num: batch size N.
    """

    def __init__(self, period: float, num: int = 1) -> None:
        if not np.isfinite(period) or period <= 0.0:
            raise ValueError(f'gait period must be a positive number of seconds, got {period!r}')
        if num < 1:
            raise ValueError(f'batch size must be >= 1, got {num}')
        self.period = float(period)
        self.phase = np.zeros(num, dtype=np.float64)

    def reset(self, mask: np.ndarray | None = None, phase: float = 0.0) -> None:
        """Set the phase of the robots in ``mask`` (all when None) to ``phase``."""
        if mask is None:
            self.phase[:] = phase % 1.0
        else:
            self.phase[mask] = phase % 1.0

    def advance(self, dt: float) -> np.ndarray:
        """Advance every phase by ``dt`` seconds and return the phase array (in place)."""
        self.phase += dt / self.period
        np.mod(self.phase, 1.0, out=self.phase)
        return self.phase

    def leg_phase(self) -> np.ndarray:
        """Per-leg phase ``(N, 6)`` in ``[0, 1)`` with the tripod offsets applied."""
        return np.mod(self.phase[:, None] + LEG_PHASE_OFFSET[None, :], 1.0)

    def clock_features(self, out: np.ndarray | None = None) -> np.ndarray:
        """``(N, 2)`` array of ``sin(2 pi phi), cos(2 pi phi)`` for the observation."""
        return gait_clock_features(self.phase, out)


def gait_clock_features(phase: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Return ``(N, 2)`` ``[sin 2 pi phi, cos 2 pi phi]`` for phases ``(N,)``."""
    phase = np.asarray(phase, dtype=np.float64)
    if out is None:
        out = np.empty(phase.shape + (2,), dtype=np.float64)
    angle = 2.0 * np.pi * phase
    np.sin(angle, out=out[..., 0])
    np.cos(angle, out=out[..., 1])
    return out
