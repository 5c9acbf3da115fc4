"""A Protocol 2.0 bus of emulated X-series servos on a pseudo-terminal.

The emulator owns the master side of a pty; the slave device path (``/dev/pts/N``) is
what the driver, dynamixel-sdk and pyserial open, exactly as they open ``/dev/ttyUSB0``
behind a U2D2. It implements the control-table items the driver uses, CRC-16, byte
stuffing, ping (unicast and broadcast), read, write, sync read, fast sync read, sync
write and reboot; status packets carry the error byte (alert bit while a hardware error
is latched); EEPROM is locked while torque is on; the bus watchdog and the Hardware
Error Status behave as the e-Manual describes. Faults can be injected at start (CLI)
or at run time (:meth:`DxlEmulator.set_faults`): dropped and corrupted replies, reply
delays, missing IDs, a latched hardware error on an ID, no fast sync read support.

Emulation choices where the e-Manual is silent (see README):

* Fast Sync Read with a missing device: the devices before it answer, the rest of the
  chain stays silent, so the host sees a short packet (the SDK reports it corrupt).
* A corrupted reply has one bit flipped after the header, so the host reads a
  complete packet whose CRC fails.
* Present Current follows Goal Current (clipped to the Current Limit) while torque is
  on in current mode; Present Position follows Goal Position at the Velocity Limit in
  the position modes; otherwise present values change only through :meth:`set_item`.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import errno
import logging
import os
import pathlib
import random
import select
import signal
import sys
import threading
import time
import tty
from typing import Callable, Iterable, Mapping, Sequence, TypedDict, Unpack

from hexapod_description.gaps import GapMeter

from . import protocol as p
from .units import BUILTIN_MODELS, ServoModel, get_model

LOG = logging.getLogger('dxl_emulator')
MEMORY_SIZE = 256  #: bytes of control table emulated (the items we use end at 147)
#: Incomplete bytes older than this are discarded, like a servo's packet timeout.
RX_STALE_S = 0.05
#: A gap of the serving loop (it wakes every 5 ms at most) longer than this is a stall.
LOOP_STALL_S = 0.02
#: The latency timer (ms) a bus should assume when it talks to this emulator. Its replies
#: come from a Python thread, as late as the host schedules it: 2-core CI VMs stall ~23 ms
#: about once a second, beyond the 18 ms reply timeout of an 8 ms timer. 16 ms gives
#: dynamixel-sdk's stock timeout (2 x 16 + 2 ms); the robot's U2D2 at 1 ms gives 4 ms.
EMULATED_LATENCY_TIMER_MS = 16.0
#: Firmware versions the emulated servos report: current, and one too old for Fast Sync
#: Read (v45 introduced it).
CURRENT_FIRMWARE = 48
OLD_FIRMWARE = 44


@dataclasses.dataclass
class FaultConfig:
    """Faults applied to the emulator's replies (changeable at run time)."""

    drop_rate: float = 0.0  #: probability that a reply is not sent
    corrupt_rate: float = 0.0  #: probability that a reply gets one bit flipped
    delay_s: float = 0.0  #: extra delay before every reply
    missing_ids: frozenset[int] = frozenset()  #: IDs that neither answer nor obey
    no_fast_sync: bool = False  #: ignore Fast Sync Read, like firmware older than v45

    def validate(self) -> 'FaultConfig':
        for name in ('drop_rate', 'corrupt_rate'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {value}')
        if not 0.0 <= self.delay_s <= 5.0:
            raise ValueError(f'delay_s must be in [0, 5] s, got {self.delay_s}')
        self.missing_ids = frozenset(int(i) for i in self.missing_ids)
        return self


class FaultChanges(TypedDict, total=False):
    """The fields of :class:`FaultConfig` that :meth:`DxlEmulator.set_faults` takes."""

    drop_rate: float
    corrupt_rate: float
    delay_s: float
    missing_ids: frozenset[int]
    no_fast_sync: bool


class EmulatedServo:
    """Control table and behaviour of one X-series servo."""

    def __init__(self, dxl_id: int, model: ServoModel, firmware: int = CURRENT_FIRMWARE,
                 baud_value: int = 3) -> None:
        self.model = model
        self.mem = bytearray(MEMORY_SIZE)
        self.rebooting_until = 0.0
        self.last_instruction = 0.0
        self._set('model_number', model.model_number)
        self._set('firmware_version', firmware)
        self._set('id', dxl_id)
        self._set('baud_rate', baud_value)
        self._factory_eeprom()
        self._power_on_ram()
        self._set('present_position', model.position_center)
        self._set('goal_position', model.position_center)

    # --- raw access -------------------------------------------------------------------
    def _set(self, name: str, value: int) -> None:
        item = p.X_SERIES[name]
        self.mem[item.address:item.address + item.size] = item.encode(value)

    def get(self, name: str) -> int:
        item = p.X_SERIES[name]
        return item.decode(self.mem[item.address:item.address + item.size])

    @property
    def dxl_id(self) -> int:
        return self.get('id')

    def _factory_eeprom(self) -> None:
        for name, value in (('return_delay_time', 250), ('operating_mode', 3),
                            ('temperature_limit', 80), ('max_voltage_limit', 160),
                            ('min_voltage_limit', 95), ('pwm_limit', 885),
                            ('current_limit', self.model.current_limit_max),
                            ('velocity_limit', 350), ('max_position_limit', 4095),
                            ('min_position_limit', 0), ('shutdown', 52)):
            self._set(name, value)

    def _power_on_ram(self) -> None:
        """RAM after power-on or reboot: torque off, errors and watchdog cleared."""
        for name, value in (('torque_enable', 0), ('led', 0), ('status_return_level', 2),
                            ('hardware_error_status', 0), ('bus_watchdog', 0),
                            ('goal_current', 0), ('goal_pwm', 0), ('goal_velocity', 0),
                            ('present_current', 0), ('present_velocity', 0),
                            ('position_p_gain', 800), ('velocity_i_gain', 1920),
                            ('velocity_p_gain', 100), ('present_input_voltage', 120),
                            ('present_temperature', 35)):
            self._set(name, value)
        self._set('goal_position', self.get('present_position'))

    # --- state ------------------------------------------------------------------------
    @property
    def torque_on(self) -> bool:
        return self.get('torque_enable') == 1

    @property
    def error_byte_alert(self) -> int:
        return p.ALERT_BIT if self.get('hardware_error_status') else 0

    def latch_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status bits; shutdown bits turn the torque off."""
        value = self.get('hardware_error_status') | (bits & 0xFF)
        self._set('hardware_error_status', value)
        if value & self.get('shutdown'):
            self._set('torque_enable', 0)
            self._set('present_current', 0)

    def reboot(self, now: float, duration: float) -> None:
        self.rebooting_until = now + duration

    def tick(self, now: float, dt: float) -> float:
        """Advance reboot, bus watchdog and the position-mode follower by ``dt``; returns
        the silence (s) that expired the bus watchdog now, else 0."""
        expired = 0.0
        if self.rebooting_until and now >= self.rebooting_until:
            self.rebooting_until = 0.0
            self._power_on_ram()
            self.last_instruction = now
        watchdog = self.get('bus_watchdog')
        if (self.torque_on and watchdog > 0
                and now - self.last_instruction > watchdog * 0.020):
            expired = now - self.last_instruction
            self._set('bus_watchdog', -1)
            self._set('goal_current', 0)
            self._set('goal_position', self.get('present_position'))
        self._update_present(dt)
        return expired

    def _update_present(self, dt: float) -> None:
        mode = self.get('operating_mode')
        if not self.torque_on:
            self._set('present_current', 0)
            return
        if mode == p.OperatingMode.CURRENT:
            limit = self.get('current_limit')
            self._set('present_current', max(-limit, min(limit, self.get('goal_current'))))
        elif mode in (p.OperatingMode.POSITION, p.OperatingMode.CURRENT_BASED_POSITION,
                      p.OperatingMode.EXTENDED_POSITION):
            pos, goal = self.get('present_position'), self.get('goal_position')
            units_per_s = (self.get('velocity_limit') * self.model.velocity_unit_rpm / 60.0
                           * self.model.position_resolution)
            step = max(1, int(units_per_s * dt))
            new = goal if abs(goal - pos) <= step else pos + (step if goal > pos else -step)
            self._set('present_position', new)
            rpm_units = (new - pos) / max(dt, 1e-6) * 60.0 / (
                self.model.position_resolution * self.model.velocity_unit_rpm)
            self._set('present_velocity', int(round(rpm_units)))

    # --- instructions -----------------------------------------------------------------
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length < 1 or address + length > MEMORY_SIZE:
            return p.StatusError.ACCESS, b''
        return p.StatusError.NONE, bytes(self.mem[address:address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a write; return the status error number (0 = ok)."""
        length = len(data)
        if length < 1 or address + length > MEMORY_SIZE:
            return p.StatusError.ACCESS
        items = p.items_covering(address, length)
        covered: set[int] = set()
        for item in items:
            if item.address < address or item.address + item.size > address + length:
                return p.StatusError.DATA_LENGTH
            if not item.writable:
                return p.StatusError.ACCESS
            covered.update(range(item.address, item.address + item.size))
        if covered != set(range(address, address + length)):
            return p.StatusError.ACCESS  # part of the range is not a defined item
        values = {item.name: item.decode(data[item.address - address:
                                              item.address - address + item.size])
                  for item in items}
        error = self._check_write(values)
        if error:
            return error
        for name, value in values.items():
            self._apply(name, value)
        return p.StatusError.NONE

    def _check_write(self, values: Mapping[str, int]) -> int:
        if self.torque_on and any(p.X_SERIES[n].eeprom for n in values):
            return p.StatusError.ACCESS  # EEPROM locked while torque is on
        goals = {'goal_current', 'goal_position', 'goal_velocity', 'goal_pwm'}
        if self.get('bus_watchdog') == -1 and goals & set(values):
            return p.StatusError.DATA_RANGE  # watchdog error: goals read-only
        ranges = {
            'operating_mode': lambda v: v in {int(m) for m in p.OperatingMode},
            'return_delay_time': lambda v: 0 <= v <= 254,
            'current_limit': lambda v: 0 <= v <= self.model.current_limit_max,
            'torque_enable': lambda v: v in (0, 1),
            'bus_watchdog': lambda v: 0 <= v <= 127,
            'baud_rate': lambda v: v in p.BAUD_RATE_VALUES,
            'id': lambda v: 0 <= v <= p.MAX_ID,
            'goal_current': lambda v: abs(v) <= self.get('current_limit'),
            'goal_position': lambda v: (self.get('min_position_limit') <= v
                                        <= self.get('max_position_limit')),
        }
        for name, value in values.items():
            check = ranges.get(name)
            if check is not None and not check(value):
                return p.StatusError.DATA_LIMIT
        if values.get('torque_enable') == 1 and (
                self.get('hardware_error_status') & self.get('shutdown')):
            return p.StatusError.RESULT_FAIL  # only a reboot clears a shutdown
        return p.StatusError.NONE

    def _apply(self, name: str, value: int) -> None:
        if name == 'torque_enable' and value == 1 and not self.torque_on:
            self._set('goal_position', self.get('present_position'))
        self._set(name, value)


@dataclasses.dataclass
class EmulatorStats:
    """Counters for tests and benchmarks."""

    instructions: dict[str, int] = dataclasses.field(default_factory=dict)
    rx_rejected: int = 0  #: candidate packets with bad framing or CRC
    replies_sent: int = 0
    replies_dropped: int = 0
    replies_corrupted: int = 0
    bytes_in: int = 0
    bytes_out: int = 0


class BusCycleMeter:
    """The driver's cycle as the wire sees it, from the instruction packets' arrivals.

    A cycle starts with a read of the state block (Fast Sync Read or Sync Read at
    Present Current) and ends with the end on the wire of the Sync Write that follows
    it; the period is the time between two state reads. Measured, not computed from the
    byte counts: a late or slow driver shows here as it would on a bus analyser.
    """

    def __init__(self, window: int = 3000) -> None:
        self.cycles_s: collections.deque[float] = collections.deque(maxlen=window)
        self.periods_s: collections.deque[float] = collections.deque(maxlen=window)
        self.count = 0
        self.cycle_max_s = 0.0
        self.period_max_s = 0.0
        self._read_at: float | None = None
        self._cycle_start: float | None = None

    def observe(self, instruction: int, params: bytes, arrival: float, wire_s: float) -> None:
        """Note one instruction packet that arrived at ``arrival`` and took ``wire_s``."""
        reads = (p.Instruction.FAST_SYNC_READ, p.Instruction.SYNC_READ)
        if instruction in reads and len(params) >= 2 \
                and _u16(params, 0) == p.STATE_BLOCK_ADDRESS:
            if self._read_at is not None:
                period = arrival - self._read_at
                self.periods_s.append(period)
                self.period_max_s = max(self.period_max_s, period)
            self._read_at = self._cycle_start = arrival
        elif instruction == p.Instruction.SYNC_WRITE and self._cycle_start is not None:
            cycle = arrival + wire_s - self._cycle_start
            self.cycles_s.append(cycle)
            self.cycle_max_s = max(self.cycle_max_s, cycle)
            self.count += 1
            self._cycle_start = None

    def summary(self) -> dict[str, float]:
        """Cycle and period p50 / p99 / max (ms) and the number of cycles seen."""
        def ms(values: collections.deque[float], q: float) -> float:
            ranked = sorted(values)
            return round(ranked[min(len(ranked) - 1, int(q / 100 * len(ranked)))] * 1e3, 3) \
                if ranked else 0.0
        return {'cycles': self.count,
                'cycle_ms_p50': ms(self.cycles_s, 50), 'cycle_ms_p99': ms(self.cycles_s, 99),
                'cycle_ms_max': round(self.cycle_max_s * 1e3, 3),
                'period_ms_p50': ms(self.periods_s, 50),
                'period_ms_max': round(self.period_max_s * 1e3, 3)}


class DxlEmulator:
    """The emulated bus on a pty; serve it on a thread with :meth:`start`.

    ``pace`` delays every reply as a real bus would: the instruction's and the reply's
    bytes at 10 bits each at ``baud``, plus ``usb_latency_s`` (the adapter's latency
    timer) once per instruction. A subclass may set :attr:`servo_class` to servos whose
    present values come from elsewhere (a physics engine, ``hexapod_hil``).
    """

    #: The class of the emulated servos (constructed as ``EmulatedServo`` is).
    servo_class: type[EmulatedServo] = EmulatedServo

    def __init__(self, ids: Iterable[int] = range(1, 19),
                 model: ServoModel | str = 'XM430-W350', *, firmware: int = CURRENT_FIRMWARE,
                 baud: int = 1_000_000, faults: FaultConfig | None = None,
                 hardware_errors: Mapping[int, int] | None = None, seed: int = 0,
                 reboot_time_s: float = 0.2, pace: bool = False, usb_latency_s: float = 0.0,
                 link: str | os.PathLike | None = None,
                 path_file: str | os.PathLike | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if isinstance(model, str):
            model = get_model(model, BUILTIN_MODELS)
        baud_value = {v: k for k, v in p.BAUD_RATE_VALUES.items()}.get(baud)
        if baud_value is None:
            raise ValueError(f'baud {baud} is not a Dynamixel baud rate '
                             f'({sorted(p.BAUD_RATE_VALUES.values())})')
        self.model = model
        self.baud = baud
        self.servos: dict[int, EmulatedServo] = {}
        for dxl_id in ids:
            if not 0 <= dxl_id <= p.MAX_ID or dxl_id in self.servos:
                raise ValueError(f'invalid or duplicate servo ID {dxl_id}')
            self.servos[dxl_id] = self.servo_class(dxl_id, model, firmware, baud_value)
        self.faults = (faults or FaultConfig()).validate()
        self.stats = EmulatorStats()
        self.reboot_time_s = reboot_time_s
        self.pace = pace
        if not 0.0 <= usb_latency_s <= 0.1:
            raise ValueError(f'usb_latency_s must be in [0, 0.1] s, got {usb_latency_s}')
        self.usb_latency_s = usb_latency_s
        self.link = pathlib.Path(link) if link else None
        self.path_file = pathlib.Path(path_file) if path_file else None
        self._clock = clock
        self.cycle_meter = BusCycleMeter()
        #: the serving loop's gaps (it wakes every 5 ms at most): an answer held up
        self.loop_gaps = GapMeter(LOOP_STALL_S)
        #: (time, ID, silence s) of each Bus Watchdog expiry, the latest 64
        self.watchdog_expiries: collections.deque[tuple[float, int, float]] = \
            collections.deque(maxlen=64)
        self._rng = random.Random(seed)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = -1
        self._slave = -1
        self.slave_path = ''
        for dxl_id, bits in (hardware_errors or {}).items():
            self.inject_hardware_error(dxl_id, bits)

    # --- lifecycle --------------------------------------------------------------------
    def open(self) -> str:
        """Create the pty, publish its path (link / path file) and return it."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.slave_path = os.ttyname(self._slave)
        if self.link is not None:
            tmp = self.link.with_name(f'.{self.link.name}.{os.getpid()}.tmp')
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self.slave_path)
            os.replace(tmp, self.link)
        if self.path_file is not None:
            tmp = self.path_file.with_name(f'.{self.path_file.name}.{os.getpid()}.tmp')
            tmp.write_text(self.slave_path + '\n')
            os.replace(tmp, self.path_file)
        LOG.info('%d x %s on %s', len(self.servos), self.model.name, self.slave_path)
        return self.slave_path

    def start(self) -> str:
        """Open the pty and serve it on a daemon thread; return the slave path."""
        path = self.open()
        self._stop.clear()
        self._thread = threading.Thread(target=self.serve_forever, name='dxl_emulator',
                                        daemon=True)
        self._thread.start()
        return path

    def stop(self, unlink: bool = True) -> None:
        """Stop serving and close the pty: to the driver this is an unplugged adapter."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1
        if unlink:
            for path in (self.link, self.path_file):
                if path is not None and (path.is_symlink() or path.exists()):
                    path.unlink(missing_ok=True)

    def __enter__(self) -> 'DxlEmulator':
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- test / CLI API ---------------------------------------------------------------
    def set_faults(self, **changes: Unpack[FaultChanges]) -> FaultConfig:
        """Change fault settings at run time, e.g. ``set_faults(drop_rate=1.0)``."""
        with self._lock:
            self.faults = dataclasses.replace(self.faults, **changes).validate()
            return self.faults

    def clear_faults(self) -> None:
        with self._lock:
            self.faults = FaultConfig()

    def inject_hardware_error(self, dxl_id: int, bits: int) -> None:
        """Latch Hardware Error Status bits on a servo (cleared by a reboot)."""
        with self._lock:
            self.servos[dxl_id].latch_hardware_error(bits)

    def read_item(self, dxl_id: int, name: str) -> int:
        with self._lock:
            return self.servos[dxl_id].get(name)

    def set_item(self, dxl_id: int, name: str, value: int) -> None:
        """Set any item directly (no access rules): present values, test set-ups."""
        with self._lock:
            self.servos[dxl_id]._set(name, value)

    def bus_cycles(self) -> dict[str, float]:
        """The driver's cycles as measured on the wire (:class:`BusCycleMeter`)."""
        with self._lock:
            return self.cycle_meter.summary()

    def instruction_count(self, instruction: p.Instruction) -> int:
        with self._lock:
            return self.stats.instructions.get(instruction.name, 0)

    # --- serving ----------------------------------------------------------------------
    def serve_forever(self) -> None:
        """Read instruction packets from the pty and answer them until :meth:`stop`."""
        buffer = bytearray()
        last_rx = last_tick = self._clock()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.005)
            except (OSError, ValueError):
                break  # closed under us
            now = self._clock()
            self.loop_gaps.tick(now)
            if ready:
                try:
                    chunk = os.read(self._master, 4096)
                except BlockingIOError:
                    chunk = b''
                except OSError as exc:
                    if exc.errno == errno.EIO:  # no slave open right now
                        time.sleep(0.005)
                        continue
                    break
                if chunk:
                    buffer += chunk
                    last_rx = now
                    with self._lock:
                        self.stats.bytes_in += len(chunk)
            if buffer:
                packets, consumed, rejected = p.split_stream(buffer)
                del buffer[:consumed]
                if rejected:
                    with self._lock:
                        self.stats.rx_rejected += rejected
                if buffer and not packets and now - last_rx > RX_STALE_S:
                    buffer.clear()
                for packet in packets:
                    self._dispatch(packet, now)
            with self._lock:
                dt = now - last_tick
                last_tick = now
                for dxl_id, servo in self.servos.items():
                    silence = servo.tick(now, dt)
                    if silence:
                        self.watchdog_expiries.append((now, dxl_id, silence))

    def _dispatch(self, packet: p.Packet, received: float | None = None) -> None:
        """Answer one instruction; paced replies are timed from ``received``."""
        if packet.is_status:
            return
        with self._lock:
            name = (p.Instruction(packet.instruction).name
                    if packet.instruction in p.Instruction._value2member_map_
                    else f'0x{packet.instruction:02X}')
            self.stats.instructions[name] = self.stats.instructions.get(name, 0) + 1
            wire = (len(p.build_instruction(packet.id, packet.instruction, packet.params))
                    * 10.0 / self.baud)
            self.cycle_meter.observe(packet.instruction, packet.params,
                                     received if received is not None else self._clock(), wire)
            replies = self._handle(packet, self._clock())
            faults = self.faults
        if self.pace and replies:
            # The instruction's own wire time and one latency-timer flush come before the
            # first reply; the rest follow back to back, as on the wire.
            spent = self._clock() - (received if received is not None else self._clock())
            first, rest = replies[0]
            replies = [(max(0.0, first + wire + self.usb_latency_s - spent), rest),
                       *replies[1:]]
        for delay, reply in replies:
            self._send(reply, delay + faults.delay_s, faults)

    def _live(self, dxl_id: int, now: float) -> EmulatedServo | None:
        """The servo if it is on the bus and answering (not missing, not rebooting)."""
        servo = self.servos.get(dxl_id)
        if servo is None or dxl_id in self.faults.missing_ids or servo.rebooting_until:
            return None
        servo.last_instruction = now
        return servo

    def _handle(self, packet: p.Packet, now: float) -> list[tuple[float, bytes]]:
        """Execute one instruction; return ``(delay_s, reply)`` pairs to send."""
        inst, params = packet.instruction, packet.params
        if packet.id == p.BROADCAST_ID:
            return self._handle_broadcast(inst, params, now)
        servo = self._live(packet.id, now)
        if servo is None:
            return []
        delay = servo.get('return_delay_time') * 2e-6

        def status(error: int, data: bytes = b'') -> list[tuple[float, bytes]]:
            return [(delay, p.build_status(packet.id, error | servo.error_byte_alert, data))]

        if inst == p.Instruction.PING:
            data = p.X_SERIES['model_number'].encode(servo.get('model_number'))
            return status(0, data + bytes((servo.get('firmware_version'),)))
        if inst == p.Instruction.READ:
            if len(params) != 4:
                return status(p.StatusError.DATA_LENGTH)
            address, length = _u16(params, 0), _u16(params, 2)
            error, data = servo.read(address, length)
            return status(error, data)
        if inst == p.Instruction.WRITE:
            if len(params) < 3:
                return status(p.StatusError.DATA_LENGTH)
            return status(servo.write(_u16(params, 0), params[2:]))
        if inst == p.Instruction.REBOOT:
            reply = status(0)
            servo.reboot(now, self.reboot_time_s)
            return reply
        return status(p.StatusError.INSTRUCTION)

    def _handle_broadcast(self, inst: int, params: bytes,
                          now: float) -> list[tuple[float, bytes]]:
        if inst == p.Instruction.PING:
            replies = []
            for dxl_id in sorted(self.servos):
                servo = self._live(dxl_id, now)
                if servo is not None:
                    data = (p.X_SERIES['model_number'].encode(servo.get('model_number'))
                            + bytes((servo.get('firmware_version'),)))
                    replies.append((servo.get('return_delay_time') * 2e-6,
                                    p.build_status(dxl_id, servo.error_byte_alert, data)))
            return replies
        if inst == p.Instruction.SYNC_WRITE and len(params) >= 4:
            address, length = _u16(params, 0), _u16(params, 2)
            body = params[4:]
            if length == 0 or len(body) % (length + 1):
                return []
            for k in range(0, len(body), length + 1):
                servo = self._live(body[k], now)
                if servo is not None:
                    servo.write(address, body[k + 1:k + 1 + length])
            return []
        if inst == p.Instruction.SYNC_READ and len(params) >= 5:
            address, length = _u16(params, 0), _u16(params, 2)
            replies = []
            for dxl_id in params[4:]:
                servo = self._live(dxl_id, now)
                if servo is not None:
                    error, data = servo.read(address, length)
                    replies.append((servo.get('return_delay_time') * 2e-6,
                                    p.build_status(dxl_id, error | servo.error_byte_alert,
                                                   data)))
            return replies
        if inst == p.Instruction.FAST_SYNC_READ and len(params) >= 5:
            return self._fast_sync_read(params, now)
        if inst == p.Instruction.REBOOT:
            for dxl_id in sorted(self.servos):
                servo = self._live(dxl_id, now)
                if servo is not None:
                    servo.reboot(now, self.reboot_time_s)
        return []

    def _fast_sync_read(self, params: bytes, now: float) -> list[tuple[float, bytes]]:
        if self.faults.no_fast_sync:
            return []
        address, length = _u16(params, 0), _u16(params, 2)
        ids = list(params[4:])
        blocks = []
        delay = 0.0
        for dxl_id in ids:
            servo = self._live(dxl_id, now)
            if servo is None:
                break  # the chain stops at the first silent device
            error, data = servo.read(address, length)
            if error:
                data = bytes(length)
            blocks.append((dxl_id, error | servo.error_byte_alert, data))
            delay = max(delay, servo.get('return_delay_time') * 2e-6)
        if not blocks:
            return []
        full = p.build_fast_sync_status(
            blocks + [(i, 0, bytes(length)) for i in ids[len(blocks):]])
        if len(blocks) < len(ids):
            full = full[:7 + 1 + len(blocks) * (length + 4)]
        return [(delay, full)]

    def _send(self, reply: bytes, delay: float, faults: FaultConfig) -> None:
        with self._lock:
            if faults.drop_rate and self._rng.random() < faults.drop_rate:
                self.stats.replies_dropped += 1
                return
            if faults.corrupt_rate and self._rng.random() < faults.corrupt_rate:
                data = bytearray(reply)
                index = self._rng.randrange(7, len(data))
                data[index] ^= 1 << self._rng.randrange(8)
                reply = bytes(data)
                self.stats.replies_corrupted += 1
        if self.pace:
            delay += len(reply) * 10.0 / self.baud
        if delay > 0:
            time.sleep(delay)
        try:
            os.write(self._master, reply)
        except BlockingIOError:
            return  # nobody reads the slave and its buffer is full
        except OSError:
            return
        with self._lock:
            self.stats.replies_sent += 1
            self.stats.bytes_out += len(reply)


def _u16(data: bytes, offset: int) -> int:
    return data[offset] | (data[offset + 1] << 8)


# --- CLI ----------------------------------------------------------------------------------

def parse_ids(text: str) -> list[int]:
    """``'1-18'`` or ``'1,2,5-7'`` -> list of IDs."""
    ids: list[int] = []
    for part in text.split(','):
        part = part.strip()
        if not part:
            continue
        if '-' in part:
            lo, hi = (int(x) for x in part.split('-', 1))
            ids.extend(range(lo, hi + 1))
        else:
            ids.append(int(part))
    if not ids:
        raise ValueError(f'no IDs in {text!r}')
    return ids


def _hardware_error(text: str) -> tuple[int, int]:
    dxl_id, _, bits = text.partition(':')
    value = int(bits, 0) if bits else 0x20
    return int(dxl_id), value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='dxl_emulator',
        description='Emulated Dynamixel X-series servos (Protocol 2.0) on a pseudo-terminal. '
                    'Prints the pty slave path; point driver_node\'s "port" at it (or at '
                    '--link).')
    parser.add_argument('--ids', default='1-18', help='servo IDs, e.g. 1-18 or 1,2,5-7')
    parser.add_argument('--model', default='XM430-W350', choices=sorted(BUILTIN_MODELS))
    parser.add_argument('--firmware', type=int, default=None,
                        help='firmware version reported (fast sync read needs >= 45); '
                             'default 48, or 44 with --no-fast-sync')
    parser.add_argument('--baud', type=int, default=1_000_000,
                        help='baud rate held in the Baud Rate item and used by --pace')
    parser.add_argument('--link', help='create a symlink to the pty slave at this path')
    parser.add_argument('--path-file', help='write the pty slave path to this file')
    parser.add_argument('--drop-rate', type=float, default=0.0,
                        help='probability of dropping a reply')
    parser.add_argument('--corrupt-rate', type=float, default=0.0,
                        help='probability of flipping a bit in a reply')
    parser.add_argument('--delay-ms', type=float, default=0.0,
                        help='extra delay before every reply (ms)')
    parser.add_argument('--missing-id', type=int, action='append', default=[],
                        help='an ID that does not answer (repeatable)')
    parser.add_argument('--hardware-error', type=_hardware_error, action='append', default=[],
                        metavar='ID[:BITS]',
                        help='latch Hardware Error Status bits on an ID (default 0x20, '
                             'overload); repeatable')
    parser.add_argument('--no-fast-sync', action='store_true',
                        help='ignore Fast Sync Read (firmware older than v45)')
    parser.add_argument('--pace', action='store_true',
                        help='delay replies by their wire time at --baud')
    parser.add_argument('--usb-latency-ms', type=float, default=0.0,
                        help='with --pace: the USB latency timer added once per reply (ms)')
    parser.add_argument('--reboot-time', type=float, default=0.2,
                        help='seconds a servo is silent after a reboot')
    parser.add_argument('--seed', type=int, default=0, help='seed of the fault RNG')
    parser.add_argument('--log-level', default='INFO')
    return parser


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run hexapod_driver dxl_emulator``."""
    opts = build_parser().parse_args(sys.argv[1:] if args is None else list(args))
    logging.basicConfig(level=opts.log_level.upper(), format='%(name)s: %(message)s')
    try:
        faults = FaultConfig(drop_rate=opts.drop_rate, corrupt_rate=opts.corrupt_rate,
                             delay_s=opts.delay_ms / 1000.0,
                             missing_ids=frozenset(opts.missing_id),
                             no_fast_sync=opts.no_fast_sync)
        # Servos that ignore Fast Sync Read are old ones: say so in the firmware version,
        # as the real ones do (the driver then never tries it).
        firmware = opts.firmware if opts.firmware is not None else (
            OLD_FIRMWARE if opts.no_fast_sync else CURRENT_FIRMWARE)
        emulator = DxlEmulator(parse_ids(opts.ids), opts.model, firmware=firmware,
                               baud=opts.baud, faults=faults,
                               hardware_errors=dict(opts.hardware_error), seed=opts.seed,
                               reboot_time_s=opts.reboot_time, pace=opts.pace,
                               usb_latency_s=opts.usb_latency_ms / 1000.0, link=opts.link,
                               path_file=opts.path_file)
    except ValueError as exc:
        LOG.error('%s', exc)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    path = emulator.start()
    print(f'dxl_emulator: {len(emulator.servos)} x {emulator.model.name} on {path}', flush=True)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        emulator.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
