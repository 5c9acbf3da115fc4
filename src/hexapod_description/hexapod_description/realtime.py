"""Real-time scheduling of a node process: SCHED_FIFO, CPU affinity, locked memory, GC.

A 50 Hz loop in Python on a loaded computer misses its deadline when the kernel runs
something else first (CPU starvation), when it pages, and when the garbage collector walks
every long-lived object. The settings come from the environment variable
``HEXAPOD_REALTIME`` (``bringup`` sets it per node from the graph file's ``realtime:``
entry), e.g. ``priority=80,cpus=2-3,lock_memory=1,gc=freeze``:

* ``priority`` (1-99): SCHED_FIFO at that priority (0, the default: normal scheduling);
  needs CAP_SYS_NICE or an RLIMIT_RTPRIO (systemd ``LimitRTPRIO``);
* ``cpus``: CPU affinity (``2``, ``2-3``, ``0,2``);
* ``lock_memory`` (0/1): ``mlockall`` of current and future pages (``LimitMEMLOCK``);
* ``gc=freeze``: after start-up, one full collection and ``gc.freeze()``: the objects
  alive then (modules, the node, its buffers) are never scanned again, so a collection in
  the loop only walks what the loop itself allocated. Nodes freeze again where their loop
  starts (:func:`refreeze`: the driver's activate, the policy's enable).

Refusals (no permission, no such CPU) are reported and the node runs on with what it got:
a robot is better off slower than not running. No rclpy here.
"""

from __future__ import annotations

import collections
import ctypes
import ctypes.util
import dataclasses
import gc
import os
import pathlib
import time
from typing import Callable

ENV_VAR = 'HEXAPOD_REALTIME'
#: True while :func:`refreeze` collects: :class:`GcPauses` counts that pause apart.
_freezing = False
_MCL_CURRENT, _MCL_FUTURE = 1, 2


class RealtimeError(ValueError):
    """A ``HEXAPOD_REALTIME`` text that does not parse (the message says what is wrong)."""


def _parse_cpus(text: str) -> tuple[int, ...]:
    cpus: set[int] = set()
    for part in text.split(':'):
        low, _, high = part.partition('-')
        try:
            first, last = int(low), int(high or low)
        except ValueError as exc:
            raise RealtimeError(f'cpus: {text!r} is not a CPU list like 2, 2-3 or 0:2') from exc
        if first < 0 or last < first:
            raise RealtimeError(f'cpus: {part!r} is not a CPU range')
        cpus.update(range(first, last + 1))
    return tuple(sorted(cpus))


@dataclasses.dataclass(frozen=True)
class RealtimeSettings:
    """What :func:`apply` asks of the kernel and of the garbage collector."""

    #: SCHED_FIFO priority, 1-99; 0 keeps normal scheduling.
    priority: int = 0
    #: CPUs the process may run on; empty keeps the inherited affinity.
    cpus: tuple[int, ...] = ()
    #: Lock current and future pages in RAM.
    lock_memory: bool = False
    #: Collect once after start-up and freeze what is alive then.
    freeze_gc: bool = False

    @property
    def requested(self) -> bool:
        return bool(self.priority or self.cpus or self.lock_memory or self.freeze_gc)

    @classmethod
    def parse(cls, text: str) -> 'RealtimeSettings':
        """``priority=80,cpus=2-3,lock_memory=1,gc=freeze`` (any subset; '' = nothing).

        CPU lists use ``:`` between items inside the comma-separated text (``cpus=0:2``).
        """
        settings = cls()
        for item in filter(None, (part.strip() for part in text.split(','))):
            key, sep, value = item.partition('=')
            if not sep:
                raise RealtimeError(f'{item!r} is not key=value')
            if key == 'priority':
                if not value.isdigit() or not 0 <= int(value) <= 99:
                    raise RealtimeError(f'priority must be 0-99, got {value!r}')
                settings = dataclasses.replace(settings, priority=int(value))
            elif key == 'cpus':
                settings = dataclasses.replace(settings, cpus=_parse_cpus(value))
            elif key == 'lock_memory':
                if value not in ('0', '1'):
                    raise RealtimeError(f'lock_memory must be 0 or 1, got {value!r}')
                settings = dataclasses.replace(settings, lock_memory=value == '1')
            elif key == 'gc':
                if value not in ('freeze', 'default'):
                    raise RealtimeError(f'gc must be freeze or default, got {value!r}')
                settings = dataclasses.replace(settings, freeze_gc=value == 'freeze')
            else:
                raise RealtimeError(f'unknown key {key!r} (priority, cpus, lock_memory, gc)')
        return settings

    def to_text(self) -> str:
        """The ``HEXAPOD_REALTIME`` text of these settings (what ``bringup`` exports)."""
        parts = []
        if self.priority:
            parts.append(f'priority={self.priority}')
        if self.cpus:
            parts.append('cpus=' + ':'.join(str(c) for c in self.cpus))
        if self.lock_memory:
            parts.append('lock_memory=1')
        if self.freeze_gc:
            parts.append('gc=freeze')
        return ','.join(parts)


