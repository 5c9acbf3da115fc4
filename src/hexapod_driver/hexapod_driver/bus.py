"""The dynamixel-sdk layer: one bus of X-series servos behind a serial port.

:class:`DxlBus` takes a port name and (optionally) the SDK objects, so tests hand it a
pty from the emulator and production hands it ``/dev/ttyUSB0``; it imports no rclpy.
It pings and checks the servos, writes the start-up configuration with torque off and
reads it back, and per control cycle does one Fast Sync Read of Present Current,
Velocity and Position (falling back to a plain Sync Read) and one Sync Write of Goal
Current or Goal Position. Every failure raises a :class:`BusError` subclass that says
which servo and which transaction; nothing returns a plausible 0 for a failed read.

Why not ``GroupSyncRead.fastSyncRead()`` alone: it keeps the data and drops the
per-device error byte, whose alert bit is how a hardware error shows up within one
cycle. So the group object builds and sends the instruction, and the status packet is
received with ``fastSyncReadRx`` / ``readRx`` of the packet handler, which keep it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import pathlib
import termios
import time
from typing import Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np
import serial
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, BROADCAST_ID,
                           GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler)
from dynamixel_sdk.protocol2_packet_handler import (PKT_ERROR, PKT_ID, PKT_INSTRUCTION,
                                                    PKT_LENGTH_H, PKT_LENGTH_L,
                                                    PKT_PARAMETER0, Protocol2PacketHandler)

from . import protocol as p
from .units import ServoModel

LOG = logging.getLogger('hexapod_driver.bus')
#: Exceptions that mean the serial device itself is gone (unplugged, pty closed).
_PORT_EXCEPTIONS = (serial.SerialException, OSError, termios.error)
#: Bus rates (bit/s) an X-series servo can hold in Baud Rate (8) and dynamixel-sdk's
#: ``PortHandler.setBaudRate`` opens: it refuses 4.5 Mbit/s (not in its ``getCFlagBaud``).
SUPPORTED_BAUD_RATES: tuple[int, ...] = tuple(
    sorted(rate for rate in p.BAUD_RATE_VALUES.values() if rate != 4_500_000))


class BusError(Exception):
    """Base of every bus failure."""


class PortError(BusError):
    """The port cannot be opened or configured."""


class PortLostError(BusError):
    """An open port failed at the OS level: the adapter is unplugged or the pty closed."""


class CommError(BusError):
    """A transaction got no valid reply (timeout, corrupt packet) from ``ids``."""

    def __init__(self, message: str, ids: Sequence[int] = (), kind: str = 'comm') -> None:
        super().__init__(message)
        self.ids = tuple(ids)
        self.kind = kind  #: 'timeout', 'corrupt', 'tx' or 'comm'


class ServoError(BusError):
    """A servo answered with an error number in its status packet."""

    def __init__(self, message: str, dxl_id: int, error: int) -> None:
        super().__init__(message)
        self.dxl_id = dxl_id
        self.error = error


class ModelMismatchError(BusError):
    """A servo reports another model number than the configured model."""


class ConfigVerifyError(BusError):
    """A configuration item does not read back as written."""


@dataclasses.dataclass(frozen=True)
class ServoConfig:
    """What :meth:`DxlBus.configure` writes with torque off (per-ID current limit)."""

    operating_mode: int
    current_limit: Mapping[int, int]  #: id -> Current Limit (38) raw
    shutdown: int = 52
    bus_watchdog: int = 0  #: 20 ms units, 0 = off
    return_delay_time: int = 0


@dataclasses.dataclass
class StateReading:
    """Raw present values of one cycle, arrays in the bus's ID order."""

    current: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    errors: np.ndarray  #: status error byte per servo
    method: str  #: 'fast' or 'sync'

    def alert_ids(self, ids: Sequence[int]) -> list[int]:
        return [i for i, e in zip(ids, self.errors) if e & p.ALERT_BIT]


@dataclasses.dataclass
class BusStats:
    """Counters of the bus (read by the diagnostics)."""

    fast_reads: int = 0
    fast_failures: int = 0
    sync_reads: int = 0
    read_failures: int = 0
    timeouts: int = 0
    corrupt: int = 0
    write_failures: int = 0
    last_error: str = ''
    #: Why Fast Sync Read was given up at run time ('' while in use or never tried).
    fast_sync_disabled: str = ''


