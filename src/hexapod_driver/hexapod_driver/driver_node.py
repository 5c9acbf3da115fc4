"""``driver_node``: the lifecycle node over :class:`~hexapod_driver.driver_core.DriverCore`.

Lifecycle: configure opens the port, pings and checks the servos and writes their
configuration with torque off; activate enables torque and starts the 50 Hz I/O
thread; deactivate disables torque; an unplugged adapter sends the node through
ErrorProcessing to unconfigured (``configure`` + ``activate`` reconnect). The serial
I/O runs on its own thread, never on the executor. With ``autostart`` (default) the
node configures and activates itself, so it runs without a lifecycle manager.

Topics (relative): publishes ``joint_states`` (sensor data QoS); subscribes
``joint_effort_cmd`` (torque mode) or ``joint_position_cmd`` (position modes), reliable
depth 1. Diagnostics on the absolute ``/diagnostics``. Services: ``~/torque``
(std_srvs/SetBool) and ``~/reboot`` (std_srvs/Trigger).

Parameters (:data:`PARAMETERS`) are read at configure: they may be set while the node is
unconfigured, and a set is refused once it is configured (``autostart`` excepted).
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from hexapod_description.constants import JOINT_NAMES
from hexapod_description.diagnostics import KIND_DYNAMIXEL, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.lifecycle import refuse_unavailable_transitions
from hexapod_description.params import Param, ParameterError, ParamTable
from hexapod_description.realtime import GcPauses
from hexapod_description.ros_spin import refreeze_gc, run_node
from hexapod_description.safety import SafetyState
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from .bus import SUPPORTED_BAUD_RATES, BusError, DxlBus, usb_latency_timer_ms
from .driver_core import CommandError, ControlMode, DriverCore, DriverSettings, SettingsError
from .joint_map import JointMapError, default_joint_map_path, load_joint_map
from .units import UnitsError, get_model, load_models


def _not_empty(value: str) -> str:
    """A :attr:`Param.check`: a device or model name cannot be blank."""
    if not value.strip():
        raise ValueError('must not be empty')
    return value


def _watchdog_steps(value: int) -> int:
    """A :attr:`Param.check`: the servo counts its Bus Watchdog (98) in 20 ms units."""
    if value % 20:
        raise ValueError(f'must be a multiple of 20 ms (0 = off), got {value}')
    return value


def _setting(name: str, default: Any, description: str, **valid: Any) -> Param:
    """A driver parameter: settable while unconfigured, read at configure."""
    return Param(name, default, description, read_only=False, **valid)


#: Every parameter of the node, in the order of config/driver.yaml, with the limits
#: DriverSettings.validate() holds the core to (it checks them again at configure, and
#: alone decides which Shutdown bits exist).
PARAMETERS = ParamTable(
    node='driver_node', package='hexapod_driver', executable='driver_node',
    summary='Dynamixel X-series bus driver (lifecycle node): joint_states out, joint_effort_cmd\n'
            '(torque mode) or joint_position_cmd (position modes) in, services ~/torque and\n'
            '~/reboot, statuses on /diagnostics. Parameters are read at configure: settable\n'
            'while unconfigured, refused once configured (autostart excepted). Config:\n'
            'share/hexapod_driver/config/driver.yaml, joint_map.yaml.',
    params=(
        _setting('port', '/dev/ttyUSB0',
                 'serial device of the U2D2 (a /dev/serial/by-id link is best)',
                 check=_not_empty, rule='not empty'),
        _setting('baud_rate', 1_000_000, 'bus baud rate (bit/s); the servos must hold the same',
                 choices=SUPPORTED_BAUD_RATES),
        _setting('servo_model', 'XM430-W350', 'servo model name (units.py table)',
                 check=_not_empty, rule='not empty'),
        _setting('servo_models_file', '', 'YAML with more servo models ("" = built-in table)'),
        _setting('joint_map_file', '',
                 'joint map YAML ("" = share/hexapod_driver/config/joint_map.yaml)'),
        _setting('control_mode', 'torque', 'torque (current mode), position or current_position',
                 choices=tuple(m.value for m in ControlMode)),
        _setting('rate_hz', 50.0, 'control rate of the I/O thread (Hz)',
                 low=1.0, high=1000.0),
        _setting('latency_timer_ms', 1.0, 'USB latency timer assumed for reply timeouts (ms)',
                 low=0.0, open_low=True, high=255.0),
        _setting('fast_sync_read', True,
                 'use Fast Sync Read (falls back to Sync Read on failure)'),
        _setting('startup_window_s', 0.5,
                 'silence of the bus a ping or configure outlasts before it fails (s)',
                 low=0.0, high=30.0),
        _setting('command_timeout_periods', 3, 'control periods without a command before safe',
                 low=1, high=100),
        _setting('bus_error_window', 5, 'consecutive failed reads tolerated before safe',
                 low=1, high=1000),
        _setting('damping_kd', 0.5, 'damping gain in safe (N m s/rad)', low=0.0, high=10.0),
        _setting('damping_duration_s', 0.5, 'damping time in safe before torque off (s)',
                 low=0.0, high=10.0),
        _setting('bus_watchdog_ms', 100, 'servo-side Bus Watchdog (ms; 0 = off)', low=0, high=2540,
                 check=_watchdog_steps, rule='a multiple of 20'),
        _setting('shutdown_bits', 52,
                 'Shutdown (63) bits: 0x20 overload, 0x10 shock, 0x04 heat, ...',
                 low=0, high=255),
        _setting('health_period_s', 1.0,
                 'period of the voltage / temperature / error poll (s)',
                 low=0.1, high=60.0),
        _setting('reboot_settle_s', 0.5,
                 'wait after a reboot before the servos are pinged (s)', low=0.0, high=10.0),
        _setting('write_on_arrival', False,
                 'write each command as it comes (I/O thread woken), not at the next cycle'),
        _setting('diagnostics_period_s', 1.0, 'period of the diagnostics message (s)',
                 low=0.1, high=10.0),
        _setting('autostart', True,
                 'configure and activate at start (no lifecycle manager needed)'),
    ))


def driver_settings(values: Mapping[str, Any]) -> DriverSettings:
    """The :class:`DriverSettings` of validated parameter values, checked by the driver's
    own limits (:class:`SettingsError` names the bad one)."""
    return DriverSettings(**{f.name: values[f.name]
                             for f in dataclasses.fields(DriverSettings)}).validate()


class ControlLoop:
    """The I/O thread: runs ``step`` every period on an absolute schedule; between steps,
    ``on_wake`` each time :meth:`wake` is called (a command to write now)."""

    def __init__(self, period_s: float, step: Callable[[], bool],
                 on_wake: Callable[[], None] | None = None) -> None:
        self.period_s = period_s
        self._step = step
        self._on_wake = on_wake
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.starts: collections.deque[float] = collections.deque(maxlen=500)
        self.durations: collections.deque[float] = collections.deque(maxlen=500)
        self.overruns = 0
        #: latest start of a cycle after its scheduled time (an overrun's next cycle
        #: counts from the time it would have had; the schedule restarts from it)
        self.late_max_s = 0.0
        self.late_over_5ms = 0  #: cycles that started more than 5 ms after their time
        self.duration_max_s = 0.0  #: longest cycle since start (``durations`` is a window)

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name='dxl_io', daemon=True)
        self._thread.start()

    def wake(self) -> None:
        """Run ``on_wake`` in the I/O thread as soon as it is between steps."""
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        deadline = time.monotonic()
        behind = 0.0  # how far past its own time an overrun pushed this cycle's schedule
        while not self._stop.is_set():
            start = time.monotonic()
            late = start - deadline + behind
            self.late_max_s = max(self.late_max_s, late)
            self.late_over_5ms += late > 0.005
            keep_going = self._step()
            now = time.monotonic()
            self.starts.append(start)
            self.durations.append(now - start)
            self.duration_max_s = max(self.duration_max_s, now - start)
            if not keep_going:
                return
            deadline += self.period_s
            behind = 0.0
            if deadline < now:  # start at once, and count the start as late as it is
                self.overruns += 1
                behind, deadline = now - deadline, now
            self._idle_until(deadline)

    def _idle_until(self, deadline: float) -> None:
        """Wait for the next step's time, running ``on_wake`` whenever woken."""
        while not self._stop.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            if self._wake.wait(remaining):
                self._wake.clear()
                if self._on_wake is not None and not self._stop.is_set():
                    self._on_wake()

    def rate_hz(self, window_s: float = 1.0) -> float:
        starts = list(self.starts)
        if len(starts) < 2:
            return 0.0
        recent = [t for t in starts if t >= starts[-1] - window_s]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / (recent[-1] - recent[0])


