"""``driver_node``: the lifecycle node over :class:`~hexapod_driver.driver_core.DriverCore`.

Lifecycle: configure opens the port, pings and checks the servos and writes their
configuration with torque off; activate enables torque and starts the 50 Hz I/O
thread; deactivate disables torque; an unplugged adapter sends the node through
ErrorProcessing to unconfigured (``configure`` + ``activate`` reconnect). The serial
I/O runs on its own thread, never on the executor. With ``autostart`` (default) the
node configures and activates itself, so it runs without a lifecycle manager.

Topics (relative): publishes ``joint_states`` (sensor data QoS) and ``diagnostics``
(1 Hz); subscribes ``joint_effort_cmd`` (torque mode) or ``joint_position_cmd``
(position modes), reliable depth 1. Services: ``~/torque`` (std_srvs/SetBool) and
``~/reboot`` (std_srvs/Trigger).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import sys
import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hexapod_description.constants import JOINT_NAMES
from hexapod_description.ros_spin import init_without_signal_handlers, spin_until_signal
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from .bus import BusError, DxlBus, usb_latency_timer_ms
from .driver_core import (CommandError, DriverCore, DriverSettings, SafetyState,
                          SettingsError)
from .joint_map import JointMapError, default_joint_map_path, load_joint_map
from .units import UnitsError, get_model, load_models

#: name -> (default, description). Types come from the defaults.
PARAMETERS: dict[str, tuple[Any, str]] = {
    'port': ('/dev/ttyUSB0', 'serial device of the U2D2 (a /dev/serial/by-id link is best)'),
    'baud_rate': (1_000_000, 'bus baud rate (bit/s); the servos must hold the same'),
    'servo_model': ('XM430-W350', 'servo model name (units.py table)'),
    'servo_models_file': ('', 'YAML with more servo models ("" = built-in table)'),
    'joint_map_file': ('', 'joint map YAML ("" = share/hexapod_driver/config/joint_map.yaml)'),
    'control_mode': ('torque', 'torque (current mode), position or current_position'),
    'rate_hz': (50.0, 'control rate of the I/O thread (Hz)'),
    'latency_timer_ms': (1.0, 'USB latency timer assumed for reply timeouts (ms)'),
    'fast_sync_read': (True, 'use Fast Sync Read (falls back to Sync Read on failure)'),
    'command_timeout_periods': (3, 'control periods without a command before safe'),
    'bus_error_window': (5, 'consecutive failed reads tolerated before safe'),
    'damping_kd': (0.5, 'damping gain in safe (N m s/rad)'),
    'damping_duration_s': (0.5, 'damping time in safe before torque off (s)'),
    'bus_watchdog_ms': (100, 'servo-side Bus Watchdog (ms, multiple of 20; 0 = off)'),
    'shutdown_bits': (52, 'Shutdown (63) bits: 0x20 overload, 0x10 shock, 0x04 heat, ...'),
    'health_period_s': (1.0, 'period of the voltage / temperature / error poll (s)'),
    'reboot_settle_s': (0.5, 'wait after a reboot before the servos are pinged (s)'),
    'diagnostics_period_s': (1.0, 'period of the diagnostics message (s)'),
    'autostart': (True, 'configure and activate at start (no lifecycle manager needed)'),
}


def typed_value(name: str, value: Any) -> Any:
    """``value`` as the type of the parameter's default; :class:`SettingsError` if not."""
    expected = type(PARAMETERS[name][0])
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
        raise SettingsError(f'{name} must be {expected.__name__}, got {value!r}')
    return value


class ControlLoop:
    """The I/O thread: runs ``step`` every period on an absolute schedule."""

    def __init__(self, period_s: float, step: Callable[[], bool]) -> None:
        self.period_s = period_s
        self._step = step
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.starts: collections.deque[float] = collections.deque(maxlen=500)
        self.durations: collections.deque[float] = collections.deque(maxlen=500)
        self.overruns = 0

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name='dxl_io', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            start = time.monotonic()
            keep_going = self._step()
            now = time.monotonic()
            self.starts.append(start)
            self.durations.append(now - start)
            if not keep_going:
                return
            deadline += self.period_s
            if deadline < now:
                self.overruns += 1
                deadline = now
            self._stop.wait(deadline - now)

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