class LowLatencyPortHandler(PortHandler):
    """dynamixel-sdk's PortHandler with the packet timeout of the real latency timer.

    The SDK assumes a 16 ms FTDI latency timer (timeout = bytes x byte time + 34 ms);
    with the timer at 1 ms (README, udev rule) that waits 30 ms too long on every lost
    reply, longer than a 20 ms control period. Reads block up to ``read_block_s`` in
    ``select`` instead of spinning, so a waiting driver does not burn a core.
    """

    def __init__(self, port_name: str, latency_timer_ms: float = 1.0,
                 read_block_s: float = 0.0005) -> None:
        super().__init__(port_name)
        self.latency_timer_ms = float(latency_timer_ms)
        self.read_block_s = float(read_block_s)

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK API)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length
                               + self.latency_timer_ms * 2.0 + 2.0)

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (SDK API)
        ok = super().setupPort(cflag_baud)
        try:
            self.ser.set_low_latency_mode(True)  # ASYNC_LOW_LATENCY: ftdi_sio -> 1 ms
        except (AttributeError, ValueError, OSError) as exc:
            LOG.debug('%s: no low-latency mode (%s)', self.port_name, exc)
        self.ser.timeout = self.read_block_s
        return ok


def usb_latency_timer_ms(port_name: str) -> int | None:
    """The FTDI latency timer of a ``ttyUSB`` port from sysfs (None if not an FTDI)."""
    try:
        device = pathlib.Path(os.path.realpath(port_name)).name
    except OSError:
        return None
    path = pathlib.Path('/sys/bus/usb-serial/devices') / device / 'latency_timer'
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


#: Retries of each start-up transaction (ping, configure): the cycle's own reads retry
#: ``retries`` times (default 2), where a late answer matters more than a lost one.
STARTUP_RETRIES = 5
#: Silence (s) a start-up transaction outlasts beyond its retries: it retries until the bus
#: has answered within this window (measured from the last answer, or from the start of
#: the ping or configure). A host held up ~100 ms (seen on the HIL graph: the emulator's
#: reads waiting on a kernel worker) or a chain still booting after power-on fails no
#: configure; a chain that never answers fails after one window, not one per servo.
STARTUP_WINDOW_S = 0.5
#: The health poll's reads, in order. The control loop makes one per cycle: all three in
#: one cycle took it past its 20 ms period (one overrun per poll; HIL soak, 2026-12-17).
HEALTH_PARTS = ('supply', 'hardware_error_status', 'bus_watchdog')


