"""The ``make sim`` scenario: a scripted cmd_vel profile and the report of a run.

Pure numpy (no rclpy): the recorder node feeds samples in, this module turns them into
the figures of ``out/sim/report.json`` and the commanded-vs-measured plot.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from hexapod_rtmg.params import RtmgParams

#: Averaging window of the tracking figures: one gait cycle of the RTMG.
GAIT_CYCLE_S = RtmgParams().gait_period


@dataclasses.dataclass(frozen=True)
class Segment:
    """Hold one command for ``duration`` seconds."""

    name: str
    duration: float  #: s
    vx: float = 0.0  #: m/s
    vy: float = 0.0  #: m/s
    wz: float = 0.0  #: rad/s


#: The default profile: stand, forward, lateral, turn, stop (30 s of sim time).
DEFAULT_PROFILE: tuple[Segment, ...] = (
    Segment('stand', 2.0),
    Segment('forward', 9.0, vx=0.1),
    Segment('lateral', 7.0, vy=0.06),
    Segment('turn', 8.0, wz=0.3),
    Segment('stop', 4.0),
)


def profile_duration(profile: Sequence[Segment]) -> float:
    """Total duration of a profile (s)."""
    return float(sum(s.duration for s in profile))


def command_at(profile: Sequence[Segment], t: float) -> tuple[float, float, float]:
    """Command (vx, vy, wz) at time ``t`` since the start; zero after the end."""
    start = 0.0
    for seg in profile:
        if start <= t < start + seg.duration:
            return (seg.vx, seg.vy, seg.wz)
        start += seg.duration
    return (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class HeadingHold:
    """An operator who keeps the robot on a course's centre line (world y = 0, heading +x).

    A robot under a pure velocity command drifts: nothing in ``cmd_vel`` knows where the
    course is, and on stairs a stubbed foot turns the body a little each time. On the real
    course a person at the teleop steers back; this is that person, as a rule: aim at
    ``-atan(lookahead_gain * y)`` and turn towards it at ``yaw_gain`` per radian of error,
    at most ``max_wz``, added to the profile's own yaw rate.
    """

    lookahead_gain: float = 1.0  #: rad of aim per m of lateral offset (through atan)
    yaw_gain: float = 1.5  #: rad/s of yaw rate per rad of heading error
    max_wz: float = 0.3  #: rad/s

    def command(self, cmd: Sequence[float], y: float, yaw: float) -> tuple[float, float, float]:
        error = math.remainder(-math.atan(self.lookahead_gain * y) - yaw, math.tau)
        turn = min(max(self.yaw_gain * error, -self.max_wz), self.max_wz)
        return (float(cmd[0]), float(cmd[1]), float(cmd[2]) + turn)


@dataclasses.dataclass
class Recording:
    """Samples of one run, appended by the recorder at the odometry rate."""

    t: list[float] = dataclasses.field(default_factory=list)  #: sim time since start (s)
    cmd: list[tuple[float, float, float]] = dataclasses.field(default_factory=list)
    pos: list[tuple[float, float, float]] = dataclasses.field(default_factory=list)  #: world
    #: body-frame linear velocity (x, y), yaw rate, roll rate, pitch rate
    vel: list[tuple[float, float, float, float, float]] = dataclasses.field(default_factory=list)
    up_z: list[float] = dataclasses.field(default_factory=list)  #: body z axis . world z
    #: controllers' safety-state changes seen on ``diagnostics``: t (profile clock, negative
    #: while settling), node, state, reason; empty where nothing reports (no-ROS runs)
    events: list[dict] = dataclasses.field(default_factory=list)
    #: sim time at which the profile started (t = 0), None where it is not sim time
    start_s: float | None = None

    def append(self, t: float, cmd: Sequence[float] | np.ndarray,
               pos: Sequence[float] | np.ndarray, vel: Sequence[float] | np.ndarray,
               up_z: float) -> None:
        self.t.append(float(t))
        self.cmd.append((float(cmd[0]), float(cmd[1]), float(cmd[2])))
        self.pos.append((float(pos[0]), float(pos[1]), float(pos[2])))
        self.vel.append((float(vel[0]), float(vel[1]), float(vel[2]), float(vel[3]),
                         float(vel[4])))
        self.up_z.append(float(up_z))


class StateChanges:
    """The controllers' safety-state changes in a stream of diagnostics statuses: one
    event per status name whose ``state`` value differs from the last one seen."""

    def __init__(self) -> None:
        self._states: dict[str, str] = {}

    def event(self, t: float, name: str, values: dict[str, str], message: str) -> dict | None:
        """The event of one status at ``t`` (profile clock), or None when nothing changed."""
        state = values.get('state')
        if state is None or self._states.get(name) == state:
            return None
        self._states[name] = state
        return {'t': round(t, 3), 'node': name, 'state': state,
                'reason': values.get('last_transition_reason', message)}


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along axis 0 with edge padding (same length as ``x``)."""
    if window <= 1:
        return x.copy()
    pad = window // 2
    padded = np.pad(x, [(pad, window - 1 - pad)] + [(0, 0)] * (x.ndim - 1), mode='edge')
    kernel = np.ones(window) / window
    return np.apply_along_axis(lambda col: np.convolve(col, kernel, mode='valid'), 0, padded)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float('nan')


