"""Safety supervisor of docs/design.md §7: standby / active / safe, pure and clock-free.

Every method takes the current time as an argument (seconds on any monotonic-enough
clock: the node's ROS clock, sim time, or a number in a test), so the state machine is
tested exactly, without sleeping.

* ``standby``: no torque. Left by an explicit enable, or automatically once the inputs
  have been fresh for ``autostart_steady_s`` when ``autostart`` is set (only from the
  initial standby).
* ``active``: the policy's clipped torques are applied.
* ``safe``: damping torques ``-Kd qd`` for ``safe_damping_time``, then torque off. Entered
  from ``active`` on stale ``joint_states`` or ``imu/data`` (older than ``stale_periods``
  control periods), non-finite policy output or a fall (projected gravity z above
  ``fall_gravity_z``); from any state on a hardware error or an explicit stop. Leaving it
  takes an explicit enable, which is refused while an input is stale or the robot is down.

A stale ``cmd_vel`` (older than ``cmd_timeout``) is not a fault: the command becomes zero.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math

from hexapod_description.safety import SafetyState


class Output(str, enum.Enum):
    """What the node must send to the motors now."""

    OFF = 'off'
    POLICY = 'policy'
    DAMPING = 'damping'


class Input(str, enum.Enum):
    """Inputs whose age the supervisor tracks; values are the topic names."""

    JOINT_STATES = 'joint_states'
    IMU = 'imu/data'
    CMD_VEL = 'cmd_vel'


#: Ages are compared with this tolerance (s), so an input exactly ``stale_periods`` old on
#: a quantised (sim) clock is not declared stale by floating-point rounding.
AGE_TOLERANCE = 1e-6

#: Inputs whose staleness sends ``active`` to ``safe``.
SENSOR_INPUTS: tuple[Input, ...] = (Input.JOINT_STATES, Input.IMU)


@dataclasses.dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of the state machine (validated on construction)."""

    #: Policy step (s).
    control_period: float = 0.02
    #: A sensor older than this many control periods is stale.
    stale_periods: float = 3.0
    #: A ``cmd_vel`` older than this (s) means a zero command.
    cmd_timeout: float = 0.5
    #: Projected gravity z above this is a fall (-1 upright, 0 on the side, +1 inverted).
    fall_gravity_z: float = -0.5
    #: Damping lasts this long (s) after entering ``safe``, then torque goes off.
    safe_damping_time: float = 1.0
    #: Enable automatically once the inputs are fresh (from the initial standby only).
    autostart: bool = False
    #: Autostart only once the inputs have been fresh (and the robot upright) this long
    #: (s): a graph whose processes are still starting starves its own inputs for a while,
    #: and the policy would go active only to go safe again at once.
    autostart_steady_s: float = 0.0

    def __post_init__(self) -> None:
        checks = (
            (self.control_period > 0.0, 'control_period must be > 0'),
            (self.stale_periods >= 1.0, 'stale_periods must be >= 1'),
            (self.cmd_timeout > 0.0, 'cmd_timeout must be > 0'),
            (-1.0 <= self.fall_gravity_z <= 1.0, 'fall_gravity_z must be in [-1, 1]'),
            (self.safe_damping_time >= 0.0, 'safe_damping_time must be >= 0'),
            (self.autostart_steady_s >= 0.0, 'autostart_steady_s must be >= 0'),
        )
        values = (self.control_period, self.stale_periods, self.cmd_timeout,
                  self.fall_gravity_z, self.safe_damping_time, self.autostart_steady_s)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'supervisor thresholds must be finite: {self}')
        problems = [msg for ok, msg in checks if not ok]
        if problems:
            raise ValueError('; '.join(problems) + f' ({self})')

    @property
    def stale_after(self) -> float:
        """Age (s) beyond which a sensor input is stale."""
        return self.stale_periods * self.control_period


@dataclasses.dataclass(frozen=True)
class Transition:
    """One state change, kept for diagnostics and tests."""

    time: float
    source: SafetyState
    target: SafetyState
    reason: str