class DxlBus:
    """A chain of servos of one model on one port, driven through dynamixel-sdk."""

    def __init__(self, port_name: str, ids: Sequence[int], model: ServoModel, *,
                 baud_rate: int = 1_000_000, latency_timer_ms: float = 1.0,
                 fast_sync_read: bool = True, retries: int = 2, fast_sync_give_up: int = 25,
                 startup_window_s: float = STARTUP_WINDOW_S,
                 port_factory: Callable[[str], PortHandler] | None = None,
                 packet_handler: Protocol2PacketHandler | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not ids or len(set(ids)) != len(ids):
            raise ValueError(f'servo IDs must be unique and non-empty, got {list(ids)}')
        self.port_name = port_name
        self.ids = [int(i) for i in ids]
        self.model = model
        self.baud_rate = int(baud_rate)
        self.use_fast_sync = bool(fast_sync_read)
        #: extra attempts of a single-servo transaction (start-up, services, alerts;
        #: the cyclic read has its own fallback and is never retried)
        self.retries = int(retries)
        #: Fast Sync Read is given up after this many consecutive cycles in which it failed
        #: and the plain Sync Read of the same cycle succeeded.
        self.fast_sync_give_up = int(fast_sync_give_up)
        if self.fast_sync_give_up < 1:
            raise ValueError(f'fast_sync_give_up must be >= 1, got {fast_sync_give_up}')
        self._fast_failed_in_a_row = 0
        if not startup_window_s >= 0.0:
            raise ValueError(f'startup_window_s must be >= 0, got {startup_window_s}')
        #: see :data:`STARTUP_WINDOW_S`
        self.startup_window_s = float(startup_window_s)
        self._clock = clock
        #: while patient (start-up): when the bus last answered; None otherwise
        self._answered_at: float | None = None
        self._port_factory = port_factory or (
            lambda name: LowLatencyPortHandler(name, latency_timer_ms))
        self.ph = packet_handler or PacketHandler(2.0)
        self.port: PortHandler | None = None
        self.stats = BusStats()
        self._state_read: GroupSyncRead | None = None
        self._writers: dict[str, GroupSyncWrite] = {}

    # --- port ---------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self.port is not None and self.port.is_open

    def open(self) -> None:
        """Open the port at the configured baud rate; :class:`PortError` otherwise."""
        self.close()
        port = self._port_factory(self.port_name)
        try:
            ok = port.setBaudRate(self.baud_rate)  # opens the port (setupPort)
        except _PORT_EXCEPTIONS as exc:
            raise PortError(f'cannot open {self.port_name}: {exc}') from exc
        if not ok:
            raise PortError(f'{self.port_name}: baud rate {self.baud_rate} is not supported '
                            'by dynamixel-sdk')
        self.port = port
        self._state_read = GroupSyncRead(port, self.ph, p.STATE_BLOCK_ADDRESS,
                                         p.STATE_BLOCK_LENGTH)
        for dxl_id in self.ids:
            self._state_read.addParam(dxl_id)
        self._writers = {}
        latency = usb_latency_timer_ms(self.port_name)
        if latency is not None and latency > 1:
            LOG.warning('%s: USB latency timer is %d ms; set it to 1 ms (README, udev rule)',
                        self.port_name, latency)

    def close(self) -> None:
        if self.port is not None:
            try:
                if self.port.is_open:
                    self.port.closePort()
            except _PORT_EXCEPTIONS:
                pass
        self.port = None

    def _require_port(self) -> PortHandler:
        if self.port is None or not self.port.is_open:
            raise PortLostError(f'{self.port_name} is not open')
        return self.port

    def _call(self, what: str, fn: Callable, *args: object):
        """Run one SDK call; OS-level failures become :class:`PortLostError`."""
        port = self._require_port()
        try:
            return fn(port, *args)
        except _PORT_EXCEPTIONS as exc:
            self.stats.last_error = f'{what}: {exc}'
            raise PortLostError(f'{self.port_name}: {what}: {exc}') from exc
        finally:
            port.is_using = False  # an exception inside the SDK leaves it set

    def _comm_error(self, what: str, result: int, ids: Sequence[int]) -> CommError:
        kind = {COMM_RX_TIMEOUT: 'timeout', COMM_RX_CORRUPT: 'corrupt'}.get(result, 'comm')
        if kind == 'timeout':
            self.stats.timeouts += 1
        elif kind == 'corrupt':
            self.stats.corrupt += 1
        text = self.ph.getTxRxResult(result).replace('[TxRxResult] ', '')
        message = f'{what}: {text} (ids {list(ids)})'
        self.stats.last_error = message
        return CommError(message, ids, kind)

    # --- single-servo items -------------------------------------------------------------
    def _transact(self, what: str, dxl_id: int, fn: Callable, *args: object,
                  retries: int | None = None):
        """One acknowledged single-servo transaction, retried on a lost reply.

        ``fn(port, dxl_id, *args)`` returns ``(data, result, error)`` like the SDK's
        ``readTxRx`` and ``ping``. ``retries`` overrides :attr:`retries`.
        """
        attempts = 1 + (self.retries if retries is None else retries)
        attempt = 0
        while True:
            reply = self._call(what, fn, dxl_id, *args)
            result = reply[1]
            if result == COMM_SUCCESS:
                if self._answered_at is not None:
                    self._answered_at = self._clock()
                return reply
            error = self._comm_error(f'{what} (ID {dxl_id})', result, [dxl_id])
            attempt += 1
            if attempt >= attempts and not self._within_startup_window():
                raise error
            LOG.debug('%s; retrying', error)
            self._drain()

    def _within_startup_window(self) -> bool:
        return (self._answered_at is not None
                and self._clock() - self._answered_at < self.startup_window_s)

    def _drain(self) -> None:
        """Discard a late reply to the attempt that just failed: the next request would
        take it for its own (a stale one-byte answer read back as the next item). Waits
        what the packet timeout allows a reply beyond its bytes (two latency-timer
        flushes + 2 ms, as the SDK's timeout)."""
        port = self._require_port()
        time.sleep((2.0 * getattr(port, 'latency_timer_ms', 16.0) + 2.0) / 1000.0)
        try:
            port.clearPort()
        except _PORT_EXCEPTIONS as exc:
            raise PortLostError(f'{self.port_name}: clear: {exc}') from exc

    def _status_txrx(self, port: PortHandler, dxl_id: int, instruction: int,
                     params: list[int], reply_params: int) -> tuple[list[int], int, int]:
        """One instruction and its status packet, ``(data, result, error)``; a status of
        another length than the instruction's is ``COMM_RX_CORRUPT`` (a late reply to an
        earlier request, which has the same ID)."""
        tx = [0] * (10 + len(params))
        tx[PKT_ID] = dxl_id
        tx[PKT_LENGTH_L], tx[PKT_LENGTH_H] = (len(params) + 3) & 0xFF, (len(params) + 3) >> 8
        tx[PKT_INSTRUCTION] = instruction
        tx[PKT_PARAMETER0:PKT_PARAMETER0 + len(params)] = params
        rx, result, _ = self.ph.txRxPacket(port, tx)
        if result != COMM_SUCCESS:
            return [], result, 0
        if rx[PKT_LENGTH_L] | (rx[PKT_LENGTH_H] << 8) != reply_params + 4:
            return [], COMM_RX_CORRUPT, 0
        return list(rx[PKT_PARAMETER0 + 1:PKT_PARAMETER0 + 1 + reply_params]), result, \
            rx[PKT_ERROR]

    def _read_txrx(self, port: PortHandler, dxl_id: int, address: int,
                   size: int) -> tuple[list[int], int, int]:
        """``readTxRx`` whose reply must carry exactly ``size`` bytes."""
        params = [address & 0xFF, address >> 8, size & 0xFF, size >> 8]
        return self._status_txrx(port, dxl_id, p.Instruction.READ, params, size)

    def _write_txrx(self, port: PortHandler, dxl_id: int, address: int, size: int,
                    data: list[int]) -> tuple[None, int, int]:
        """``writeTxRx`` shaped like the read calls: ``(data, result, error)``, its status
        checked to carry no data."""
        _, result, error = self._status_txrx(port, dxl_id, p.Instruction.WRITE,
                                             [address & 0xFF, address >> 8, *data[:size]], 0)
        return None, result, error

    def read_item(self, dxl_id: int, name: str, retries: int | None = None) -> int:
        item = p.X_SERIES[name]
        data, _, error = self._transact(f'read {name}', dxl_id, self._read_txrx,
                                        item.address, item.size, retries=retries)
        if error & ~p.ALERT_BIT:
            raise ServoError(f'ID {dxl_id} refused to read {name}: '
                             f'{p.describe_status_error(error)}', dxl_id, error)
        return item.decode(data)

    def write_item(self, dxl_id: int, name: str, value: int) -> None:
        item = p.X_SERIES[name]
        try:
            data = list(item.encode(value))
        except OverflowError as exc:
            raise ValueError(f'{name} = {value} does not fit {item.size} bytes') from exc
        _, _, error = self._transact(f'write {name} = {value}', dxl_id, self._write_txrx,
                                     item.address, item.size, data)
        if error & ~p.ALERT_BIT:
            raise ServoError(f'ID {dxl_id} refused {name} = {value}: '
                             f'{p.describe_status_error(error)}', dxl_id, error)

    def _for_each(self, what: str, ids: Iterable[int], fn: Callable[[int], None],
                  fail_fast: bool = False) -> None:
        """Apply ``fn`` to every ID, then raise one error naming all that failed.

        ``fail_fast`` stops at the first failure (arming: no point in going on);
        otherwise every ID is tried (torque off: as many servos off as possible).
        """
        failures = []
        for dxl_id in ids:
            try:
                fn(dxl_id)
            except (CommError, ServoError) as exc:
                failures.append((dxl_id, exc))
                if fail_fast:
                    break
        if failures:
            failed = [i for i, _ in failures]
            if len(failures) == 1:
                raise failures[0][1]
            detail = '; '.join(str(e) for _, e in failures)
            first = failures[0][1]
            if isinstance(first, ServoError) and all(isinstance(e, ServoError)
                                                     for _, e in failures):
                raise ServoError(f'{what} refused by IDs {failed}: {detail}', first.dxl_id,
                                 first.error)
            raise CommError(f'{what} failed on IDs {failed}: {detail}', failed)

    # --- start-up -----------------------------------------------------------------------
    @contextlib.contextmanager
    def _patient(self) -> Iterator[None]:
        """Start-up transactions retry :data:`STARTUP_RETRIES` times and through
        :attr:`startup_window_s` of silence: nothing waits on them, and a reply lost to a
        busy host (seen on the HIL graph under load) would otherwise fail the whole
        configure."""
        retries, answered_at = self.retries, self._answered_at
        self.retries = max(retries, STARTUP_RETRIES)
        self._answered_at = self._clock()
        try:
            yield
        finally:
            self.retries, self._answered_at = retries, answered_at

    def ping_all(self) -> dict[int, tuple[int, int]]:
        """Ping every ID; return ``{id: (model_number, firmware)}``.

        Raises :class:`CommError` naming the silent IDs and :class:`ModelMismatchError`
        naming the servos of another model.
        """
        found: dict[int, tuple[int, int]] = {}

        def ping(dxl_id: int) -> None:
            model, _, _ = self._transact('ping', dxl_id, self.ph.ping)
            found[dxl_id] = (model, self.read_item(dxl_id, 'firmware_version'))

        with self._patient():
            self._for_each('ping', self.ids, ping)
        wrong = {i: m for i, (m, _) in found.items() if m != self.model.model_number}
        if wrong:
            raise ModelMismatchError(
                f'expected {self.model.name} (model number {self.model.model_number}); '
                f'got ' + ', '.join(f'ID {i}: {m}' for i, m in sorted(wrong.items())))
        old = [i for i, (_, fw) in found.items() if fw < self.model.min_fast_sync_firmware]
        if old and self.use_fast_sync:
            LOG.warning('IDs %s run firmware older than v%d: using plain sync read', old,
                        self.model.min_fast_sync_firmware)
            self.use_fast_sync = False
        return found

    def configure(self, config: ServoConfig) -> dict[int, dict[str, int]]:
        """:meth:`_configure` with the start-up retries."""
        with self._patient():
            return self._configure(config)

    def _configure(self, config: ServoConfig) -> dict[int, dict[str, int]]:
        """Torque off, write the configuration, read it back; return what servos hold.

        EEPROM items are written only when they differ (EEPROM has finite write
        cycles). The bus watchdog is cleared (0) before it is set, which also clears a
        latched watchdog error.
        """
        self.set_torque(False)
        wanted: dict[int, dict[str, int]] = {}
        for dxl_id in self.ids:
            wanted[dxl_id] = {
                'return_delay_time': config.return_delay_time,
                'operating_mode': int(config.operating_mode),
                'current_limit': int(config.current_limit[dxl_id]),
                'shutdown': config.shutdown,
            }

        def write(dxl_id: int) -> None:
            for name, value in wanted[dxl_id].items():
                if self.read_item(dxl_id, name) != value:
                    self.write_item(dxl_id, name, value)
            self.write_item(dxl_id, 'bus_watchdog', 0)
            if config.bus_watchdog:
                self.write_item(dxl_id, 'bus_watchdog', config.bus_watchdog)

        self._for_each('configure', self.ids, write)
        held: dict[int, dict[str, int]] = {}
        mismatches = []
        names = list(wanted[self.ids[0]]) + ['bus_watchdog', 'torque_enable']
        for dxl_id in self.ids:
            expected = {**wanted[dxl_id], 'bus_watchdog': config.bus_watchdog,
                        'torque_enable': 0}
            held[dxl_id] = {name: self.read_item(dxl_id, name) for name in names}
            mismatches += [f'ID {dxl_id} {n}={held[dxl_id][n]} (wrote {v})'
                           for n, v in expected.items() if held[dxl_id][n] != v]
        if mismatches:
            raise ConfigVerifyError('configuration did not read back: ' + ', '.join(mismatches))
        return held

    def set_torque(self, enable: bool, ids: Iterable[int] | None = None) -> None:
        """Torque Enable on every (given) servo, one acknowledged write each.

        Switching on stops at the first servo that fails; switching off tries all.
        """
        self._for_each('torque ' + ('on' if enable else 'off'), self.ids if ids is None
                       else ids, lambda i: self.write_item(i, 'torque_enable', int(enable)),
                       fail_fast=enable)

    def torque_off_fast(self) -> list[int]:
        """Torque off in one Sync Write, checked by one Sync Read; return IDs still on.

        For the control cycle: two packets whatever the state of the bus, where
        acknowledged writes to 18 servos could block it for a second on a bad bus.
        Raises :class:`CommError` when the check read gets no complete answer.
        """
        self.sync_write('torque_enable', [0] * len(self.ids))
        held = self.sync_read(p.X_SERIES['torque_enable'].address, 1)
        return [i for i in self.ids if held[i][1][0]]

    def rearm_watchdog(self, bus_watchdog: int) -> None:
        """Clear a latched bus-watchdog error and set the watchdog again."""
        def rearm(dxl_id: int) -> None:
            self.write_item(dxl_id, 'bus_watchdog', 0)
            if bus_watchdog:
                self.write_item(dxl_id, 'bus_watchdog', bus_watchdog)
        self._for_each('re-arm watchdog', self.ids, rearm, fail_fast=True)

    def reboot(self, ids: Iterable[int] | None = None) -> None:
        """Reboot servos (clears a latched hardware error; RAM returns to defaults)."""
        def reboot(dxl_id: int) -> None:  # not retried: a lost reply may hide a reboot
            result, _ = self._call('reboot', self.ph.reboot, dxl_id)
            if result != COMM_SUCCESS:
                raise self._comm_error(f'reboot ID {dxl_id}', result, [dxl_id])
        self._for_each('reboot', self.ids if ids is None else ids, reboot)

    # --- cyclic -------------------------------------------------------------------------
    def read_state(self) -> StateReading:
        """Present Current, Velocity and Position of every servo, in one transaction.

        Fast Sync Read first; if it fails, a plain Sync Read in the same call. Raises
        :class:`CommError` (naming the silent IDs when the plain read can tell).
        """
        fast_failed = False
        if self.use_fast_sync:
            try:
                blocks = self._fast_sync_read_state()
                self.stats.fast_reads += 1
                self._fast_failed_in_a_row = 0
                return self._state(blocks, 'fast')
            except CommError as exc:
                self.stats.fast_failures += 1
                fast_failed = True
                LOG.debug('fast sync read failed (%s); falling back to sync read', exc)
        try:
            blocks = self.sync_read(p.STATE_BLOCK_ADDRESS, p.STATE_BLOCK_LENGTH,
                                    group=self._state_read)
        except CommError:
            self.stats.read_failures += 1
            raise
        self.stats.sync_reads += 1
        if fast_failed:
            self._fast_failed_in_a_row += 1
            if self._fast_failed_in_a_row >= self.fast_sync_give_up:
                self._give_up_fast_sync()
        return self._state(blocks, 'sync')

    def _give_up_fast_sync(self) -> None:
        """The servos answer Sync Read but never Fast Sync Read (firmware that reports a
        version it does not match, a bridge that drops 0x8A): stop trying it every cycle."""
        self.use_fast_sync = False
        self.stats.fast_sync_disabled = (
            f'Fast Sync Read failed {self._fast_failed_in_a_row} cycles in a row while plain '
            f'Sync Read worked')
        LOG.warning('%s: using plain Sync Read from now on', self.stats.fast_sync_disabled)

    def _state(self, blocks: Mapping[int, tuple[int, bytes]], method: str) -> StateReading:
        values = np.array([p.decode_state_block(blocks[i][1]) for i in self.ids],
                          dtype=np.int64)
        errors = np.array([blocks[i][0] for i in self.ids], dtype=np.int64)
        return StateReading(values[:, 0], values[:, 1], values[:, 2], errors, method)

    def _fast_sync_read_state(self) -> dict[int, tuple[int, bytes]]:
        """Fast Sync Read of the state block: ``{id: (error, data)}``."""
        group, length = self._state_read, p.STATE_BLOCK_LENGTH
        if group is None:  # never opened (what _call's _require_port would raise)
            raise PortLostError(f'{self.port_name} is not open')
        result = self._call('fast sync read', lambda _port: group.fastSyncReadTxPacket())
        if result != COMM_SUCCESS:
            raise self._comm_error('fast sync read (tx)', result, self.ids)
        data, result, _ = self._call('fast sync read', self.ph.fastSyncReadRx, BROADCAST_ID,
                                     (length + 4) * len(self.ids))
        if result != COMM_SUCCESS:
            raise self._comm_error('fast sync read', result, self.ids)
        try:
            return p.parse_fast_sync_payload(bytes(data), self.ids, length)
        except p.ProtocolError as exc:
            self.stats.corrupt += 1
            raise CommError(f'fast sync read: {exc}', self.ids, 'corrupt') from exc

    def sync_read(self, address: int, length: int,
                  group: GroupSyncRead | None = None) -> dict[int, tuple[int, bytes]]:
        """Plain Sync Read; ``{id: (error, data)}``, or :class:`CommError` naming the
        IDs that did not answer.

        The status packets are collected by ID with the SDK's ``rxPacket`` until all
        have arrived or the read times out, so a silent servo is named exactly (the
        SDK's per-ID ``readRx`` would discard the replies of the servos after it).
        """
        port = self._require_port()
        if group is None:
            group = GroupSyncRead(port, self.ph, address, length)
            for dxl_id in self.ids:
                group.addParam(dxl_id)
        result = self._call('sync read', lambda _port: group.txPacket())
        if result != COMM_SUCCESS:
            raise self._comm_error('sync read (tx)', result, self.ids)
        out: dict[int, tuple[int, bytes]] = {}
        worst = COMM_RX_TIMEOUT
        while len(out) < len(self.ids):
            packet, result = self._call('sync read', self.ph.rxPacket, False)
            if result == COMM_SUCCESS:
                dxl_id = packet[PKT_ID]
                data = bytes(packet[PKT_PARAMETER0 + 1:PKT_PARAMETER0 + 1 + length])
                if dxl_id in self.ids and len(data) == length:
                    out[dxl_id] = (packet[PKT_ERROR], data)
                continue
            if result == COMM_RX_CORRUPT:
                worst = COMM_RX_CORRUPT
            if port.packet_timeout == 0 or port.isPacketTimeout():
                break
        silent = [i for i in self.ids if i not in out]
        if silent:
            raise self._comm_error('sync read', worst, silent)
        return out

    def _writer(self, name: str) -> GroupSyncWrite:
        if name not in self._writers:
            item = p.X_SERIES[name]
            writer = GroupSyncWrite(self._require_port(), self.ph, item.address, item.size)
            for dxl_id in self.ids:
                writer.addParam(dxl_id, list(item.encode(0)))
            self._writers[name] = writer
        return self._writers[name]

    def sync_write(self, name: str, values: Sequence[int] | np.ndarray) -> None:
        """One Sync Write of ``name`` to every servo (``values`` in ID order)."""
        if len(values) != len(self.ids):
            raise ValueError(f'{len(values)} values for {len(self.ids)} servos')
        item = p.X_SERIES[name]
        writer = self._writer(name)
        for dxl_id, value in zip(self.ids, values):
            writer.changeParam(dxl_id, list(item.encode(int(value))))
        result = self._call(f'sync write {name}', lambda _port: writer.txPacket())
        if result != COMM_SUCCESS:
            self.stats.write_failures += 1
            raise self._comm_error(f'sync write {name}', result, self.ids)

    def read_health_part(self, part: str) -> dict[int, dict[str, int]]:
        """One read of the health poll (:data:`HEALTH_PARTS`), per ID: ``supply`` is the
        voltage (0.1 V) and temperature (deg C), the others the item of that name."""
        if part == 'supply':
            block = self.sync_read(p.HEALTH_BLOCK_ADDRESS, p.HEALTH_BLOCK_LENGTH)
            volt, temp = p.X_SERIES['present_input_voltage'], p.X_SERIES['present_temperature']
            return {i: {'voltage': volt.decode(block[i][1][:2]),
                        'temperature': temp.decode(block[i][1][2:3])} for i in self.ids}
        if part not in HEALTH_PARTS:
            raise ValueError(f'no health read {part!r} (one of {HEALTH_PARTS})')
        item = p.X_SERIES[part]
        data = self.sync_read(item.address, item.size)
        return {i: {part: item.decode(data[i][1])} for i in self.ids}

    def read_health(self) -> dict[int, dict[str, int]]:
        """Every read of the health poll at once, per ID."""
        health: dict[int, dict[str, int]] = {i: {} for i in self.ids}
        for part in HEALTH_PARTS:
            for dxl_id, values in self.read_health_part(part).items():
                health[dxl_id].update(values)
        return health
