"""The driver's control cycle and safety state machine, without ROS.

:class:`DriverCore` owns a :class:`~hexapod_driver.bus.DxlBus`, the joint map and the
servo model. The node calls :meth:`DriverCore.cycle` at the control rate from its I/O
thread and hands it the commands it receives; tests drive it directly with an
emulator and a fake clock. Safety states (the stack's one
:class:`~hexapod_description.safety.SafetyState`) follow docs/design.md §7:

* ``standby``: torque off, no fault (after configure, after a reboot).
* ``active``: torque on; the latest command is applied every cycle (with
  ``write_on_arrival``, as soon as it comes, by :meth:`DriverCore.write_arrived` from the
  I/O thread, and the cycle does not write it again). Until the first command after
  arming, torque commands are 0 (position mode: hold the pose).
* ``safe``: entered on a stale command (no command for ``command_timeout_periods``),
  on bus errors beyond the tolerated window, on a hardware error (alert bit) or a
  bus-watchdog error, or on an explicit stop; commands damping ``-Kd qd`` for
  ``damping_duration_s`` (position mode: holds the pose), then torque off. It is
  latched: only an explicit :meth:`request_torque` (or a reboot) leaves it.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import logging
import math
import time
from typing import Callable, Sequence

import numpy as np
from hexapod_description.constants import JOINT_NAMES
from hexapod_description.joint_command import (CommandError, parse_effort_command,
                                               parse_position_command)
from hexapod_description.safety import SafetyState

from . import protocol as p
from .bus import (HEALTH_PARTS, BusError, CommError, DxlBus, PortLostError, ServoConfig,
                  ServoError)
from .joint_map import JointMap
from .units import ServoModel

LOG = logging.getLogger('hexapod_driver.core')


class ControlMode(str, enum.Enum):
    """Driver control mode -> servo Operating Mode (11)."""

    TORQUE = 'torque'  #: current control (0): joint_effort_cmd
    POSITION = 'position'  #: position control (3): joint_position_cmd
    CURRENT_POSITION = 'current_position'  #: current-based position (5)

    @property
    def operating_mode(self) -> int:
        return {ControlMode.TORQUE: p.OperatingMode.CURRENT,
                ControlMode.POSITION: p.OperatingMode.POSITION,
                ControlMode.CURRENT_POSITION: p.OperatingMode.CURRENT_BASED_POSITION}[self]

    @property
    def command_topic(self) -> str:
        return 'joint_effort_cmd' if self is ControlMode.TORQUE else 'joint_position_cmd'


class SettingsError(ValueError):
    """A driver setting is out of range (the message names it)."""


@dataclasses.dataclass(frozen=True)
class DriverSettings:
    """Settings of the control cycle (ROS parameters of the same names)."""

    rate_hz: float = 50.0
    control_mode: str = 'torque'
    command_timeout_periods: int = 3
    bus_error_window: int = 5
    damping_kd: float = 0.5
    damping_duration_s: float = 0.5
    bus_watchdog_ms: int = 100
    shutdown_bits: int = 52
    health_period_s: float = 1.0
    reboot_settle_s: float = 0.5
    write_on_arrival: bool = False

    def validate(self) -> 'DriverSettings':
        def need(ok: bool, name: str, rule: str) -> None:
            if not ok:
                raise SettingsError(f'{name} = {getattr(self, name)!r}: {rule}')
        need(math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 1000.0, 'rate_hz',
             'must be in [1, 1000] Hz')
        need(self.control_mode in {m.value for m in ControlMode}, 'control_mode',
             f'must be one of {[m.value for m in ControlMode]}')
        need(1 <= self.command_timeout_periods <= 100, 'command_timeout_periods',
             'must be in [1, 100]')
        need(1 <= self.bus_error_window <= 1000, 'bus_error_window', 'must be in [1, 1000]')
        need(math.isfinite(self.damping_kd) and 0.0 <= self.damping_kd <= 10.0, 'damping_kd',
             'must be in [0, 10] N m s/rad')
        need(math.isfinite(self.damping_duration_s) and 0.0 <= self.damping_duration_s <= 10.0,
             'damping_duration_s', 'must be in [0, 10] s')
        need(self.bus_watchdog_ms == 0 or (20 <= self.bus_watchdog_ms <= 2540
                                           and self.bus_watchdog_ms % 20 == 0),
             'bus_watchdog_ms', 'must be 0 (off) or a multiple of 20 in [20, 2540]')
        need(0 <= self.shutdown_bits <= 0xFF and not self.shutdown_bits & ~sum(
            p.HARDWARE_ERROR_BITS), 'shutdown_bits',
            f'must combine the bits {sorted(p.HARDWARE_ERROR_BITS)}')
        need(math.isfinite(self.health_period_s) and 0.1 <= self.health_period_s <= 60.0,
             'health_period_s', 'must be in [0.1, 60] s')
        need(math.isfinite(self.reboot_settle_s) and 0.0 <= self.reboot_settle_s <= 10.0,
             'reboot_settle_s', 'must be in [0, 10] s')
        return self

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def mode(self) -> ControlMode:
        return ControlMode(self.control_mode)


@dataclasses.dataclass
class JointReading:
    """Joint-space state of one cycle, arrays in ``JOINT_NAMES`` order."""

    position: np.ndarray  #: rad
    velocity: np.ndarray  #: rad/s
    effort: np.ndarray  #: N m (from Present Current through the torque model)
    method: str  #: 'fast' or 'sync'


@dataclasses.dataclass
class CycleResult:
    reading: JointReading | None
    state: SafetyState
    bus_time_s: float
    port_lost: str | None = None
    read_at: float = 0.0  #: when this cycle's state read started (the core's clock)


@dataclasses.dataclass
class DriverStatus:
    """A snapshot for the diagnostics."""

    state: SafetyState
    reason: str
    connected: bool
    port_lost: str | None
    cycles: int
    failed_cycles: int
    consecutive_failures: int
    fallback_reads: int
    rejected_commands: int
    last_rejection: str
    last_bus_error: str
    bus_stats: dict
    hardware_errors: dict[int, list[str]]
    health: dict[int, dict[str, int]]
    bus_time_s: list[float]
    command_age_s: float | None
    fast_sync: bool
    #: state read start -> end of the Goal Current write computed from it (s), per command
    state_to_goal_s: list[float] = dataclasses.field(default_factory=list)
    #: the longest cycle so far by phase (``DriverCore.slowest_cycle``)
    slowest_cycle: dict[str, float] = dataclasses.field(default_factory=dict)
    #: health reads left to a later cycle, the cycle being past ``HEALTH_BUDGET``
    health_deferred: int = 0


#: The parts of a control cycle, in order: the state read, the safety supervision and
#: watchdog, the goal write, the health poll.
CYCLE_PHASES = ('read', 'supervise', 'write', 'health')
#: The health poll's read runs only in a cycle that has used less than this share of its
#: period: a state read that waited out a timeout (~17 ms at 4 Mbps) leaves it to the next
#: cycle instead of turning one slow read into an overrun (session-22 soak: 24.7 ms =
#: read 16.5 + health 7.1). The poll is due once a second; a cycle's delay costs it nothing.
HEALTH_BUDGET = 0.5


class DriverCore:
    """Control cycle, safety state machine and service actions over one bus."""

    def __init__(self, bus: DxlBus, joint_map: JointMap, model: ServoModel,
                 settings: DriverSettings, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if bus.ids != joint_map.id_list:
            raise SettingsError(f'bus IDs {bus.ids} do not follow the joint map '
                                f'{joint_map.id_list}')
        too_strong = [n for n, t in zip(joint_map.names, joint_map.torque_limit)
                      if t > model.max_torque]
        if too_strong:
            raise SettingsError(f'torque_limit of {too_strong} exceeds what a {model.name} '
                                f'can be asked for ({model.max_torque:.2f} N m)')
        self.bus = bus
        self.joints = joint_map
        self.model = model
        self.settings = settings.validate()
        self.mode = settings.mode
        self._clock = clock
        self._sleep = sleep
        self.state = SafetyState.STANDBY
        self.reason = 'not configured'
        self.torque_enabled = False
        self.port_lost: str | None = None
        #: latest command, its velocity feed-forward, its arrival time and when the state
        #: read it answers started (None: unknown), swapped as one tuple so the I/O thread
        #: never sees half of an update
        self._latest: tuple[np.ndarray, np.ndarray | None, float, float | None] | None = None
        self._command: np.ndarray | None = None
        #: the command the last successful goal write carried (``write_on_arrival``: the
        #: cycle does not write it again)
        self._written: np.ndarray | None = None
        #: the read the command being written answers, until its first write is timed
        self._answers: float | None = None
        self._state_to_goal: collections.deque[float] = collections.deque(maxlen=3000)
        self._armed_at = 0.0
        #: the servos' Bus Watchdog is still to be set by the control loop (see arm())
        self._watchdog_due = False
        self._safe_since: float | None = None
        self._hold_position: np.ndarray | None = None
        self._last_reading: JointReading | None = None
        self._last_health = -math.inf
        #: the reads of the health poll in progress still to make, and what they gave
        self._health_due: list[str] = []
        self._health_reads: dict[int, dict[str, int]] = {}
        self.health: dict[int, dict[str, int]] = {}
        self.hardware_errors: dict[int, list[str]] = {}
        self.cycles = 0
        self.failed_cycles = 0
        self.health_deferred = 0
        self.consecutive_failures = 0
        self.rejected_commands = 0
        self.last_rejection = ''
        self._bus_times: collections.deque[float] = collections.deque(maxlen=200)
        #: the longest cycle so far, split into :data:`CYCLE_PHASES` (s), with its
        #: ``total`` and start time ``at``: which part of a stalled cycle took the time
        self.slowest_cycle: dict[str, float] = {}
        self.last_cycle: dict[str, float] = {}  #: the same for the latest cycle
        # current limit per servo from the joint torque limit (the servo clips too)
        amps = self.joints.torque_limit / model.torque_constant
        limits = np.minimum(np.ceil(amps / model.current_unit), model.current_limit_max)
        self.current_limit = {int(i): int(c) for i, c in zip(self.joints.ids, limits)}

    # --- configuration ----------------------------------------------------------------
    @property
    def servo_config(self) -> ServoConfig:
        return ServoConfig(operating_mode=self.mode.operating_mode,
                           current_limit=self.current_limit,
                           shutdown=self.settings.shutdown_bits,
                           bus_watchdog=self.settings.bus_watchdog_ms // 20)

    def connect(self) -> dict[int, dict[str, int]]:
        """Open the port, ping and check the servos, write the configuration.

        Returns what the servos hold after the read-back; raises :class:`BusError`.
        """
        self.port_lost = None
        self.bus.open()
        try:
            self.bus.ping_all()
            held = self.bus.configure(self.servo_config)
        except BusError:
            self.bus.close()
            raise
        self.torque_enabled = False
        self._enter(SafetyState.STANDBY, 'configured, torque off')
        return held

    def disconnect(self) -> None:
        """Best-effort torque off, then close the port."""
        if self.bus.is_open and self.torque_enabled and not self.port_lost:
            try:
                self.bus.set_torque(False)
            except BusError as exc:
                LOG.warning('torque off before closing failed: %s', exc)
        self.torque_enabled = False
        self.bus.close()

    # --- states -----------------------------------------------------------------------
    def _enter(self, state: SafetyState, reason: str) -> None:
        if state != self.state or reason != self.reason:
            log = LOG.error if state is SafetyState.SAFE else LOG.info
            log('%s: %s', state.value, reason)
        self.state = state
        self.reason = reason

    def _enter_safe(self, reason: str) -> None:
        if self.state is SafetyState.SAFE:
            return
        self._safe_since = self._clock()
        self._enter(SafetyState.SAFE, reason)

    def arm(self) -> None:
        """Torque on with a fresh command watchdog: standby/safe -> active.

        Checks that no hardware error is latched, clears a bus-watchdog error, and in
        position mode sets Goal Position to the present position first.

        The Bus Watchdog is switched off here and set again by the next :meth:`cycle`, in
        one Sync Write to all servos: set before torque on, it counted from each servo's
        own enable write, so the first servos expired whenever the enable writes and the
        control loop's start took longer than the watchdog (seen at start-up on a loaded
        host). Until then the servos hold Goal Current 0 (or the present position).
        """
        latched = self._latched_errors()
        if latched:
            self.hardware_errors = latched
            raise ServoError('hardware error latched, reboot required: '
                             + self._describe_hw(latched), next(iter(latched)), p.ALERT_BIT)
        self.hardware_errors = {}
        self.bus.rearm_watchdog(0)
        with_position = self.mode is not ControlMode.TORQUE
        if with_position:
            reading = self.bus.read_state()
            self.bus.sync_write('goal_position', reading.position)
            self._hold_position = self._joint_reading(reading).position
        else:
            self.bus.sync_write('goal_current', [0] * len(self.bus.ids))
        self.bus.set_torque(True)
        self.torque_enabled = True
        self._watchdog_due = self.settings.bus_watchdog_ms > 0
        self._latest = None
        self._command = self._written = None
        self._armed_at = self._clock()
        self._safe_since = None
        self.consecutive_failures = 0
        self._enter(SafetyState.ACTIVE, f'torque on, waiting for {self.mode.command_topic}')

    def disarm(self) -> None:
        """Torque off now: -> standby (lifecycle deactivate)."""
        try:
            self.bus.set_torque(False)
        finally:
            self.torque_enabled = False
        self._enter(SafetyState.STANDBY, 'torque off')

    def request_torque(self, enable: bool) -> tuple[bool, str]:
        """The ``~/torque`` service: on = arm (leaves safe); off = explicit stop."""
        if not self.bus.is_open or self.port_lost:
            return False, f'not connected ({self.port_lost or "port closed"})'
        if not enable:
            if self.state is SafetyState.ACTIVE:
                self._enter_safe('torque off requested')
                return True, 'damping, then torque off'
            return True, f'already {self.state.value} with torque ' + (
                'on (damping)' if self.torque_enabled else 'off')
        try:
            self.arm()
        except BusError as exc:
            return False, f'cannot enable torque: {exc}'
        return True, self.reason

    def reboot(self) -> tuple[bool, str]:
        """The ``~/reboot`` service: reboot all servos (clears hardware errors)."""
        if not self.bus.is_open or self.port_lost:
            return False, f'not connected ({self.port_lost or "port closed"})'
        if self.torque_enabled:
            return False, 'torque is on: call ~/torque false (or deactivate) first'
        try:
            try:
                self.bus.reboot()
            except CommError as exc:  # a lost reply: the ping below tells
                LOG.warning('reboot: %s; checking the servos anyway', exc)
            self._sleep(self.settings.reboot_settle_s)
            self._ping_until_back(max(2.0, 4 * self.settings.reboot_settle_s))
            self.bus.configure(self.servo_config)
            latched = self._latched_errors()
        except BusError as exc:
            self._enter_safe(f'reboot failed: {exc}')
            return False, f'reboot failed: {exc}'
        self.hardware_errors = latched
        if latched:
            self._enter_safe('hardware error persists after reboot: '
                             + self._describe_hw(latched))
            return False, self.reason
        self._enter(SafetyState.STANDBY, 'rebooted, torque off')
        return True, 'servos rebooted and configured; torque off'

    def _ping_until_back(self, patience_s: float, step_s: float = 0.1) -> None:
        """Ping until every servo answers after a reboot (boot times vary), for up to
        ``patience_s`` of waits; then the last :class:`CommError` propagates."""
        for _ in range(int(patience_s / step_s)):
            try:
                self.bus.ping_all()
                return
            except CommError:
                self._sleep(step_s)
        self.bus.ping_all()

    def _latched_errors(self) -> dict[int, list[str]]:
        """Hardware Error Status of every servo, decoded, for those that have one."""
        latched = {}
        for dxl_id in self.bus.ids:
            bits = self.bus.read_item(dxl_id, 'hardware_error_status')
            if bits:
                latched[dxl_id] = p.decode_hardware_error(bits)
        return latched

    # --- commands ---------------------------------------------------------------------
    def set_command(self, names: Sequence[str], *, position: Sequence[float] = (),
                    velocity: Sequence[float] = (), effort: Sequence[float] = (),
                    answers: float | None = None) -> None:
        """Store a JointState command (effort in torque mode, position + optional velocity
        feed-forward otherwise). Every field is checked, even one this mode ignores: a
        message with a NaN or a mismatched array anywhere is rejected whole (design §3).

        ``answers``: when the state read the command was computed from started (a
        cycle's ``read_at``); its first write is then timed from there (the state-to-goal
        latency of :meth:`status`)."""
        try:
            if self.mode is ControlMode.TORQUE:
                command = parse_effort_command(names, position, velocity, effort).effort
                feed_forward = None
            else:
                target = parse_position_command(names, position, velocity, effort)
                command, feed_forward = target.position, target.velocity
        except CommandError as exc:
            self.rejected_commands += 1
            self.last_rejection = str(exc)
            raise
        self._latest = (command, feed_forward, self._clock(), answers)

    # --- the cycle --------------------------------------------------------------------
    def _joint_reading(self, raw) -> JointReading:
        m, j = self.model, self.joints
        return JointReading(position=j.joint_position(m.position_to_rad(raw.position)),
                            velocity=j.joint_rate(m.velocity_to_rad_s(raw.velocity)),
                            effort=j.joint_rate(m.current_to_torque(raw.current)),
                            method=raw.method)

    def cycle(self) -> CycleResult:
        """Read, check, command: one control period. Never raises for bus faults."""
        start = self._clock()
        if self.port_lost or not self.bus.is_open:
            return CycleResult(None, self.state, 0.0, self.port_lost or 'port closed')
        marks = [start]
        try:
            reading = self._read(start)
            marks.append(self._clock())
            self._supervise(start, reading)
            self._set_watchdog()
            marks.append(self._clock())
            self._write(start, reading)
            marks.append(self._clock())
            if marks[-1] - start < HEALTH_BUDGET * self.settings.period_s:
                self._health_step(start)
            else:
                self.health_deferred += 1
        except PortLostError as exc:
            self._lose_port(exc)
            return CycleResult(None, self.state, self._clock() - start, self.port_lost)
        marks.append(self._clock())
        bus_time = marks[-1] - start
        self._bus_times.append(bus_time)
        self.last_cycle = {'total': bus_time, 'at': start, **{
            phase: b - a for phase, a, b in zip(CYCLE_PHASES, marks, marks[1:])}}
        if bus_time > self.slowest_cycle.get('total', 0.0):
            self.slowest_cycle = self.last_cycle
        self.cycles += 1
        return CycleResult(reading, self.state, bus_time, read_at=start)

    def write_arrived(self) -> bool:
        """With ``write_on_arrival``: write the command that came since the last goal
        write now, between cycles (from the I/O thread, which the node wakes on each
        command), so it lands a controller step after the state it answers instead of in
        the next cycle. True if it was written; nothing happens in ``standby`` or ``safe``,
        before the first cycle after arming (the Bus Watchdog is not yet set) or without
        a new command."""
        if not (self.settings.write_on_arrival and self.torque_enabled
                and self.state is SafetyState.ACTIVE and not self._watchdog_due
                and not self.port_lost and self.bus.is_open):
            return False
        now = self._clock()
        self._supervise(now, None)
        if self.state is not SafetyState.ACTIVE or self._command is None \
                or self._command is self._written:
            return False
        try:
            self._write(now, None)
        except PortLostError as exc:
            self._lose_port(exc)
            return False
        return self._command is self._written

    def _lose_port(self, exc: PortLostError) -> None:
        self.port_lost = str(exc)
        self.torque_enabled = False
        self._enter_safe(f'serial port lost: {exc}')

    def _read(self, now: float) -> JointReading | None:
        try:
            raw = self.bus.read_state()
        except CommError as exc:
            self.failed_cycles += 1
            self.consecutive_failures += 1
            if self.consecutive_failures >= self.settings.bus_error_window:
                self._enter_safe(f'bus errors: {self.consecutive_failures} consecutive failed '
                                 f'reads ({self._name_ids(exc.ids)}): {exc}')
            return None
        self.consecutive_failures = 0
        reading = self._joint_reading(raw)
        self._last_reading = reading
        alerts = [i for i in raw.alert_ids(self.bus.ids) if i not in self.hardware_errors]
        if alerts:
            self._on_alert(alerts)
        return reading

    def _on_alert(self, ids: Sequence[int]) -> None:
        found = {}
        for dxl_id in ids:
            try:
                bits = self.bus.read_item(dxl_id, 'hardware_error_status', retries=0)
            except (CommError, ServoError) as exc:
                found[dxl_id] = [f'unreadable ({exc})']
                continue
            found[dxl_id] = p.decode_hardware_error(bits) or ['alert bit without error bits']
        self.hardware_errors.update(found)
        self._enter_safe('hardware error: ' + self._describe_hw(found))

    def _supervise(self, now: float, reading: JointReading | None) -> None:
        latest = self._latest
        if self.state is not SafetyState.ACTIVE or latest is None:
            return
        if latest[2] < self._armed_at:
            return  # a command from before arming does not count
        if self._command is None:
            self._enter(SafetyState.ACTIVE, f'torque on, following {self.mode.command_topic}')
        if self._command is not latest[0]:
            self._answers = latest[3]
        self._command = latest[0]
        age = now - latest[2]
        if age > self.settings.command_timeout_periods * self.settings.period_s:
            self._enter_safe(f'{self.mode.command_topic} stale: no command for '
                             f'{age * 1000:.0f} ms (limit {self.settings.command_timeout_periods}'
                             f' periods)')

    def _set_watchdog(self) -> None:
        """The first cycle after :meth:`arm` sets every servo's Bus Watchdog at once."""
        if not (self._watchdog_due and self.torque_enabled):
            return
        units = self.settings.bus_watchdog_ms // 20
        try:
            self.bus.sync_write('bus_watchdog', [units] * len(self.bus.ids))
        except CommError as exc:
            LOG.warning('bus watchdog not set (%s); again next cycle', exc)
            return
        self._watchdog_due = False

    def _write(self, now: float, reading: JointReading | None) -> None:
        if not self.torque_enabled:
            return
        if self.state is SafetyState.SAFE:
            if now - (self._safe_since or now) >= self.settings.damping_duration_s:
                try:
                    still_on = self.bus.torque_off_fast()
                except CommError as exc:
                    LOG.warning('safe: torque off not confirmed (%s); again next cycle', exc)
                    return
                if still_on:
                    LOG.warning('safe: torque still on at %s; again next cycle',
                                self._name_ids(still_on))
                    return
                self.torque_enabled = False
                LOG.info('safe: torque off after damping')
                return
            self._write_damping(reading)
            return
        if self.settings.write_on_arrival and self._command is not None \
                and self._command is self._written:
            return  # on the bus since it came
        if self.mode is ControlMode.TORQUE:
            tau = self._command if self._command is not None else np.zeros(len(JOINT_NAMES))
            self._write_torque(tau)
        else:
            goal = self._command if self._command is not None else self._hold_position
            if goal is not None:
                self._write_position(goal)

    def _write_damping(self, reading: JointReading | None) -> None:
        if self.mode is ControlMode.TORQUE:
            last = reading or self._last_reading
            velocity = last.velocity if last is not None else np.zeros(len(JOINT_NAMES))
            self._write_torque(-self.settings.damping_kd * velocity)
        else:
            last = reading or self._last_reading
            if last is not None:
                if self._hold_position is None or self._command is not None:
                    self._hold_position = last.position.copy()
                    self._command = None
                self._write_position(self._hold_position)

    def goal_current(self, tau_joint: np.ndarray) -> np.ndarray:
        """Goal Current raw values (bus ID order) of joint torques, clipped."""
        tau = self.joints.clip_torque(tau_joint)
        raw = self.model.torque_to_current(self.joints.horn_rate(tau))
        limit = np.array([self.current_limit[int(i)] for i in self.joints.ids])
        return np.clip(raw, -limit, limit)

    def goal_position(self, q_joint: np.ndarray) -> np.ndarray:
        """Goal Position raw values of joint angles (clipped to the encoder range)."""
        raw = self.model.rad_to_position(self.joints.horn_position(q_joint))
        return np.clip(raw, 0, self.model.position_resolution - 1)

    def _write_torque(self, tau: np.ndarray) -> None:
        if self._sync_write('goal_current', self.goal_current(tau)):
            self._wrote(tau)

    def _write_position(self, q: np.ndarray) -> None:
        if self._sync_write('goal_position', self.goal_position(q)):
            self._wrote(q)

    def _wrote(self, goal: np.ndarray) -> None:
        """A goal write succeeded: time the command it carried, once."""
        if goal is not self._command:
            return
        self._written = goal
        if self._answers is not None:
            self._state_to_goal.append(self._clock() - self._answers)
            self._answers = None

    def _sync_write(self, name: str, values: np.ndarray) -> bool:
        """Write one item of every servo; False (logged) if the bus failed."""
        try:
            self.bus.sync_write(name, values)
        except CommError as exc:
            LOG.warning('%s', exc)
            return False
        return True

    def _health_step(self, now: float) -> None:
        """One read of the health poll per cycle, a poll every ``health_period_s``; the
        latched-error and watchdog checks run on the whole poll, once it is in. A failed
        read drops the poll (the previous one stays) until the next period."""
        if not self._health_due:
            if now - self._last_health < self.settings.health_period_s:
                return
            self._last_health = now
            self._health_due, self._health_reads = list(HEALTH_PARTS), {}
        part = self._health_due.pop(0)
        try:
            values = self.bus.read_health_part(part)
        except CommError as exc:
            LOG.debug('health poll failed: %s', exc)
            self._health_due = []
            return
        for dxl_id, read in values.items():
            self._health_reads.setdefault(dxl_id, {}).update(read)
        if not self._health_due:
            self.health = self._health_reads
            self._check_health()

    def _check_health(self) -> None:
        latched = {i: p.decode_hardware_error(h['hardware_error_status'])
                   for i, h in self.health.items() if h['hardware_error_status']}
        if latched:
            self.hardware_errors.update(latched)
            if self.torque_enabled:
                self._enter_safe('hardware error: ' + self._describe_hw(latched))
        expired = [i for i, h in self.health.items() if h['bus_watchdog'] == -1]
        if expired and self.state is SafetyState.ACTIVE:
            self._enter_safe(f'bus watchdog expired on {self._name_ids(expired)}')

    # --- reporting --------------------------------------------------------------------
    def _name_ids(self, ids: Sequence[int]) -> str:
        names = []
        for dxl_id in ids:
            try:
                names.append(f'{self.joints.name_of(dxl_id)} (id {dxl_id})')
            except KeyError:
                names.append(f'id {dxl_id}')
        return ', '.join(names) if names else 'all servos'

    def _describe_hw(self, found: dict[int, list[str]]) -> str:
        return '; '.join(f'{self._name_ids([i])}: {", ".join(bits)}'
                         for i, bits in sorted(found.items()))

    def status(self) -> DriverStatus:
        now = self._clock()
        return DriverStatus(
            state=self.state, reason=self.reason, connected=self.bus.is_open,
            port_lost=self.port_lost, cycles=self.cycles, failed_cycles=self.failed_cycles,
            consecutive_failures=self.consecutive_failures,
            fallback_reads=self.bus.stats.sync_reads,
            rejected_commands=self.rejected_commands, last_rejection=self.last_rejection,
            last_bus_error=self.bus.stats.last_error,
            bus_stats=dataclasses.asdict(self.bus.stats),
            hardware_errors=dict(self.hardware_errors), health=dict(self.health),
            bus_time_s=list(self._bus_times),
            command_age_s=None if self._latest is None else now - self._latest[2],
            fast_sync=self.bus.use_fast_sync, state_to_goal_s=list(self._state_to_goal),
            slowest_cycle=dict(self.slowest_cycle), health_deferred=self.health_deferred)
