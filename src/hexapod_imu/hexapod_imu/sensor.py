"""The serial session with an EBIMU: open, configure, read on a thread, reconnect.

No rclpy: the session takes its serial-port factory, its clock and a sample callback as
arguments, so tests drive it against the pty emulator (or step it by hand). The reader
thread owns the port; the callback runs on that thread, once per good line.

Life cycle: DISCONNECTED -> (open, flush, set-up commands, each answered ``<ok>``) ->
STREAMING -> on a read error (unplug), or no valid sample for ``silence_timeout_s``,
close and back to DISCONNECTED; a new attempt every ``reconnect_period_s``.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import threading
import time
from typing import Any, Callable, Protocol

import serial

from hexapod_imu import protocol
from hexapod_imu.parser import ImuSample, LineAssembler, LineParser, ParserConfig, total_drops


class LinkState(str, enum.Enum):
    """Where the session is; the value is what diagnostics show."""

    DISCONNECTED = 'disconnected'
    CONFIGURING = 'configuring'
    STREAMING = 'streaming'


class SensorConfigError(RuntimeError):
    """The sensor refused, or did not answer, a set-up command."""


class SessionConfigError(ValueError):
    """A session setting that cannot work."""


class Logger(Protocol):
    """The logging calls the session makes (a ``logging.Logger`` or an rclpy logger)."""

    def info(self, message: str) -> Any: ...
    def warning(self, message: str) -> Any: ...
    def error(self, message: str) -> Any: ...
    def debug(self, message: str) -> Any: ...


#: Valid range (s) of each SessionConfig time (also the node's parameter ranges).
TIMING_BOUNDS_S: dict[str, tuple[float, float]] = {
    'reply_timeout_s': (0.01, 10.0),
    'reconnect_period_s': (0.01, 60.0),
    'silence_timeout_s': (0.05, 60.0),
    'read_timeout_s': (0.001, 1.0),
}
#: Baud rates the serial port accepts (pyserial's standard list).
STANDARD_BAUDRATES: tuple[int, ...] = tuple(serial.Serial.BAUDRATES)


@dataclasses.dataclass(frozen=True)
class SessionConfig:
    """Port and timing of the session (times in seconds)."""

    port: str
    baudrate: int = 115200
    output_period_ms: int = 20
    configure: bool = True  #: send the set-up commands on every connect
    reply_timeout_s: float = 0.5
    reconnect_period_s: float = 0.5
    silence_timeout_s: float = 1.0
    read_timeout_s: float = 0.02

    def __post_init__(self) -> None:
        if not isinstance(self.port, str) or not self.port:
            raise SessionConfigError('port must be a non-empty device path')
        if not isinstance(self.baudrate, int) or self.baudrate not in STANDARD_BAUDRATES:
            raise SessionConfigError(f'baudrate {self.baudrate!r} is not a standard baud rate')
        try:
            protocol.period_command(self.output_period_ms)
        except protocol.ProtocolError as exc:
            raise SessionConfigError(f'output_period_ms: {exc}') from None
        for name, (lo, hi) in TIMING_BOUNDS_S.items():
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or not lo <= value <= hi:
                raise SessionConfigError(f'{name} must be in [{lo}, {hi}] s, got {value!r}')
        if self.silence_timeout_s <= 2.0 * self.output_period_ms / 1000.0:
            raise SessionConfigError(
                f'silence_timeout_s ({self.silence_timeout_s}) must exceed two output periods '
                f'({2 * self.output_period_ms} ms), or every gap would look like a lost sensor')


@dataclasses.dataclass(frozen=True)
class SessionStatus:
    """A consistent snapshot of the session for diagnostics."""

    state: LinkState
    port: str
    connects: int
    disconnects: int
    lines_ok: int
    drops: dict[str, int]
    last_sample_time: float | None  #: clock time of the last good sample
    last_error: str
    bytes_read: int


class EbimuSession:
    """One EBIMU on one serial port, read on a thread of its own.

    Args:
        config: port and timing.
        parser_config: field set, remap and checks of the line parser.
        on_sample: called on the reader thread with each good sample.
        serial_factory: opens the port (``serial.Serial`` keyword arguments).
        clock: monotonic clock in seconds.
        logger: where state changes are logged.
    """

    def __init__(self, config: SessionConfig, parser_config: ParserConfig,
                 on_sample: Callable[[ImuSample], None], *,
                 serial_factory: Callable[..., serial.Serial] = serial.Serial,
                 clock: Callable[[], float] = time.monotonic,
                 logger: Logger | None = None) -> None:
        self.config = config
        self.parser_config = parser_config
        self.commands = protocol.setup_commands(parser_config.fields, config.output_period_ms)
        self._on_sample = on_sample
        self._serial_factory = serial_factory
        self._clock = clock
        self._log = logger or logging.getLogger('hexapod_imu.sensor')
        self.assembler = LineAssembler(parser_config.max_line_length)
        self.parser = LineParser(parser_config)
        self._lock = threading.Lock()
        self._port: serial.Serial | None = None
        self._state = LinkState.DISCONNECTED
        self._connects = 0
        self._disconnects = 0
        self._bytes = 0
        self._last_sample: float | None = None
        self._streaming_since = 0.0
        self._next_attempt = clock()
        self._last_error = ''
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- thread ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the reader thread (it connects, and reconnects, by itself)."""
        if self._thread is not None:
            raise RuntimeError('session already started')
        self._thread = threading.Thread(target=self._run, name='ebimu-reader', daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the reader thread and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        self._close(count_partial=False)
        self._set_state(LinkState.DISCONNECTED)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.step()
            except Exception as exc:  # noqa: BLE001 - the reader must outlive any one fault
                self._log.error(f'IMU reader fault, reconnecting: {exc!r}')
                self._disconnect(f'reader fault: {exc!r}')

    # --- one unit of work --------------------------------------------------------------
    def step(self) -> None:
        """Connect if due, else read once and hand out the good samples."""
        if self._port is None:
            now = self._clock()
            if now < self._next_attempt:
                self._stop.wait(min(self._next_attempt - now, 0.05))
                return
            self._connect()
            return
        try:
            data = self._read(self._port)
        except (serial.SerialException, OSError) as exc:
            self._disconnect(f'read failed: {exc}')
            return
        now = self._clock()
        for body in self.assembler.feed(data):
            sample = self.parser.parse(body)
            if sample is not None:
                with self._lock:
                    self._last_sample = now
                    self._last_error = ''  # kept until data proves the problem gone
                self._on_sample(sample)
        for reply in self.assembler.pop_replies():
            self._log.debug(f'IMU reply while streaming: {reply}')
        last = max(self._last_sample or 0.0, self._streaming_since)
        if now - last > self.config.silence_timeout_s:
            self._disconnect(f'no valid sample for {self.config.silence_timeout_s:.2f} s '
                             f'(drops so far: {self._nonzero_drops()})')

    def status(self) -> SessionStatus:
        """Snapshot for diagnostics (safe to call from any thread)."""
        with self._lock:
            return SessionStatus(
                state=self._state, port=self.config.port, connects=self._connects,
                disconnects=self._disconnects, lines_ok=self.parser.lines_ok,
                drops=total_drops(self.assembler.drops, self.parser.drops),
                last_sample_time=self._last_sample, last_error=self._last_error,
                bytes_read=self._bytes)

    # --- internals ---------------------------------------------------------------------
    def _read(self, port: serial.Serial) -> bytes:
        data = port.read(max(1, port.in_waiting))
        self._bytes += len(data)
        return data

    def _connect(self) -> None:
        self._set_state(LinkState.CONFIGURING)
        try:
            port = self._serial_factory(
                port=self.config.port, baudrate=self.config.baudrate,
                timeout=self.config.read_timeout_s, write_timeout=self.config.reply_timeout_s,
                exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._fail(f'cannot open {self.config.port}: {exc}')
            return
        try:
            port.reset_input_buffer()
            if self.config.configure:
                self._configure(port)
            port.write(protocol.CMD_START.encode('ascii'))
        except (serial.SerialException, OSError, SensorConfigError) as exc:
            _close_quietly(port)
            self._fail(f'set-up of {self.config.port} failed: {exc}')
            return
        self.assembler.reset(count=False)  # a line in flight across the set-up is no fault
        with self._lock:
            self._port = port
            self._connects += 1
            self._streaming_since = self._clock()
        self._set_state(LinkState.STREAMING)
        setup = ' '.join(self.commands) if self.config.configure else 'none (configure off)'
        self._log.info(f'IMU streaming from {self.config.port}; set-up: {setup}')

    def _configure(self, port: serial.Serial) -> None:
        """Stop the stream, send each set-up command and check its reply."""
        self._command(port, protocol.CMD_STOP, required=False)
        for command in self.commands:
            self._command(port, command, required=True)

    def _command(self, port: serial.Serial, command: str, required: bool) -> None:
        port.write(command.encode('ascii'))
        deadline = self._clock() + self.config.reply_timeout_s
        while self._clock() < deadline:
            self.assembler.feed(self._read(port))  # lines in the old format: not parsed
            replies = self.assembler.pop_replies()
            if replies:
                if replies[0] != protocol.REPLY_OK:
                    raise SensorConfigError(f'sensor answered {command} with {replies[0]}')
                return
            if self._stop.is_set():
                raise SensorConfigError('stopped during set-up')
        if required:
            raise SensorConfigError(
                f'no reply to {command} within {self.config.reply_timeout_s} s (is it an '
                f'EBIMU in ASCII mode at {self.config.baudrate} baud?)')

    def _disconnect(self, reason: str) -> None:
        self._close()
        with self._lock:
            self._disconnects += 1
        self._fail(reason)
        self._next_attempt = self._clock()  # try again at once: a replug may be instant

    def _fail(self, reason: str) -> None:
        with self._lock:
            repeated = reason == self._last_error
            self._last_error = reason  # until a good sample arrives
        self._set_state(LinkState.DISCONNECTED)
        self._next_attempt = self._clock() + self.config.reconnect_period_s
        (self._log.debug if repeated else self._log.warning)(f'IMU: {reason}')

    def _close(self, count_partial: bool = True) -> None:
        with self._lock:
            port, self._port = self._port, None
        if port is not None:
            _close_quietly(port)
            self.assembler.reset(count_partial)

    def _set_state(self, state: LinkState) -> None:
        with self._lock:
            self._state = state

    def _nonzero_drops(self) -> dict[str, int]:
        return {k: v for k, v in total_drops(self.assembler.drops, self.parser.drops).items()
                if v}


def _close_quietly(port: serial.Serial) -> None:
    try:
        port.close()
    except (serial.SerialException, OSError):
        pass