def compute_report(rec: Recording, *, smooth_s: float = GAIT_CYCLE_S, fall_height: float = 0.06,
                   fall_up_z: float = 0.5,
                   ground: Callable[[np.ndarray], np.ndarray] | None = None) -> dict:
    """Tracking, fall and oscillation figures of a run.

    ``*_rmse`` compare the commanded velocity with the measured body velocity, both
    averaged over ``smooth_s`` (one gait cycle) so the figure measures tracking rather
    than the within-step sway of a walking gait; ``*_rmse_raw`` are unsmoothed.
    ``torso_osc`` is the 2-norm of the RMS roll and pitch rates (the paper's figure).
    A fall is the torso closer than ``fall_height`` to the ground (``ground(x)`` gives its
    height under world x, flat z = 0 by default) or tilted until its z axis' world z
    component drops below ``fall_up_z``.
    """
    if len(rec.t) < 2:
        raise ValueError('a report needs at least two samples')
    t = np.asarray(rec.t)
    cmd = np.asarray(rec.cmd)
    pos = np.asarray(rec.pos)
    vel = np.asarray(rec.vel)
    dt = float(np.median(np.diff(t)))
    window = max(1, int(round(smooth_s / dt))) if dt > 0 else 1
    meas = vel[:, :3]
    err_raw = meas - cmd
    err = moving_average(meas, window) - moving_average(cmd, window)
    roll_rms, pitch_rms = _rms(vel[:, 3]), _rms(vel[:, 4])
    floor = ground(pos[:, 0]) if ground is not None else 0.0
    height = pos[:, 2] - floor
    fell_mask = (height < fall_height) | (np.asarray(rec.up_z) < fall_up_z)
    step = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)
    report = {
        'sim_time_s': round(float(t[-1] - t[0]), 3),
        'samples': int(t.size),
        'vx_rmse': _rms(err[:, 0]), 'vy_rmse': _rms(err[:, 1]), 'wz_rmse': _rms(err[:, 2]),
        'vx_rmse_raw': _rms(err_raw[:, 0]), 'vy_rmse_raw': _rms(err_raw[:, 1]),
        'wz_rmse_raw': _rms(err_raw[:, 2]),
        'fell': bool(fell_mask.any()),
        'fall_time_s': float(t[np.argmax(fell_mask)] - t[0]) if fell_mask.any() else None,
        'distance_m': float(step.sum()),
        'displacement_m': [float(v) for v in (pos[-1, :2] - pos[0, :2])],
        'rms_roll_rate': roll_rms, 'rms_pitch_rate': pitch_rms,
        'torso_osc': math.hypot(roll_rms, pitch_rms),
        'min_torso_height_m': float(height.min()),
        'mean_forward_speed': float((pos[-1, 0] - pos[0, 0]) / max(t[-1] - t[0], 1e-9)),
        'controller_events': list(rec.events),
    }
    return report


def segment_speeds(rec: Recording, profile: Sequence[Segment],
                   skip_s: float = 2.0 * GAIT_CYCLE_S) -> list[dict]:
    """Per segment: its command and the mean measured (vx, vy, wz) after ``skip_s`` of it
    (the change of gait settles in about a cycle), or None where no sample is left."""
    t = np.asarray(rec.t)
    vel = np.asarray(rec.vel)[:, :3] if rec.vel else np.zeros((0, 3))
    out, start = [], 0.0
    for seg in profile:
        mask = (t >= start + min(skip_s, seg.duration / 2)) & (t < start + seg.duration)
        out.append({'segment': seg.name, 'command': [seg.vx, seg.vy, seg.wz],
                    'measured': ([float(v) for v in vel[mask].mean(axis=0)]
                                 if mask.any() else None)})
        start += seg.duration
    return out


def plot_tracking(rec: Recording, path: str, title: str = '',
                  reference: Recording | None = None) -> None:
    """Write a PNG of commanded vs measured vx, vy, wz over time (and a reference run's)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = np.asarray(rec.t) - rec.t[0]
    cmd = np.asarray(rec.cmd)
    vel = np.asarray(rec.vel)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.02
    window = max(1, int(round(GAIT_CYCLE_S / dt)))
    smooth = moving_average(vel[:, :3], window)
    ref_t = ref_smooth = None
    if reference is not None and len(reference.t) > 1:
        ref_t = np.asarray(reference.t) - rec.t[0]  # both on the profile clock
        ref_dt = float(np.median(np.diff(reference.t)))
        ref_smooth = moving_average(np.asarray(reference.vel)[:, :3],
                                    max(1, int(round(GAIT_CYCLE_S / ref_dt))))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    labels = ('vx [m/s]', 'vy [m/s]', 'wz [rad/s]')
    for i, ax in enumerate(axes):
        ax.plot(t, vel[:, i], color='0.75', lw=0.8, label='measured')
        ax.plot(t, smooth[:, i], color='tab:blue', lw=1.5, label='measured (1 gait cycle avg)')
        if ref_smooth is not None:
            ax.plot(ref_t, ref_smooth[:, i], color='tab:green', lw=1.2,
                    label='no-ROS reference (1 gait cycle avg)')
        ax.plot(t, cmd[:, i], color='tab:red', lw=1.5, ls='--', label='commanded')
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc='upper right', fontsize=8)
    axes[-1].set_xlabel('sim time [s]')
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
