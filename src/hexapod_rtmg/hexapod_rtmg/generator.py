"""The Real-Time Motion Generator (paper §3): command -> foot and joint references.

Every foot follows, in the body frame,

    p(t) = p_nom + w g(phi) + e_z h_eff k(phi),   w = -(v_lin + [-y_i wz, x_i wz, 0])

where ``w`` is the stance velocity of docs/design.md §5 at the nominal foothold ``(x_i, y_i)``,
``g`` the signed distance travelled along it (seconds of travel at ``w``) and ``k`` the
lift profile. In stance ``g = T_st (u - 1/2)``, ``k = 0`` (``u`` in [0, 1) the stance
progress: the segment is centred on the foothold at mid-stance). In swing the foot
follows the cubic Bezier from the lift-off point ``P0 = p_nom + w T_st/2`` to the
touch-down point ``P3 = p_nom - w T_st/2`` with ``P1 = P0 + w T_sw/3 + h e_z`` and
``P2 = P3 - w T_sw/3 + h e_z``; its horizontal part is ``p_nom + w g(s)`` with

    g(s) = (T_st/2) ((1-s)^3 - s^3) + (T_st/2 + T_sw/3) 3 s (1-s) (1 - 2 s)

whose slope is exactly ``w`` at both ends, so position and horizontal velocity are
continuous at lift-off and touch-down. The vertical part is ``h 3 s (1-s)``: its
velocity jumps from 0 to ``3 h / T_sw`` at lift-off and back at touch-down, the one
discontinuity inherent in the paper's raised control points.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hexapod_description.constants import (
    FOOT_RADIUS,
    LEG_PHASE_OFFSET,
    LEG_TRANSLATIONS,
    NUM_JOINTS,
    NUM_LEGS,
)
from hexapod_rtmg.gait import GaitClock
from hexapod_rtmg.kinematics import (
    IK_WORK_PLANES,
    JV_WORK_PLANES,
    solve_ik,
    solve_joint_velocities,
    yaw_rotate,
)
from hexapod_rtmg.params import RtmgParams

#: Level orientation (w, x, y, z) and the gravity direction it implies in the body frame.
LEVEL_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
LEVEL_GRAVITY = np.array([0.0, 0.0, -1.0])


@dataclasses.dataclass
class RtmgOutput:
    """References for one control step of a batch of N robots (body frame, SI units).

    Arrays returned by :meth:`Rtmg.step` are the generator's own buffers and are
    overwritten by the next step: ``copy()`` what you keep.
    """

    phase: np.ndarray  #: (N,) gait phase in [0, 1)
    cmd: np.ndarray  #: (N, 3) command (vx, vy, wz) after clipping
    foot_pos: np.ndarray  #: (N, 6, 3) foot position references, body frame
    foot_vel: np.ndarray  #: (N, 6, 3) foot velocity references, body frame
    in_swing: np.ndarray  #: (N, 6) bool, the leg is in its swing phase
    q_ref: np.ndarray  #: (N, 18) joint position references, JOINT_NAMES order
    qd_ref: np.ndarray  #: (N, 18) joint velocity references (analytic, Jacobian)
    reachable: np.ndarray  #: (N, 6) bool, the IK reached the foot target within limits
    base_height: np.ndarray  #: (N,) torso-centre height reference above flat ground
    base_quat: np.ndarray  #: (N, 4) base orientation reference (w, x, y, z): level
    base_gravity: np.ndarray  #: (N, 3) projected-gravity reference: (0, 0, -1)

    @classmethod
    def empty(cls, num: int) -> RtmgOutput:
        """Allocate the buffers of a batch of ``num`` robots."""
        return cls(
            phase=np.zeros(num), cmd=np.zeros((num, 3)),
            foot_pos=np.zeros((num, NUM_LEGS, 3)), foot_vel=np.zeros((num, NUM_LEGS, 3)),
            in_swing=np.zeros((num, NUM_LEGS), dtype=bool),
            q_ref=np.zeros((num, NUM_JOINTS)), qd_ref=np.zeros((num, NUM_JOINTS)),
            reachable=np.zeros((num, NUM_LEGS), dtype=bool),
            base_height=np.zeros(num), base_quat=np.tile(LEVEL_QUAT, (num, 1)),
            base_gravity=np.tile(LEVEL_GRAVITY, (num, 1)))

    def copy(self) -> RtmgOutput:
        """A deep copy that the next step does not overwrite."""
        return RtmgOutput(**{f.name: getattr(self, f.name).copy()
                             for f in dataclasses.fields(self)})

    def __getitem__(self, index) -> RtmgOutput:
        """The references of a subset of robots (numpy indexing on the batch axis)."""
        index = np.atleast_1d(np.arange(self.phase.shape[0])[index])
        return RtmgOutput(**{f.name: getattr(self, f.name)[index]
                             for f in dataclasses.fields(self)})


def check_command(cmd: np.ndarray, num: int | None = None) -> np.ndarray:
    """Validate a ``(N, 3)`` command array; raise ``ValueError`` naming bad robots."""
    cmd = np.asarray(cmd, dtype=np.float64)
    if cmd.ndim != 2 or cmd.shape[1] != 3 or (num is not None and cmd.shape[0] != num):
        want = f'({num}, 3)' if num is not None else '(N, 3)'
        raise ValueError(f'command must have shape {want} (vx, vy, wz), got {cmd.shape}')
    finite = np.isfinite(cmd).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        shown = ', '.join(str(i) for i in bad[:10]) + (' ...' if bad.size > 10 else '')
        raise ValueError(f'non-finite command for robot index {shown}: {cmd[bad[0]]}')
    return cmd


class _Scratch:
    """Preallocated ``(N, 6)`` planes and ``(3, N, 6)`` joint trig of one batch size."""

    PLANES = ('leg_phase', 'u', 's', 'one_s', 's_sq', 'one_sq', 'travel', 'rate', 'lift',
              'lift_rate', 'wx', 'wy', 'bx', 'by', 'bz', 'vx', 'vy', 'vz', 'lx', 'ly',
              'lvx', 'lvy', 'tmp', 'tmp2')

    # The planes above, each (N, 6), set by name in __init__.
    leg_phase: np.ndarray
    u: np.ndarray
    s: np.ndarray
    one_s: np.ndarray
    s_sq: np.ndarray
    one_sq: np.ndarray
    travel: np.ndarray
    rate: np.ndarray
    lift: np.ndarray
    lift_rate: np.ndarray
    wx: np.ndarray
    wy: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    bz: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray
    lx: np.ndarray
    ly: np.ndarray
    lvx: np.ndarray
    lvy: np.ndarray
    tmp: np.ndarray
    tmp2: np.ndarray

    def __init__(self, num: int) -> None:
        self.num = num
        for name in self.PLANES:
            setattr(self, name, np.empty((num, NUM_LEGS)))
        self.cos_q = np.empty((3, num, NUM_LEGS))
        self.sin_q = np.empty((3, num, NUM_LEGS))
        self.ik_work = np.empty((IK_WORK_PLANES, num, NUM_LEGS))
        self.jv_work = np.empty((JV_WORK_PLANES, num, NUM_LEGS))


class Rtmg:
    """A batch of ``num`` motion generators sharing one :class:`RtmgParams`.

    ``step`` advances the internal :class:`GaitClock` and evaluates the references;
    ``evaluate`` is the stateless map (phase, command) -> references that ``step`` uses.
    All intermediate arrays are preallocated, so a step allocates only numpy temporaries.
    """

    def __init__(self, params: RtmgParams | None = None, num: int = 1) -> None:
        self.params = params if params is not None else RtmgParams()
        self.num = int(num)
        self.clock = GaitClock(self.params.gait_period, self.num)
        feet = self.params.nominal_footholds()
        self._feet = feet
        self._base_height = FOOT_RADIUS - float(feet[:, 2].mean())
        # Foothold relative to the leg mount, for the body -> leg change of frame.
        self._feet_from_mount = feet - LEG_TRANSLATIONS
        self._limits = self.params.cmd_limits
        self._neg_limits = -self._limits
        self._inv_limits = 1.0 / (self._limits * max(self.params.standstill_deadband, 1e-300))
        self._out = RtmgOutput.empty(self.num)
        self._scratch = _Scratch(self.num)

    @property
    def phase(self) -> np.ndarray:
        """``(N,)`` current gait phase (the clock's array, not a copy)."""
        return self.clock.phase

    def reset(self, mask: np.ndarray | None = None, phase: float = 0.0) -> None:
        """Restart the gait of the robots in ``mask`` (all when None) at ``phase``."""
        self.clock.reset(mask, phase)

    def step(self, cmd: np.ndarray, dt: float) -> RtmgOutput:
        """Advance the gait by ``dt`` seconds and return the references for ``cmd (N, 3)``.

        The command is validated before the clock moves, so a rejected command leaves
        the generator untouched.
        """
        cmd = check_command(cmd, self.num)
        if not np.isfinite(dt) or dt < 0.0:
            raise ValueError(f'dt must be a finite number of seconds >= 0, got {dt!r}')
        self.clock.advance(dt)
        return self._evaluate(self.clock.phase, cmd, self._out, self._scratch)

    def evaluate(self, phase: np.ndarray, cmd: np.ndarray,
                 out: RtmgOutput | None = None) -> RtmgOutput:
        """References at gait ``phase (N,)`` for command ``cmd (N, 3)``; no state changes.

        Commands are clipped to the limits of the parameters; a non-finite command raises
        ``ValueError`` naming the robot index. Returns fresh arrays unless ``out`` is given.
        """
        phase = np.asarray(phase, dtype=np.float64)
        if phase.ndim != 1:
            raise ValueError(f'phase must have shape (N,), got {phase.shape}')
        num = phase.shape[0]
        cmd = check_command(cmd, num)
        scratch = self._scratch if num == self.num else _Scratch(num)
        return self._evaluate(phase, cmd, out if out is not None else RtmgOutput.empty(num),
                              scratch)

    def _evaluate(self, phase: np.ndarray, cmd: np.ndarray, out: RtmgOutput,
                  buf: _Scratch) -> RtmgOutput:
        """The RTMG maths on validated input, on component planes ``(N, 6)``."""
        p = self.params
        np.maximum(cmd, self._neg_limits, out=out.cmd)
        np.minimum(out.cmd, self._limits, out=out.cmd)
        np.mod(phase, 1.0, out=out.phase)
        np.add(out.phase[:, None], LEG_PHASE_OFFSET, out=buf.leg_phase)
        np.mod(buf.leg_phase, 1.0, out=buf.leg_phase)
        np.greater_equal(buf.leg_phase, p.duty_factor, out=out.in_swing)
        self._profiles(buf, out.in_swing)
        height = self._lift_height(out.cmd)[:, None]

        # Stance velocity w = -(v + wz x r_i) at the nominal footholds.
        vx, vy, wz = out.cmd[:, 0:1], out.cmd[:, 1:2], out.cmd[:, 2:3]
        np.multiply(wz, self._feet[:, 1], out=buf.wx)
        buf.wx -= vx
        np.multiply(wz, -self._feet[:, 0], out=buf.wy)
        buf.wy -= vy
        # Body-frame offsets from the footholds (b*) and velocities (v*).
        np.multiply(buf.wx, buf.travel, out=buf.bx)
        np.multiply(buf.wy, buf.travel, out=buf.by)
        np.multiply(buf.lift, height, out=buf.bz)
        np.multiply(buf.wx, buf.rate, out=buf.vx)
        np.multiply(buf.wy, buf.rate, out=buf.vy)
        np.multiply(buf.lift_rate, height, out=buf.vz)
        for k, (offset, vel) in enumerate(((buf.bx, buf.vx), (buf.by, buf.vy), (buf.bz, buf.vz))):
            np.add(offset, self._feet[:, k], out=out.foot_pos[..., k])
            out.foot_vel[..., k] = vel

        # Leg frame: rotate (foothold - mount + offset) and the velocity; z is shared.
        buf.bx += self._feet_from_mount[:, 0]
        buf.by += self._feet_from_mount[:, 1]
        buf.bz += self._feet_from_mount[:, 2]
        yaw_rotate(buf.bx, buf.by, buf.lx, buf.ly, tmp=buf.tmp)
        yaw_rotate(buf.vx, buf.vy, buf.lvx, buf.lvy, tmp=buf.tmp)
        q3 = out.q_ref.reshape(-1, NUM_LEGS, 3)
        out.reachable[:] = solve_ik(buf.lx, buf.ly, buf.bz, q3, buf.cos_q, buf.sin_q, buf.ik_work)
        solve_joint_velocities(buf.cos_q, buf.sin_q, buf.lvx, buf.lvy, buf.vz,
                               out.qd_ref.reshape(q3.shape), buf.jv_work)
        out.base_height[:] = self._base_height
        return out

    def _profiles(self, buf: _Scratch, in_swing: np.ndarray) -> None:
        """Travel ``g``, its rate, unit lift ``k`` and its rate per leg, branch-free.

        With ``u`` (stance progress) and ``s`` (swing progress) both clipped to [0, 1],
        ``T_st (u - 1/2) + g_swing(s) - T_st/2`` is the stance travel on stance legs
        (s = 0) and the swing travel on swing legs (u = 1); rates are switched by the
        swing mask.
        """
        p = self.params
        t_st, t_sw, duty = p.stance_duration, p.swing_duration, p.duty_factor
        end = 0.5 * t_st
        ctrl = end + t_sw / 3.0
        np.divide(buf.leg_phase, duty, out=buf.u)
        np.minimum(buf.u, 1.0, out=buf.u)
        np.subtract(buf.leg_phase, duty, out=buf.s)
        buf.s *= 1.0 / (1.0 - duty)
        np.maximum(buf.s, 0.0, out=buf.s)
        np.subtract(1.0, buf.s, out=buf.one_s)
        s, one_s, s_sq, one_sq = buf.s, buf.one_s, buf.s_sq, buf.one_sq
        tmp, tmp2 = buf.tmp, buf.tmp2
        np.multiply(s, s, out=s_sq)
        np.multiply(one_s, one_s, out=one_sq)
        np.multiply(s, one_s, out=buf.lift)
        np.subtract(one_s, s, out=tmp)
        # Swing travel: end ((1-s)^3 - s^3) + 3 ctrl s (1-s) (1-2s).
        np.multiply(one_sq, one_s, out=buf.travel)
        np.multiply(s_sq, s, out=tmp2)
        buf.travel -= tmp2
        buf.travel *= end
        np.multiply(buf.lift, tmp, out=tmp2)
        tmp2 *= 3.0 * ctrl
        buf.travel += tmp2
        np.multiply(buf.u, t_st, out=tmp2)
        tmp2 -= t_st
        buf.travel += tmp2
        # Swing rate: (3 (ctrl - end) ((1-s)^2 + s^2) - 12 ctrl s (1-s)) / T_sw, and 1 in
        # stance: rate = 1 + swing (rate_swing - 1).
        np.add(one_sq, s_sq, out=buf.rate)
        buf.rate *= 3.0 * (ctrl - end)
        np.multiply(buf.lift, 12.0 * ctrl, out=tmp2)
        buf.rate -= tmp2
        buf.rate *= 1.0 / t_sw
        buf.rate -= 1.0
        buf.rate *= in_swing
        buf.rate += 1.0
        # Lift 3 s (1-s) (0 on stance legs, where s = 0) and its rate 3 (1-2s) / T_sw.
        buf.lift *= 3.0
        np.multiply(tmp, in_swing, out=buf.lift_rate)
        buf.lift_rate *= 3.0 / t_sw

    def _lift_height(self, cmd: np.ndarray) -> np.ndarray:
        """``(N,)`` swing height after the stand-still ramp (smoothstep of |cmd|/deadband)."""
        p = self.params
        if p.standstill_deadband <= 0.0:
            return np.full(cmd.shape[0], p.swing_height)
        x = cmd * self._inv_limits
        x *= x
        x = np.sqrt(x.sum(axis=1))
        np.minimum(x, 1.0, out=x)
        ramp = 3.0 - 2.0 * x
        ramp *= x
        ramp *= x
        ramp *= p.swing_height
        return ramp