def from_environment(environ: dict[str, str] | None = None) -> RealtimeSettings:
    """The settings in ``HEXAPOD_REALTIME`` (none when unset)."""
    return RealtimeSettings.parse((os.environ if environ is None else environ).get(ENV_VAR, ''))


def prepare(settings: RealtimeSettings) -> list[str]:
    """Affinity and locked memory for this process, first thing (before the DDS threads
    and the node's buffers exist); one line per outcome. The priority comes after the
    start-up (:func:`raise_priority`)."""
    notes = []
    if settings.cpus:
        try:
            os.sched_setaffinity(0, settings.cpus)
            notes.append(f'CPU affinity {list(settings.cpus)}')
        except OSError as exc:
            notes.append(f'CPU affinity {list(settings.cpus)} refused: {exc.strerror}')
    if settings.lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            notes.append('memory locked')
        else:
            notes.append(f'memory lock refused: {os.strerror(ctypes.get_errno())} '
                         f'(needs CAP_IPC_LOCK or LimitMEMLOCK)')
    return notes


def raise_priority(settings: RealtimeSettings) -> list[str]:
    """SCHED_FIFO for every thread of this process (the DDS threads too); threads made
    later inherit it from the thread that makes them.

    Called once the node is built, not before: start-up work (imports, loading an ONNX
    session, the full collection of :func:`settle_gc`) at a real-time priority kept both
    cores of the 2-core VM busy for 430 ms, and the kernel's normal-priority worker that
    moves pty (and USB-serial) data waited that long: the emulated bus fell silent for the
    driver (``perf sched``, 2026-12-17, hexapod_hil's README).
    """
    if not settings.priority:
        return []
    param = os.sched_param(settings.priority)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, param)
    except OSError as exc:
        return [f'SCHED_FIFO priority {settings.priority} refused: {exc.strerror} '
                f'(needs CAP_SYS_NICE or LimitRTPRIO)']
    threads = 0
    for tid in _thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            threads += 1
        except OSError:  # a thread that ended meanwhile
            pass
    return [f'SCHED_FIFO priority {settings.priority} ({threads} threads)']


def _thread_ids() -> list[int]:
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return []


def settle_gc(settings: RealtimeSettings) -> list[str]:
    """After start-up: collect once and freeze the survivors (when asked)."""
    return refreeze(settings, 'start-up')


def refreeze(settings: RealtimeSettings, moment: str) -> list[str]:
    """Collect and freeze again at ``moment`` (when asked): what a node builds after
    start-up (a driver's bus and buffers at configure, the modules it imports then) is
    long-lived too, and left unfrozen it is walked by every full collection in the loop.
    Call it where a pause is harmless: before a loop starts, in an operator's service
    call (the driver's start-up freeze, 24.5 ms beside its running bus loop in a HIL soak,
    was not)."""
    if not settings.freeze_gc:
        return []
    before = gc.get_freeze_count()
    global _freezing
    _freezing = True
    try:
        gc.collect()
    finally:
        _freezing = False
    gc.freeze()
    after = gc.get_freeze_count()
    return [f'gc frozen after {moment}: {after} objects ({after - before} new)']


#: Long pauses :class:`GcPauses` keeps for :meth:`GcPauses.unread_long` between reads.
LONG_PAUSES_KEPT = 100