class Supervisor:
    """The standby / active / safe state machine. Not thread-safe (one executor thread)."""

    def __init__(self, config: SupervisorConfig, now: float = 0.0) -> None:
        self.config = config
        self.state = SafetyState.STANDBY
        self.reason = 'start-up'
        self.since = now
        #: Recent transitions, oldest first.
        self.history: collections.deque[Transition] = collections.deque(maxlen=64)
        self._arrival: dict[Input, float | None] = {name: None for name in Input}
        self._ready_since: float | None = None  # inputs fresh and upright since (autostart)

    # --- inputs ------------------------------------------------------------------------
    def note_input(self, name: Input, stamp: float) -> None:
        """Record that a valid ``name`` message arrived at ``stamp``."""
        self._arrival[name] = stamp

    def last_arrival(self, name: Input) -> float | None:
        """Arrival time of the latest valid ``name`` message (None: never)."""
        return self._arrival[name]

    def input_age(self, name: Input, now: float) -> float:
        """Seconds since the latest valid ``name`` message (inf when none yet)."""
        stamp = self._arrival[name]
        return math.inf if stamp is None else now - stamp

    def fresh(self, name: Input, now: float) -> bool:
        """True when ``name`` is no older than ``stale_periods`` control periods."""
        return self.input_age(name, now) <= self.config.stale_after + AGE_TOLERANCE

    def command_fresh(self, now: float) -> bool:
        """False when ``cmd_vel`` is older than ``cmd_timeout`` (use a zero command)."""
        return self.input_age(Input.CMD_VEL, now) <= self.config.cmd_timeout + AGE_TOLERANCE

    def problem(self, now: float, gravity_z: float | None) -> str | None:
        """Why the policy may not run now (a stale sensor or a fall), or None."""
        for name in SENSOR_INPUTS:
            age = self.input_age(name, now)
            if math.isinf(age):
                return f'{name.value} never received'
            if not self.fresh(name, now):
                return (f'{name.value} stale: age {age:.4f} s > '
                        f'{self.config.stale_after:.4f} s')
        if gravity_z is None or not math.isfinite(gravity_z):
            return 'no valid orientation for the fall check'
        if gravity_z > self.config.fall_gravity_z:
            return (f'fall: projected gravity z {gravity_z:.3f} > '
                    f'{self.config.fall_gravity_z:.3f}')
        return None

    def clock_jumped_back(self, now: float) -> Transition | None:
        """The clock went backwards (a sim reset): forget every input and go ``safe``.

        Arrival times from the old timeline would look fresh (negative ages), so they
        are dropped; the damping timer restarts at ``now``.
        """
        self._arrival = {name: None for name in Input}
        self.since = min(self.since, now)
        return self.stop(now, 'clock jumped back')

    # --- transitions -------------------------------------------------------------------
    def _enter(self, target: SafetyState, now: float, reason: str) -> Transition:
        transition = Transition(now, self.state, target, reason)
        self.history.append(transition)
        self.state, self.reason, self.since = target, reason, now
        return transition

    def update(self, now: float, gravity_z: float | None) -> Transition | None:
        """Per-step check: ``active`` -> ``safe`` on a problem; autostart from ``standby``."""
        if self.state is SafetyState.ACTIVE:
            problem = self.problem(now, gravity_z)
            if problem is not None:
                return self._enter(SafetyState.SAFE, now, problem)
        elif self.state is SafetyState.STANDBY and self.config.autostart:
            if self.problem(now, gravity_z) is not None:
                self._ready_since = None
                return None
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since >= self.config.autostart_steady_s - AGE_TOLERANCE:
                steady = self.config.autostart_steady_s
                return self._enter(SafetyState.ACTIVE, now, 'autostart: inputs fresh' + (
                    f' for {steady:.2f} s' if steady > 0.0 else ''))
        return None

    def enable(self, now: float, gravity_z: float | None) -> tuple[bool, str]:
        """Explicit request to go ``active``; returns (accepted, why)."""
        if self.state is SafetyState.ACTIVE:
            return True, 'already active'
        problem = self.problem(now, gravity_z)
        if problem is not None:
            return False, f'enable refused in {self.state.value}: {problem}'
        self._enter(SafetyState.ACTIVE, now, f'enable requested (from {self.state.value})')
        return True, self.reason

    def stop(self, now: float, reason: str = 'stop requested') -> Transition | None:
        """Explicit stop: ``safe`` from any state (no-op when already safe)."""
        if self.state is SafetyState.SAFE:
            return None
        return self._enter(SafetyState.SAFE, now, reason)

    def policy_fault(self, now: float, reason: str) -> Transition | None:
        """The policy produced unusable output: ``active`` -> ``safe``."""
        if self.state is not SafetyState.ACTIVE:
            return None
        return self._enter(SafetyState.SAFE, now, reason)

    def hardware_error(self, now: float, detail: str) -> Transition | None:
        """A hardware node reported an error: ``safe`` from any state."""
        return self.stop(now, f'hardware error: {detail}')

    def output(self, now: float) -> Output:
        """The torque mode for this step."""
        if self.state is SafetyState.ACTIVE:
            return Output.POLICY
        if self.state is SafetyState.SAFE and now - self.since < self.config.safe_damping_time:
            return Output.DAMPING
        return Output.OFF