class DriverNode(LifecycleNode):
    """Lifecycle node: ROS interface, parameters, diagnostics; bus work in the core."""

    def __init__(self, node_name: str = 'driver_node', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        for name, (default, text) in PARAMETERS.items():
            # dynamic typing so that "-p rate_hz:=50" (an int) reaches our own check and
            # its clear message instead of an exception in the constructor
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, dynamic_typing=True))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._lock = threading.Lock()  # bus access: I/O thread vs services/transitions
        self._lifecycle = 'unconfigured'
        self._error = ''  # why the node is unconfigured, when it is for a reason
        self.core: DriverCore | None = None
        self.loop: ControlLoop | None = None
        self._command_sub: Subscription | None = None
        self._port = ''
        self._diag_seen: dict[str, int] = {}  # counters at the previous diagnostics
        self._joint_pub = self.create_publisher(JointState, 'joint_states',
                                                qos_profile_sensor_data)
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.create_service(SetBool, '~/torque', self._on_torque)
        self.create_service(Trigger, '~/reboot', self._on_reboot)
        try:
            period = min(10.0, max(0.1, self._param('diagnostics_period_s')))
        except SettingsError as exc:
            self.get_logger().error(f'{exc}; using 1 s')
            period = 1.0
        self._diag_timer = self.create_timer(period, self._publish_diagnostics)
        # the I/O thread reports a lost port through this (handled on the executor, so it
        # never races a lifecycle service call)
        self._port_lost_guard = self.create_guard_condition(self._on_port_lost)

    # --- parameters -------------------------------------------------------------------
    @property
    def autostart(self) -> bool:
        try:
            return self._param('autostart')
        except SettingsError as exc:
            self.get_logger().error(f'{exc}; not starting')
            return False

    def _param(self, name: str) -> Any:
        """The parameter's value in the type of its default (ints accepted for floats)."""
        return typed_value(name, self.get_parameter(name).value)

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        for param in params:
            if param.name not in PARAMETERS:
                continue
            try:
                typed_value(param.name, param.value)
            except SettingsError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if self._lifecycle != 'unconfigured' and param.name != 'autostart':
                return SetParametersResult(
                    successful=False,
                    reason=f'{param.name} is read at configure; clean up the node first')
        return SetParametersResult(successful=True)

    def _build_core(self) -> DriverCore:
        settings = DriverSettings(**{f.name: self._param(f.name)
                                     for f in dataclasses.fields(DriverSettings)}).validate()
        models_file = self._param('servo_models_file')
        model = get_model(self._param('servo_model'), load_models(models_file or None))
        joint_map = load_joint_map(self._param('joint_map_file') or default_joint_map_path())
        latency = self._param('latency_timer_ms')
        if not 0.0 < latency <= 255.0:
            raise SettingsError(f'latency_timer_ms = {latency}: must be in (0, 255]')
        self._port = self._param('port')
        bus = DxlBus(self._port, joint_map.id_list, model, baud_rate=self._param('baud_rate'),
                     latency_timer_ms=latency, fast_sync_read=self._param('fast_sync_read'))
        return DriverCore(bus, joint_map, model, settings)

    # --- lifecycle --------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            core = self._build_core()
        except (SettingsError, UnitsError, JointMapError, ValueError) as exc:
            return self._fail(f'invalid configuration: {exc}')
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
        self.loop = ControlLoop(core.settings.period_s, self._step)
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
        with self._lock:
            result = self._core.cycle()
        if result.port_lost:
            self._port_lost_guard.trigger()
            return False
        reading = result.reading
        if reading is not None:
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name = list(JOINT_NAMES)
            msg.position = reading.position.tolist()
            msg.velocity = reading.velocity.tolist()
            msg.effort = reading.effort.tolist()
            self._joint_pub.publish(msg)
        return True

    # --- callbacks --------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        core = self.core
        if core is None:
            return
        try:
            core.set_command(msg.name, position=msg.position, velocity=msg.velocity,
                             effort=msg.effort)
        except CommandError as exc:
            self.get_logger().warning(f'rejected {core.mode.command_topic}: {exc}',
                                      throttle_duration_sec=1.0)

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
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = self._diagnostics()
        self._diag_pub.publish(array)

    def _diagnostics(self) -> list[DiagnosticStatus]:
        name = self.get_name()  # 'driver_node: bus', the prefix diagnostic consumers match
        main = DiagnosticStatus(name=f'{name}: bus', hardware_id=self._port or 'none')
        values: dict[str, object] = {
            'lifecycle': self._lifecycle, 'port': self._port,
            'control_mode': str(self.get_parameter('control_mode').value)}
        core = self.core
        if core is None or self._lifecycle == 'unconfigured':
            main.level = DiagnosticStatus.ERROR if self._error else DiagnosticStatus.WARN
            main.message = self._error or 'unconfigured'
            main.values = _kv(values)
            return [main]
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
            'cycles': st.cycles, 'failed_cycles': st.failed_cycles,
            'consecutive_failures': st.consecutive_failures,
            'bus_error_window': core.settings.bus_error_window,
            'fast_sync_read': st.fast_sync,
            'fast_sync_failures': st.bus_stats['fast_failures'],
            'fast_sync_disabled': st.bus_stats['fast_sync_disabled'] or 'no',
            'sync_reads': st.fallback_reads,
            'timeouts': st.bus_stats['timeouts'], 'corrupt': st.bus_stats['corrupt'],
            'write_failures': st.bus_stats['write_failures'],
            'last_bus_error': st.last_bus_error,
            'rejected_commands': st.rejected_commands, 'last_rejection': st.last_rejection,
            'command_age_ms': ('none' if st.command_age_s is None
                               else round(st.command_age_s * 1000.0, 1)),
            'hardware_errors': '; '.join(
                f'{core.joints.name_of(i)} (id {i}): {", ".join(b)}'
                for i, b in sorted(st.hardware_errors.items())) or 'none',
            'usb_latency_timer_ms': usb_latency_timer_ms(self._port) or 'n/a',
        })
        main.values = _kv(values)
        if st.port_lost:
            main.level, main.message = DiagnosticStatus.ERROR, f'serial port lost: {st.port_lost}'
        elif st.state is SafetyState.SAFE:
            main.level, main.message = DiagnosticStatus.ERROR, f'safe: {st.reason}'
        elif st.hardware_errors:
            main.level = DiagnosticStatus.ERROR
            main.message = f'{st.state.value}: hardware error latched (~/reboot clears it)'
        elif st.consecutive_failures or self._recent_errors(st):
            main.level = DiagnosticStatus.WARN
            main.message = f'{st.state.value}: bus errors ({st.last_bus_error})'
        elif st.rejected_commands > self._diag_seen.get('rejected', 0):
            main.level = DiagnosticStatus.WARN
            main.message = f'{st.state.value}: rejected commands ({st.last_rejection})'
        else:
            # Plain Sync Read (parameter, old firmware, or given up at run time) is a
            # supported mode, not a fault: said in the message, not raised to WARN forever.
            read = '' if st.fast_sync else ' (plain Sync Read)'
            main.level, main.message = DiagnosticStatus.OK, f'{st.state.value}: {st.reason}{read}'
        self._diag_seen = {'failed': st.failed_cycles, 'rejected': st.rejected_commands,
                           'fast_failures': st.bus_stats['fast_failures']}
        return [main] + self._servo_statuses(name, st)

    def _recent_errors(self, st) -> bool:
        """Failed reads or fast-sync fallbacks since the previous diagnostics message."""
        return (st.failed_cycles > self._diag_seen.get('failed', 0)
                or st.bus_stats['fast_failures'] > self._diag_seen.get('fast_failures', 0))

    def _servo_statuses(self, name: str, st) -> list[DiagnosticStatus]:
        core = self._core
        out = []
        for joint, dxl_id in zip(core.joints.names, core.joints.id_list):
            status = DiagnosticStatus(name=f'{name}: {joint}',
                                      hardware_id=f'dynamixel id {dxl_id}')
            health = st.health.get(dxl_id)
            errors = st.hardware_errors.get(dxl_id)
            values = {'id': dxl_id}
            if health is not None:
                values.update({'voltage_v': health['voltage'] / 10.0,
                               'temperature_c': health['temperature'],
                               'hardware_error_status': health['hardware_error_status'],
                               'bus_watchdog': health['bus_watchdog']})
            if errors:
                status.level = DiagnosticStatus.ERROR
                status.message = 'hardware error: ' + ', '.join(errors)
            elif health is None:
                status.level, status.message = DiagnosticStatus.WARN, 'no health reading yet'
            else:
                status.level, status.message = DiagnosticStatus.OK, 'ok'
            status.values = _kv(values)
            out.append(status)
        return out