class GcPauses:
    """Times the garbage collector's pauses in this process (``gc.callbacks``).

    A stall of a loop that no scheduler figure explains is either the process's own work
    or a collection; this says which: per generation, how many collections ran and the
    longest, and when the longest of all ended. The node's own collections before a
    freeze (:func:`refreeze`, where no loop waits on it) are counted apart, as
    ``freezes``. ``clock`` is injectable for tests."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._started: float | None = None
        self.counts = [0, 0, 0]  #: collections per generation
        self.max_s = [0.0, 0.0, 0.0]  #: longest pause per generation (s)
        self.longest_at: float | None = None  #: clock time the longest pause ended
        self.over_5ms = 0  #: pauses longer than 5 ms (a tenth of a 50 Hz period)
        self.freezes = 0  #: collections of :func:`refreeze`
        self.freeze_max_s = 0.0  #: the longest of them (s)
        #: (clock time it ended, length s, generation) of each pause over 5 ms not yet
        #: taken by :meth:`unread_long`, the latest ``LONG_PAUSES_KEPT``
        self.long_pauses: collections.deque[tuple[float, float, int]] = collections.deque(
            maxlen=LONG_PAUSES_KEPT)

    def install(self) -> 'GcPauses':
        if self._on_gc not in gc.callbacks:
            gc.callbacks.append(self._on_gc)
        return self

    def remove(self) -> None:
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)

    def _on_gc(self, phase: str, info: dict) -> None:
        now = self._clock()
        if phase == 'start':
            self._started = now
            return
        if self._started is None:
            return
        pause, self._started = now - self._started, None
        if _freezing:
            self.freezes += 1
            self.freeze_max_s = max(self.freeze_max_s, pause)
            return
        generation = min(int(info.get('generation', 2)), 2)
        self.counts[generation] += 1
        if pause > max(self.max_s):
            self.longest_at = now
        self.max_s[generation] = max(self.max_s[generation], pause)
        if pause > 0.005:
            self.over_5ms += 1
            self.long_pauses.append((now, pause, generation))

    def unread_long(self) -> list[tuple[float, float, int]]:
        """The pauses over 5 ms since the last call, oldest first (for a log that lines
        them up with a loop's stalls)."""
        taken = []
        while self.long_pauses:
            taken.append(self.long_pauses.popleft())
        return taken

    def summary(self) -> str:
        """``gen0 120 (max 0.4 ms), gen1 11 (max 0.9 ms), gen2 1 (max 31.0 ms), 1 over 5 ms;
        2 freezes (max 20.3 ms)``."""
        parts = [f'gen{g} {n} (max {m * 1e3:.1f} ms)'
                 for g, (n, m) in enumerate(zip(self.counts, self.max_s))]
        return (', '.join(parts) + f', {self.over_5ms} over 5 ms; '
                f'{self.freezes} freezes (max {self.freeze_max_s * 1e3:.1f} ms)')


#: The name prefix of the kernel's unbound workers: the tty layer hands received serial
#: bytes (a pty's, the U2D2's through ftdi_sio) to the line discipline in one of them.
KERNEL_WORKER_PREFIX = 'kworker/u'
_KTHREADD_PID = 2


def unbound_kernel_workers(proc: pathlib.Path = pathlib.Path('/proc')) -> list[int]:
    """PIDs of the kernel's unbound workers (threads of kthreadd named ``kworker/u...``)."""
    pids = []
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            comm = (entry / 'comm').read_text().strip()
            stat = (entry / 'stat').read_text()
        except OSError:  # gone meanwhile
            continue
        fields = stat.rpartition(')')[2].split()
        if comm.startswith(KERNEL_WORKER_PREFIX) and len(fields) > 1 \
                and int(fields[1]) == _KTHREADD_PID:
            pids.append(int(entry.name))
    return sorted(pids)


class KernelWorkerBoost:
    """Keeps the unbound kernel workers at SCHED_FIFO ``priority`` (1: above every
    normal-priority process, below the graph's nodes) while a real-time graph runs.

    A real-time thread reading a serial line waits in the kernel until such a worker has
    run (``flush_work`` in the tty layer); at normal priority the worker queues behind any
    busy process, so the reader's priority is lost. Measured on the HIL graph with one busy
    core (2026-12-17, ``src/hexapod_hil/README.md``, "Known issues"): stalls of 20-44 ms in
    6 of 20 stand-ups and one trip without it, none with it. Workers are made and retired
    by the kernel, so :meth:`apply` runs again every so often and boosts the new ones; only
    workers at normal scheduling are touched, and :meth:`restore` puts those back.
    """

    def __init__(self, priority: int, proc: pathlib.Path = pathlib.Path('/proc'),
                 setscheduler: Callable[[int, int, os.sched_param], None] = os.sched_setscheduler,
                 getscheduler: Callable[[int], int] = os.sched_getscheduler) -> None:
        if not 1 <= priority <= 99:
            raise RealtimeError(f'kernel worker priority must be 1-99, got {priority}')
        self.priority = priority
        self._proc = proc
        self._set, self._get = setscheduler, getscheduler
        #: the workers this object raised (restored by :meth:`restore`)
        self.boosted: set[int] = set()
        #: why a boost was refused ('' while none was)
        self.refused = ''
        #: how many workers the last :meth:`apply` found (0 where /proc shows no kernel
        #: threads, as in a container's own PID namespace)
        self.found = 0

    def apply(self) -> list[int]:
        """Raise every worker still at normal scheduling; returns the PIDs raised now."""
        raised = []
        workers = unbound_kernel_workers(self._proc)
        self.found = len(workers)
        self.boosted &= set(workers)  # retired ones (their PIDs may come back as others)
        for pid in workers:
            if pid in self.boosted:
                continue
            try:
                if self._get(pid) != os.SCHED_OTHER:
                    continue  # set by someone else: not ours to change or restore
                self._set(pid, os.SCHED_FIFO, os.sched_param(self.priority))
            except ProcessLookupError:
                continue
            except OSError as exc:
                self.refused = f'SCHED_FIFO {self.priority} for kernel worker {pid}: ' \
                               f'{exc.strerror}'
                continue
            self.boosted.add(pid)
            raised.append(pid)
        return raised

    def restore(self) -> None:
        """Normal scheduling again for the workers :meth:`apply` raised."""
        for pid in sorted(self.boosted):
            try:
                self._set(pid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:  # retired meanwhile
                pass
        self.boosted.clear()
