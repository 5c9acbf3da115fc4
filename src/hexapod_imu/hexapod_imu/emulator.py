"""A pseudo-terminal EBIMU-9DOFV5: answers the set-up commands, streams a motion, injects faults.

The emulator owns the master side of a pty; clients open the slave path (or a symlink to it,
as udev would make) with pyserial, unchanged. It keeps the sensor's settings across an
unplug (they live in the sensor's non-volatile memory), starts streaming at power-on, and
writes lines at the configured period from a ``Motion`` given in REP-103, converted to the
sensor's frame with the inverse of the axis remap the driver is expected to apply.

Faults: garbage bursts between lines, truncated lines, corrupted lines (a non-numeric
value, a missing value, NaN, a non-unit quaternion), pauses (total silence), unplug and
replug (a new pty behind the same link), and a mute sensor that answers no command. Each
injected fault maps to exactly one ``DropReason`` of the parser, counted in ``injected``.
No rclpy here.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import logging
import math
import os
import pathlib
import random
import re
import select
import signal
import sys
import threading
import time
import tty
from typing import Callable

from hexapod_description.gaps import GapMeter
from hexapod_imu import motion as motion_mod
from hexapod_imu import protocol
from hexapod_imu.parser import DEG_TO_RAD, STANDARD_GRAVITY, AxisRemap, DropReason

LOG = logging.getLogger('hexapod_imu.emulator')

#: Power-on settings of the emulated sensor: quaternion only, 100 Hz. Deliberately not what
#: the driver wants, so a driver that skips the set-up sees the wrong field count.
FACTORY_OUTPUTS: dict[str, int] = {
    b.name: (b.on if b.off is None else b.off) for b in protocol.BLOCKS}
FACTORY_PERIOD_MS = 10
#: Magnetic field in the world frame (arbitrary units), for the magnetometer block.
WORLD_FIELD = (0.22, 0.0, -0.42)
#: Garbage never contains the framing bytes, so each burst is exactly one GARBAGE drop.
_GARBAGE_ALPHABET = bytes(b for b in range(256)
                          if b not in b'*<\n' and not bytes([b]).isspace())
_COMMAND_TOKEN = re.compile(rb'<[^<>]{0,32}>')
#: Corruptions of a good line and the drop reason each one must produce.
CORRUPTIONS: tuple[DropReason, ...] = (
    DropReason.NOT_NUMERIC, DropReason.FIELD_COUNT, DropReason.NON_FINITE,
    DropReason.BAD_QUATERNION)


@dataclasses.dataclass
class Faults:
    """Fault probabilities per line (independent draws) and the mute switch."""

    garbage_probability: float = 0.0
    truncate_probability: float = 0.0
    corrupt_probability: float = 0.0
    mute: bool = False  #: answer no command (a sensor at another baud rate, or not an EBIMU)

    def __post_init__(self) -> None:
        for name in ('garbage_probability', 'truncate_probability', 'corrupt_probability'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {value!r}')


def _rotate_inverse(q: motion_mod.Quat, v: motion_mod.Vec3) -> motion_mod.Vec3:
    """Express world vector ``v`` in the body frame of orientation ``q`` (x, y, z, w)."""
    x, y, z, w = q
    # v' = v + 2 w (v x u) + 2 u x (u x v) with u = -(x, y, z): rotation by the conjugate.
    ux, uy, uz = -x, -y, -z
    tx = 2.0 * (uy * v[2] - uz * v[1])
    ty = 2.0 * (uz * v[0] - ux * v[2])
    tz = 2.0 * (ux * v[1] - uy * v[0])
    return (v[0] + w * tx + (uy * tz - uz * ty),
            v[1] + w * ty + (uz * tx - ux * tz),
            v[2] + w * tz + (ux * ty - uy * tx))


def format_values(state: motion_mod.MotionState, outputs: dict[str, int], remap: AxisRemap,
                  t_ms: int) -> list[str]:
    """The values of one line for ``state`` in the sensor's frame, units and precision."""
    qx, qy, qz = remap.invert(state.orientation[:3])
    qw = state.orientation[3]
    values: list[str] = []
    if outputs['quaternion'] == 1:
        roll, pitch, yaw = motion_mod.euler_from_quat((qx, qy, qz, qw))
        values += [f'{math.degrees(a):.2f}' for a in (roll, pitch, yaw)]
    else:
        values += [f'{c:.4f}' for c in (qz, qy, qx, qw)]
    if outputs['gyro']:
        g = remap.invert(state.angular_velocity)
        values += [f'{c / DEG_TO_RAD:.2f}' for c in g]
    if outputs['accel']:
        a = remap.invert(state.specific_force)
        values += [f'{c / STANDARD_GRAVITY:.3f}' for c in a]
    if outputs['magnetometer']:
        m = remap.invert(_rotate_inverse(state.orientation, WORLD_FIELD))
        values += [f'{c:.3f}' for c in m]
    if outputs['temperature']:
        values.append('25.0')
    if outputs['timestamp']:
        values.append(str(t_ms))
    return values