def _percentile_ms(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q) * 1000.0) if len(values) else 0.0


#: joint_states stamps remembered for timing the commands that answer them (5 periods).
READ_STAMPS_KEPT = 5


#: A cycle longer than this many periods is logged with its phases (a command timeout
#: is 3 periods: the warning comes before the trip it may cause).
SLOW_CYCLE_PERIODS = 2.0


def _phases_text(phases: Mapping[str, float]) -> str:
    """``216.7 ms at 1234.567 s: lock_wait 0.0, read 210.1, ... ms`` ('none' before a cycle)."""
    if not phases:
        return 'none'
    parts = ', '.join(f'{k} {v * 1e3:.1f}' for k, v in phases.items() if k not in ('total', 'at'))
    return f"{phases['total'] * 1e3:.1f} ms at {phases['at']:.3f} s (monotonic): {parts} ms"


def _stamp_ns(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class DriverNode(LifecycleNode):
    """Lifecycle node: ROS interface, parameters, diagnostics; bus work in the core."""

    def __init__(self, node_name: str = 'driver_node', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        refuse_unavailable_transitions(self)
        self._lock = threading.Lock()  # bus access: I/O thread vs services/transitions
        self._lifecycle = 'unconfigured'
        self._error = ''  # why the node is unconfigured, when it is for a reason
        self.core: DriverCore | None = None
        self.loop: ControlLoop | None = None
        self._command_sub: Subscription | None = None
        self._port = ''
        self._diag_seen: dict[str, int] = {}  # counters at the previous diagnostics
        #: messages counted on this side, for a receiver to compare with its own count
        self.commands_received = 0
        self.joint_states_published = 0
        #: the longest I/O step so far: the bus lock's wait, the core's cycle phases,
        #: the publish (s) and when it started; with the collector's pauses, what
        #: held up a stalled cycle
        self.slowest_step: dict[str, float] = {}
        self.gc_pauses = GcPauses().install()
        #: stamp (ns) of each recent joint_states -> when its state read started; a
        #: command may echo the stamp of the sample it answers (policy_node stepping on
        #: joint_states does)
        self._read_at: collections.OrderedDict[int, float] = collections.OrderedDict()
        self._read_at_lock = threading.Lock()  # not the bus lock: never held for a cycle
        values = PARAMETERS.declare(self, on_change=self._on_parameters_change)
        try:  # the driver's own limits: a bad -p value refuses the start, not configure
            driver_settings(values)
        except SettingsError as exc:
            raise ParameterError(str(exc)) from None
        self._joint_pub = self.create_publisher(JointState, 'joint_states',
                                                qos_profile_sensor_data)
        self._diag_pub = DiagnosticsPublisher(self)
        self.create_service(SetBool, '~/torque', self._on_torque)
        self.create_service(Trigger, '~/reboot', self._on_reboot)
        self._diag_timer = self.create_timer(values['diagnostics_period_s'],
                                             self._publish_diagnostics)
        # the I/O thread reports a lost port through this (handled on the executor, so it
        # never races a lifecycle service call)
        self._port_lost_guard = self.create_guard_condition(self._on_port_lost)

    # --- parameters -------------------------------------------------------------------
    @property
    def autostart(self) -> bool:
        return bool(self.get_parameter('autostart').value)

    def _on_parameters_change(self, values: dict[str, Any]) -> str:
        """Accept a change while unconfigured (configure reads it) if the driver's limits
        hold; once configured, refuse any change but ``autostart`` (with the reason).
        Setting a parameter to the value it already has is no change."""
        changed = [n for n in PARAMETERS.names if n != 'autostart'
                   and values[n] != self.get_parameter(n).value]
        if changed and self._lifecycle != 'unconfigured':
            verb = 'is' if len(changed) == 1 else 'are'
            return f'{", ".join(changed)} {verb} read at configure; clean up the node first'
        try:
            driver_settings(values)
        except SettingsError as exc:
            return str(exc)
        return ''

    def _build_core(self, values: Mapping[str, Any]) -> DriverCore:
        settings = driver_settings(values)
        models_file = values['servo_models_file']
        model = get_model(values['servo_model'], load_models(models_file or None))
        joint_map = load_joint_map(values['joint_map_file'] or default_joint_map_path())
        self._port = values['port']
        bus = DxlBus(self._port, joint_map.id_list, model, baud_rate=values['baud_rate'],
                     latency_timer_ms=values['latency_timer_ms'],
                     fast_sync_read=values['fast_sync_read'],
                     startup_window_s=values['startup_window_s'])
        return DriverCore(bus, joint_map, model, settings)

    # --- lifecycle --------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:  # the values as they stand now: they may have been set since the start
            values = PARAMETERS.validate({n: self.get_parameter(n).value
                                          for n in PARAMETERS.names})
            core = self._build_core(values)
        except (ParameterError, SettingsError, UnitsError, JointMapError, ValueError) as exc:
            return self._fail(f'invalid configuration: {exc}')
        period_ns = round(values['diagnostics_period_s'] * 1e9)
        if self._diag_timer.timer_period_ns != period_ns:
            self._diag_timer.timer_period_ns = period_ns
        with self._lock:
            try:
                held = core.connect()
            except BusError as exc:
                return self._fail(f'cannot start the bus on {self._port}: {exc}')
        self.core = core
        first = held[core.bus.ids[0]]
        self.get_logger().info(
            f'{len(held)} x {core.model.name} on {self._port} at '
            f'{core.bus.baud_rate} bit/s configured: {first}')
        topic = core.mode.command_topic
        self._command_sub = self.create_subscription(
            JointState, topic, self._on_command,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._error = ''
        self._lifecycle = 'inactive'
        return TransitionCallbackReturn.SUCCESS

    @property
    def _core(self) -> DriverCore:
        """``core`` where the lifecycle guarantees one (after a successful configure)."""
        assert self.core is not None, 'driver_node is not configured'
        return self.core

    def _fail(self, message: str) -> TransitionCallbackReturn:
        self.get_logger().error(message)
        self._error = message
        return TransitionCallbackReturn.FAILURE

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        core = self._core
        with self._lock:
            try:
                core.arm()
            except BusError as exc:
                return self._fail(f'activate: {exc}')
        refreeze_gc(self, 'activate')  # what configure built, before the loop's deadlines
        self.loop = ControlLoop(core.settings.period_s, self._step,
                                on_wake=self._write_arrived)
        self.loop.start()
        self._lifecycle = 'active'
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_loop()
        with self._lock:
            if self._core.port_lost:
                return TransitionCallbackReturn.ERROR
            try:
                self._core.disarm()
            except BusError as exc:
                self.get_logger().error(f'deactivate: torque off failed: {exc}')
                return TransitionCallbackReturn.ERROR
        self._lifecycle = 'inactive'
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        self._lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        self._lifecycle = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        lost = self.core.port_lost if self.core is not None else None
        self._error = (f'serial port lost: {lost}; reconnect with the lifecycle "configure" '
                       'and "activate" transitions' if lost else
                       f'error during a transition from {state.label}')
        self.get_logger().error(self._error)
        self.release()
        self._lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def _stop_loop(self) -> None:
        if self.loop is not None:
            self.loop.stop()

    def release(self) -> None:
        """Stop the thread, torque off (best effort), close the port, drop the topic."""
        self._stop_loop()
        if self.core is not None:
            with self._lock:
                self.core.disconnect()
        if self._command_sub is not None:
            self.destroy_subscription(self._command_sub)
            self._command_sub = None

    def _on_port_lost(self) -> None:
        if self._lifecycle == 'active':
            self.get_logger().error(f'serial port lost: {self._core.port_lost}')
            self.trigger_deactivate()

    # --- the I/O thread ---------------------------------------------------------------
    def _step(self) -> bool:
        asked = time.monotonic()
        with self._lock:
            locked = time.monotonic()
            result = self._core.cycle()
        if result.port_lost:
            self._port_lost_guard.trigger()
            return False
        reading = result.reading
        if reading is not None:
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            with self._read_at_lock:
                self._read_at[_stamp_ns(msg.header.stamp)] = result.read_at
                while len(self._read_at) > READ_STAMPS_KEPT:
                    self._read_at.popitem(last=False)
            msg.name = list(JOINT_NAMES)
            msg.position = reading.position.tolist()
            msg.velocity = reading.velocity.tolist()
            msg.effort = reading.effort.tolist()
            self._joint_pub.publish(msg)
            self.joint_states_published += 1
        self._account(asked, locked, result.bus_time_s)
        return True

    def _account(self, asked: float, locked: float, bus_time: float) -> None:
        """Keep the slowest step's phases; log a step over ``SLOW_CYCLE_PERIODS``."""
        done = time.monotonic()
        took = done - asked
        slow = took > SLOW_CYCLE_PERIODS * self._core.settings.period_s
        if not slow and took <= self.slowest_step.get('total', 0.0):
            return
        phases = {k: v for k, v in self._core.last_cycle.items() if k not in ('total', 'at')}
        step = {'total': took, 'at': asked, 'lock_wait': locked - asked, **phases,
                'publish': done - locked - bus_time}
        if took > self.slowest_step.get('total', 0.0):
            self.slowest_step = step
        if slow:
            self.get_logger().warning(
                f'slow cycle: {_phases_text(step)}; gc {self.gc_pauses.summary()}',
                throttle_duration_sec=1.0)

    def _write_arrived(self) -> None:
        with self._lock:
            self._core.write_arrived()

    # --- callbacks --------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        self.commands_received += 1
        core = self.core
        if core is None:
            return
        with self._read_at_lock:
            # The sample the command echoes (a policy stepping on joint_states), else the
            # newest one published before it came (a timer-driven policy used that one or,
            # rarely, an older one: then the figure is a period short).
            answers = self._read_at.get(_stamp_ns(msg.header.stamp))
            if answers is None and self._read_at:
                answers = next(reversed(self._read_at.values()))
        try:
            core.set_command(msg.name, position=msg.position, velocity=msg.velocity,
                             effort=msg.effort, answers=answers)
        except CommandError as exc:
            self.get_logger().warning(f'rejected {core.mode.command_topic}: {exc}',
                                      throttle_duration_sec=1.0)
            return
        loop = self.loop
        if core.settings.write_on_arrival and loop is not None:
            loop.wake()

    def _on_torque(self, request: SetBool.Request, response: SetBool.Response):
        if self._lifecycle != 'active' or self.core is None:
            response.success = False
            response.message = f'node is {self._lifecycle}; activate it first'
            return response
        with self._lock:
            response.success, response.message = self.core.request_torque(request.data)
        return response

    def _on_reboot(self, request: Trigger.Request, response: Trigger.Response):
        if self.core is None or self._lifecycle not in ('inactive', 'active'):
            response.success = False
            response.message = f'node is {self._lifecycle}; configure it first'
            return response
        with self._lock:
            response.success, response.message = self.core.reboot()
        return response

    # --- diagnostics ------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(self._diagnostics())

    def _diagnostics(self) -> list[Any]:
        """The ``bus`` status, then (once configured) one status per servo."""
        bus_hardware = hardware_id(KIND_DYNAMIXEL, self._port or 'none')
        values: dict[str, object] = {
            'lifecycle': self._lifecycle, 'port': self._port,
            'control_mode': str(self.get_parameter('control_mode').value)}
        core = self.core
        if core is None or self._lifecycle == 'unconfigured':
            level = Level.ERROR if self._error else Level.WARN
            return [self._diag_pub.status('bus', level, self._error or 'unconfigured', values,
                                          bus_hardware)]
        st = core.status()
        loop = self.loop
        durations = list(loop.durations) if loop is not None else []
        values.update({
            'state': st.state.value, 'reason': st.reason,
            'servo_model': core.model.name, 'baud_rate': core.bus.baud_rate,
            'rate_hz_target': core.settings.rate_hz,
            'rate_hz_measured': round(loop.rate_hz(), 2) if loop is not None else 0.0,
            'cycle_time_ms_p50': round(_percentile_ms(durations, 50), 3),
            'cycle_time_ms_p99': round(_percentile_ms(durations, 99), 3),
            'cycle_time_ms_max': round(max(durations, default=0.0) * 1000.0, 3),
            'bus_time_ms_p50': round(_percentile_ms(st.bus_time_s, 50), 3),
            'bus_time_ms_max': round(max(st.bus_time_s, default=0.0) * 1000.0, 3),
            'overruns': loop.overruns if loop is not None else 0,
            'late_max_ms': round(loop.late_max_s * 1e3, 3) if loop is not None else 0.0,
            'state_to_goal_ms_p50': round(_percentile_ms(st.state_to_goal_s, 50), 3),
            'state_to_goal_ms_p99': round(_percentile_ms(st.state_to_goal_s, 99), 3),
            'state_to_goal_ms_max': round(max(st.state_to_goal_s, default=0.0) * 1e3, 3),
            'commands_timed': len(st.state_to_goal_s),
            'cycle_time_ms_max_total': (round(loop.duration_max_s * 1e3, 3)
                                        if loop is not None else 0.0),
            'late_over_5ms': loop.late_over_5ms if loop is not None else 0,
            'slowest_cycle': _phases_text(self.slowest_step),
            'gc_pauses': self.gc_pauses.summary(),
            'commands_received': self.commands_received,
            'joint_states_published': self.joint_states_published,
            'cycles': st.cycles, 'failed_cycles': st.failed_cycles,
            'consecutive_failures': st.consecutive_failures,
            'bus_error_window': core.settings.bus_error_window,
            'fast_sync_read': st.fast_sync,
            'fast_sync_failures': st.bus_stats['fast_failures'],
            'fast_sync_disabled': st.bus_stats['fast_sync_disabled'] or 'no',
            'sync_reads': st.fallback_reads,
            'timeouts': st.bus_stats['timeouts'], 'corrupt': st.bus_stats['corrupt'],
            'write_failures': st.bus_stats['write_failures'],
            'health_reads_deferred': st.health_deferred,
            'last_bus_error': st.last_bus_error,
            'rejected_commands': st.rejected_commands, 'last_rejection': st.last_rejection,
            'command_age_ms': ('none' if st.command_age_s is None
                               else round(st.command_age_s * 1000.0, 1)),
            'hardware_errors': '; '.join(
                f'{core.joints.name_of(i)} (id {i}): {", ".join(b)}'
                for i, b in sorted(st.hardware_errors.items())) or 'none',
            'usb_latency_timer_ms': usb_latency_timer_ms(self._port) or 'n/a',
        })
        if st.port_lost:
            level, message = Level.ERROR, f'serial port lost: {st.port_lost}'
        elif st.state is SafetyState.SAFE:
            level, message = Level.ERROR, f'safe: {st.reason}'
        elif st.hardware_errors:
            level = Level.ERROR
            message = f'{st.state.value}: hardware error latched (~/reboot clears it)'
        elif st.consecutive_failures or self._recent_errors(st):
            level, message = Level.WARN, f'{st.state.value}: bus errors ({st.last_bus_error})'
        elif st.rejected_commands > self._diag_seen.get('rejected', 0):
            level = Level.WARN
            message = f'{st.state.value}: rejected commands ({st.last_rejection})'
        else:
            # Plain Sync Read (parameter, old firmware, or given up at run time) is a
            # supported mode, not a fault: said in the message, not raised to WARN forever.
            read = '' if st.fast_sync else ' (plain Sync Read)'
            level, message = Level.OK, f'{st.state.value}: {st.reason}{read}'
        self._diag_seen = {'failed': st.failed_cycles, 'rejected': st.rejected_commands,
                           'fast_failures': st.bus_stats['fast_failures']}
        bus = self._diag_pub.status('bus', level, message, values, bus_hardware)
        return [bus] + self._servo_statuses(st)

    def _recent_errors(self, st) -> bool:
        """Failed reads or fast-sync fallbacks since the previous diagnostics message."""
        return (st.failed_cycles > self._diag_seen.get('failed', 0)
                or st.bus_stats['fast_failures'] > self._diag_seen.get('fast_failures', 0))

    def _servo_statuses(self, st) -> list[Any]:
        """One status per joint, named after it, hardware_id ``dynamixel:<port>#<id>``."""
        core = self._core
        out = []
        for joint, dxl_id in zip(core.joints.names, core.joints.id_list):
            health = st.health.get(dxl_id)
            errors = st.hardware_errors.get(dxl_id)
            values: dict[str, object] = {'id': dxl_id}
            if health is not None:
                values.update({'voltage_v': health['voltage'] / 10.0,
                               'temperature_c': health['temperature'],
                               'hardware_error_status': health['hardware_error_status'],
                               'bus_watchdog': health['bus_watchdog']})
            if errors:
                level, message = Level.ERROR, 'hardware error: ' + ', '.join(errors)
            elif health is None:
                level, message = Level.WARN, 'no health reading yet'
            else:
                level, message = Level.OK, 'ok'
            out.append(self._diag_pub.status(
                joint, level, message, values,
                hardware_id(KIND_DYNAMIXEL, f'{self._port}#{dxl_id}')))
        return out

    def destroy_node(self) -> None:
        """Torque off and close the port first: run_node destroys the node on every way
        out (signal, failure), and the servos must not be left holding torque."""
        self.release()
        self.gc_pauses.remove()
        super().destroy_node()


def start_if_autostart(node: DriverNode) -> None:
    """With ``autostart``: configure, then activate if that worked. A failed configure
    (no adapter, a bad joint map) leaves the node unconfigured, alive and saying why."""
    if node.autostart and node.trigger_configure() == TransitionCallbackReturn.SUCCESS:
        node.trigger_activate()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_driver driver_node [--ros-args ...]``; the exit status (0 / 1 / 2,
    ``--help``) comes from :func:`~hexapod_description.ros_spin.run_node`.

    One executor thread (run_node's): the callbacks are short (a service waits at most one
    I/O cycle for the bus lock), and rclpy's MultiThreadedExecutor re-yields queued
    callbacks in a busy loop that holds the GIL (ros2/rclpy#1452), which starved the I/O
    thread: 84 % of a core and joint_states at 22 Hz instead of 50
    (benchmarks/bench_driver.py). The context stays valid until destroy_node() has turned
    the torque off and said so.
    """
    return run_node(PARAMETERS, DriverNode, args, start=start_if_autostart)


if __name__ == '__main__':
    raise SystemExit(main())