def _kv(values: dict[str, Any]) -> list[KeyValue]:
    return [KeyValue(key=k, value=str(v)) for k, v in values.items()]


def _usage() -> argparse.ArgumentParser:
    lines = [f'  {name} (default {default!r}): {text}'
             for name, (default, text) in PARAMETERS.items()]
    return argparse.ArgumentParser(
        prog='ros2 run hexapod_driver driver_node',
        usage='ros2 run hexapod_driver driver_node [--ros-args -p NAME:=VALUE ...]',
        description='Dynamixel X-series bus driver (lifecycle node): joint_states out, '
                    'joint_effort_cmd / joint_position_cmd in, ~/torque and ~/reboot.',
        epilog='parameters:\n' + '\n'.join(lines) + '\n\nconfig: share/hexapod_driver/'
               'config/driver.yaml, joint_map.yaml',
        formatter_class=argparse.RawDescriptionHelpFormatter)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run hexapod_driver driver_node``."""
    argv = list(sys.argv if args is None else args)
    _usage().parse_args(remove_ros_args(argv)[1:])  # --help exits here, before ROS
    received = init_without_signal_handlers(argv)  # Ctrl-C stops between callbacks
    node = DriverNode()
    # One executor thread (spin_until_signal's): the callbacks are short (a service waits
    # at most one I/O cycle for the bus lock), and rclpy's MultiThreadedExecutor re-yields
    # queued callbacks in a busy loop that holds the GIL (ros2/rclpy#1452), which starved
    # the I/O thread: 84 % of a core and joint_states at 22 Hz instead of 50
    # (benchmarks/bench_driver.py). The context stays valid until release() has turned
    # the torque off and said so.
    try:
        if node.autostart:
            if node.trigger_configure() == TransitionCallbackReturn.SUCCESS:
                node.trigger_activate()
        spin_until_signal(node, received)
    finally:
        node.release()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