def encode_line(values: list[str]) -> bytes:
    """``*v1,v2,...\\r\\n``."""
    return protocol.LINE_START + ','.join(values).encode('ascii') + protocol.LINE_END


class EbimuEmulator:
    """The emulated sensor on a pty, run on a thread of its own.

    Args:
        motion: ground truth in REP-103 (default: ``ScriptedMotion()``).
        remap: the axis remap from this sensor's frame to REP-103 (how it is mounted).
        faults: fault probabilities; may be changed while running.
        seed: seed of the fault draws.
        link: a symlink to create to the current slave (like a udev rule), or None.
        path_file: a file to write the path clients should open, rewritten on replug.
    """

    def __init__(self, motion: motion_mod.Motion | None = None,
                 remap: tuple[str, str, str] = ('x', '-y', '-z'),
                 faults: Faults | None = None, seed: int = 0,
                 link: str | os.PathLike | None = None,
                 path_file: str | os.PathLike | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 history_length: int = 20000) -> None:
        self.motion = motion or motion_mod.ScriptedMotion()
        self.remap = AxisRemap(remap)
        self.faults = faults or Faults()
        self.outputs = dict(FACTORY_OUTPUTS)
        self.period_ms = FACTORY_PERIOD_MS
        self.streaming = True
        self.link = pathlib.Path(link) if link else None
        self.path_file = pathlib.Path(path_file) if path_file else None
        #: (sensor time s, state) of every complete, valid line written.
        self.history: collections.deque[tuple[float, motion_mod.MotionState]] = \
            collections.deque(maxlen=history_length)
        #: Every command received, in order, and the faults injected by drop reason.
        self.commands: list[str] = []
        self.injected: collections.Counter[DropReason] = collections.Counter()
        self.lines_sent = 0
        self.bytes_lost = 0
        #: bytes that arrived while paused: the sensor never heard them (a test's proof that
        #: a command reached a silent sensor, rather than a wait that hopes it did)
        self.bytes_unheard = 0
        #: how late each line went out against its schedule, when over 20 ms
        self.late_lines = GapMeter(0.02)
        self.plugged = False
        self._clock = clock
        self._rng = random.Random(seed)
        self._master: int | None = None
        self._slave: int | None = None
        self._slave_name = ''
        self._rx = b''
        self._paused_until = 0.0
        self._cut_open = False
        self._t0 = clock()
        self._requests: collections.deque[Callable[[], None]] = collections.deque()
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- public control (thread-safe) ---------------------------------------------------
    @property
    def path(self) -> str:
        """The path a client opens: the link if there is one, else the current slave."""
        return str(self.link) if self.link else self._slave_name

    def start(self) -> 'EbimuEmulator':
        """Plug in and start streaming."""
        self._plug()
        self._thread = threading.Thread(target=self._run, name='ebimu-emulator', daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and unplug."""
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._unplug()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def unplug(self) -> None:
        """Pull the USB cable: the pty goes away (readers get EIO) and so does the link."""
        self._call(self._unplug)

    def replug(self) -> None:
        """Plug the cable back in: a new pty behind the same link, streaming again."""
        self._call(self._plug)

    def pause(self, seconds: float) -> None:
        """Go silent (no lines, no replies) for ``seconds``."""
        self._paused_until = self._clock() + seconds

    def inject_garbage(self) -> None:
        """Write one garbage burst now."""
        self._call(lambda: self._inject(self._garbage(), DropReason.GARBAGE))

    def __enter__(self) -> 'EbimuEmulator':
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- plumbing (emulator thread) ----------------------------------------------------
    def _call(self, fn: Callable[[], object], timeout: float = 5.0) -> None:
        """Run ``fn`` on the emulator thread (so no fd is closed under a select)."""
        if self._thread is None or not self._thread.is_alive():
            fn()
            return
        done = threading.Event()

        def job() -> None:
            try:
                fn()
            finally:
                done.set()
        self._requests.append(job)
        self._wake()
        if not done.wait(timeout):
            raise TimeoutError('emulator thread did not run the request')

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b'!')
        except OSError:
            pass

    def _plug(self) -> None:
        if self.plugged:
            return
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no CR/LF translation: a UART moves bytes unchanged
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._slave_name = os.ttyname(slave)
        self._rx = b''
        self.streaming = True  # power-on auto start
        self.plugged = True
        if self.link:
            tmp = self.link.with_name(self.link.name + '.tmp')
            tmp.unlink(missing_ok=True)
            os.symlink(self._slave_name, tmp)
            os.replace(tmp, self.link)
        if self.path_file:
            tmp = self.path_file.with_name(self.path_file.name + '.tmp')
            tmp.write_text(self.path + '\n')
            os.replace(tmp, self.path_file)
        LOG.info('plugged in at %s', self.path)

    def _unplug(self) -> None:
        if not self.plugged:
            return
        self.plugged = False
        if self.link:
            self.link.unlink(missing_ok=True)
        for fd in (self._master, self._slave):
            if fd is None:  # both are open while plugged
                continue
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = None
        LOG.info('unplugged')

    def _run(self) -> None:
        next_tick = self._clock()
        while not self._stop.is_set():
            while self._requests:
                self._requests.popleft()()
            wait = max(0.0, next_tick - self._clock())
            fds = [self._wake_r] + ([self._master] if self._master is not None else [])
            readable, _, _ = select.select(fds, [], [], wait)
            if self._wake_r in readable:
                os.read(self._wake_r, 64)
            if self._master is not None and self._master in readable:
                self._read_commands(self._master)
            now = self._clock()
            if now >= next_tick:
                self.late_lines.observe(now, now - next_tick)
                self._tick(now)
                period = self.period_ms / 1000.0
                next_tick += period
                if next_tick < now:  # fell behind (a loaded machine): skip, never burst
                    next_tick = now + period

    def _read_commands(self, master: int) -> None:
        try:
            data = os.read(master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:  # no reader on the slave side: nothing was sent to us
            return
        if self._clock() < self._paused_until:
            self.bytes_unheard += len(data)
            return
        self._rx = (self._rx + data)[-512:]
        end = 0
        for match in _COMMAND_TOKEN.finditer(self._rx):
            self._command(match.group().decode('ascii', 'replace'))
            end = match.end()
        self._rx = self._rx[end:]

    def _command(self, text: str) -> None:
        self.commands.append(text)
        if not self._apply(text):
            LOG.info('ignored command %s', text)
            return
        if not self.faults.mute:
            self._write(protocol.REPLY_OK.encode('ascii') + protocol.LINE_END)

    def _apply(self, text: str) -> bool:
        """Apply one command; False if this sensor does not take it."""
        try:
            stem, arg = protocol.split_command(text)
        except protocol.ProtocolError:
            return False
        if text in (protocol.CMD_STOP, protocol.CMD_START):
            self.streaming = text == protocol.CMD_START
            return True
        if text == protocol.ASCII_MODE_COMMAND:
            return True
        if stem == protocol.PERIOD_COMMAND and arg is not None:
            lo, hi = protocol.PERIOD_MS_RANGE
            if lo <= arg <= hi:
                self.period_ms = arg
                return True
            return False
        for block in protocol.BLOCKS:
            allowed = {block.on} | ({1} if block.off is None else {block.off})
            if stem == block.command and arg in allowed:
                self.outputs[block.name] = arg
                return True
        return False

    def _tick(self, now: float) -> None:
        if not self.plugged or not self.streaming or now < self._paused_until:
            return
        t = now - self._t0
        state = self.motion.state(t)
        values = format_values(state, self.outputs, self.remap, int(t * 1000.0))
        rng, faults = self._rng, self.faults
        # Garbage right after a truncated line would become part of that line's body and
        # be counted once, as TRUNCATED; skipping it keeps one count per injected fault.
        if rng.random() < faults.garbage_probability and not self._cut_open:
            self._inject(self._garbage(), DropReason.GARBAGE)
        self._cut_open = False
        if rng.random() < faults.corrupt_probability:
            reason = rng.choice(CORRUPTIONS)
            self._inject(encode_line(self._corrupt(values, reason)), reason)
        elif rng.random() < faults.truncate_probability:
            line = encode_line(values)
            self._cut_open = self._inject(line[:rng.randrange(2, len(line) - 3)],
                                          DropReason.TRUNCATED)
        elif self._write(encode_line(values)):
            self.lines_sent += 1
            self.history.append((t, state))

    def _garbage(self) -> bytes:
        return bytes(self._rng.choice(_GARBAGE_ALPHABET) for _ in range(self._rng.randint(1, 24)))

    def _corrupt(self, values: list[str], reason: DropReason) -> list[str]:
        values = list(values)
        i = self._rng.randrange(len(values))
        if reason is DropReason.NOT_NUMERIC:
            values[i] = values[i][:-1] + 'x'
        elif reason is DropReason.FIELD_COUNT:
            del values[i]
        elif reason is DropReason.NON_FINITE:
            values[i] = self._rng.choice(('nan', 'inf', '-inf'))
        else:  # BAD_QUATERNION: the attitude block scaled by 1.5
            values[:4] = [f'{1.5 * float(v):.4f}' for v in values[:4]]
        return values

    def _write(self, data: bytes) -> bool:
        """Write all of ``data`` or count it lost (a full buffer, nobody reading)."""
        if self._master is None:
            return False
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(self._master, view):]
            except OSError:  # BlockingIOError included: the pty buffer is full
                self.bytes_lost += len(view)
                return False
        return True

    def _inject(self, data: bytes, fault: DropReason) -> bool:
        """Write a fault and count it under the drop reason it must cause."""
        written = self._write(data)
        if written:
            self.injected[fault] += 1
        return written


def _arg_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='imu_emulator',
        description='EBIMU-9DOFV5 emulator on a pseudo-terminal: answers the set-up commands '
                    'and streams a scripted motion, with fault injection.')
    parser.add_argument('--path-file', help='write the port path to open into this file')
    parser.add_argument('--link', help='create this symlink to the pty (like a udev rule)')
    parser.add_argument('--remap', default='x,-y,-z',
                        help='axis remap sensor -> REP-103 the driver should use, written '
                             'with "=" when it starts with a minus: --remap=-y,x,z '
                             '(default: x,-y,-z)')
    parser.add_argument('--motion-file', help='CSV with columns t,roll,pitch,yaw (s, rad)')
    defaults = motion_mod.ScriptedMotion()
    for field in dataclasses.fields(motion_mod.ScriptedMotion):
        parser.add_argument(f'--{field.name.replace("_", "-")}', type=float,
                            default=getattr(defaults, field.name),
                            help=f'scripted motion {field.name} (default %(default)s)')
    parser.add_argument('--garbage-prob', type=float, default=0.0)
    parser.add_argument('--truncate-prob', type=float, default=0.0)
    parser.add_argument('--corrupt-prob', type=float, default=0.0)
    parser.add_argument('--mute', action='store_true', help='answer no command')
    parser.add_argument('--pause-every', type=float, default=0.0, metavar='S')
    parser.add_argument('--pause-for', type=float, default=0.5, metavar='S')
    parser.add_argument('--unplug-every', type=float, default=0.0, metavar='S')
    parser.add_argument('--unplug-for', type=float, default=1.0, metavar='S')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds (default: run until signalled)')
    return parser


def main(args: list[str] | None = None) -> int:
    """Run the emulator until SIGINT/SIGTERM or ``--duration``."""
    opts = _arg_parser().parse_args(sys.argv[1:] if args is None else args)
    logging.basicConfig(level=logging.INFO, format='imu_emulator: %(message)s')
    try:
        if opts.motion_file:
            motion: motion_mod.Motion = motion_mod.MotionFile(opts.motion_file)
        else:
            names = [f.name for f in dataclasses.fields(motion_mod.ScriptedMotion)]
            motion = motion_mod.ScriptedMotion(**{name: getattr(opts, name) for name in names})
        faults = Faults(opts.garbage_prob, opts.truncate_prob, opts.corrupt_prob, opts.mute)
        remap = tuple(s.strip() for s in opts.remap.split(','))
        emulator = EbimuEmulator(motion, remap, faults, opts.seed, opts.link, opts.path_file)
    except (ValueError, OSError) as exc:
        LOG.error('%s', exc)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    emulator.start()
    start = time.monotonic()
    next_pause = opts.pause_every or math.inf
    next_unplug = opts.unplug_every or math.inf
    try:
        while not stop.wait(0.05):
            elapsed = time.monotonic() - start
            if opts.duration and elapsed >= opts.duration:
                break
            if elapsed >= next_pause:
                emulator.pause(opts.pause_for)
                next_pause += opts.pause_every
            if elapsed >= next_unplug:
                emulator.unplug()
                if stop.wait(opts.unplug_for):
                    break
                emulator.replug()
                next_unplug += opts.unplug_every
    finally:
        emulator.stop()
    LOG.info('sent %d lines; injected %s; commands %s', emulator.lines_sent,
             {k.value: v for k, v in emulator.injected.items()}, emulator.commands)
    return 0


if __name__ == '__main__':
    sys.exit(main())
