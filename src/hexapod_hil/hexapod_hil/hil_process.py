"""The simulator in a process of its own, so nothing of ROS can hold up its wires.

``hil_sim`` measured (``perf sched``, 2026-12-17): the physics thread, the Dynamixel
emulator's serving loop and the EBIMU's line writer, all Python threads of one process,
stopped together for 60-440 ms, while the node's main thread slept inside a Fast DDS
publish (``sim/odom``, ``/diagnostics``) waiting on a lock of the middleware's own
threads, still holding the GIL: the driver then saw 5 silent reads, or the policy stale
``joint_states``, and went ``safe``. With the publication synchronous the stalls grew to
330-440 ms. The threads that answer the wires now live in a child process without
rclpy; the node talks to it over a pipe (a request and its answer, microseconds), and a
publish that blocks holds up only the node.

:class:`HilProcess` has the part of :class:`~hexapod_hil.hil_core.HilSim`'s interface
the node uses. The child applies the node's real-time settings (``HEXAPOD_REALTIME``,
inherited) to itself, the priority once the simulator is built (as the nodes do, see
``hexapod_description.realtime.raise_priority``), freezes its start-up objects out of
the garbage collector when asked, and stops the simulator (unplugging both wires, so
their links go) when told to or when the pipe closes: a parent that dies, even by
SIGKILL, leaves no simulator behind.
No rclpy.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import multiprocessing.connection
import signal
import sys
import threading
from typing import Any, Sequence

from hexapod_description import realtime
from hexapod_hil.hil_core import HilConfig, HilError, HilSim
from hexapod_sim_bridge.sim_core import GroundTruth

LOG = logging.getLogger('hexapod_hil.process')

#: How long the child may take to import MuJoCo and build the scene (s).
START_TIMEOUT_S = 60.0
#: How long one request may take before the child counts as hung (s).
REQUEST_TIMEOUT_S = 10.0
#: The child's process name (at most 15 bytes, the kernel's limit).
CHILD_NAME = 'hil_sim_core'
_PR_SET_NAME = 15
#: The calls a parent may make: everything else is refused by the child.
METHODS = frozenset({'start', 'stop', 'ground_truth', 'sim_time', 'push', 'set_missing_ids',
                     'set_imu_plugged', 'status'})


def _name_process(name: str) -> None:
    """The kernel's name of this thread and the threads it starts (``ps``, ``perf sched``,
    ``top``), so the wires' threads are told apart from the node's."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the name stays python3
        pass


def _name_threads() -> None:
    """Give each Python thread of this process its Python name in the kernel too
    (``/proc/<pid>/task/<tid>/comm``, at most 15 bytes), so a per-thread sampler tells the
    physics from the bus loop."""
    for thread in threading.enumerate():
        tid = thread.native_id
        if tid is None or thread is threading.main_thread():
            continue
        try:
            with open(f'/proc/self/task/{tid}/comm', 'w') as comm:
                comm.write(thread.name[:15])
        except OSError:  # not Linux, or the thread ended meanwhile
            pass


def _serve(conn: multiprocessing.connection.Connection, config: HilConfig) -> None:
    """The child: build the simulator, then answer requests until told to stop or the
    parent's end of the pipe closes."""
    # A Ctrl-C reaches the whole process group: the parent decides when the wires go
    # (after the policy's parting zero and the driver's torque off have crossed them).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _name_process(CHILD_NAME)
    # The emulators answer from Python threads: a shorter GIL switch interval than the
    # default 5 ms keeps a reply from waiting behind the physics thread.
    sys.setswitchinterval(0.0005)
    settings = realtime.from_environment()
    notes = realtime.prepare(settings)
    try:
        sim = HilSim(config)
    except Exception as exc:  # sent to the parent, which refuses to start with it
        conn.send(('error', f'{type(exc).__name__}: {exc}'))
        return
    notes += realtime.settle_gc(settings) + realtime.raise_priority(settings)
    sim.gc_pauses = realtime.GcPauses().install()  # after the freeze's own collection
    conn.send(('ready', notes))
    try:
        while True:
            try:
                method, args = conn.recv()
            except (EOFError, OSError):
                return  # the parent is gone
            if method not in METHODS:
                conn.send(('error', f'unknown request {method!r}'))
                continue
            try:
                value = getattr(sim, method)
                result = value(*args) if callable(value) else value
            except Exception as exc:  # the parent raises it as its own
                conn.send(('raise', (type(exc).__name__, str(exc))))
                continue
            if method == 'start':
                _name_threads()
            conn.send(('ok', result))
            if method == 'stop':
                return
    finally:
        sim.stop()


class HilProcess:
    """A :class:`HilSim` in a child process (see the module docstring)."""

    def __init__(self, config: HilConfig) -> None:
        self._links = (config.dxl_link, config.imu_link)
        ctx = multiprocessing.get_context('spawn')
        self._conn, child = ctx.Pipe()
        self._lock = threading.Lock()
        self._process = ctx.Process(target=_serve, args=(child, config), name='hil-sim-core',
                                    daemon=True)
        self._process.start()
        child.close()
        if not self._conn.poll(START_TIMEOUT_S):
            self._kill()
            raise HilError(f'the simulator process did not start within {START_TIMEOUT_S} s')
        try:
            kind, payload = self._conn.recv()
        except EOFError:
            self._kill()
            raise HilError(f'the simulator process exited at start '
                           f'(exit code {self._process.exitcode})') from None
        if kind != 'ready':
            self._process.join(timeout=5.0)
            raise HilError(str(payload))
        #: what the child applied of the real-time settings (for the node's log)
        self.realtime_notes: list[str] = list(payload)

    def _call(self, method: str, *args: Any) -> Any:
        with self._lock:
            if not self._process.is_alive():
                raise HilError(f'the simulator process has exited '
                               f'(exit code {self._process.exitcode})')
            self._conn.send((method, args))
            if not self._conn.poll(REQUEST_TIMEOUT_S):
                # Its late answer would be taken for the next request's: end it.
                self._kill()
                raise HilError(f'the simulator process did not answer {method!r} within '
                               f'{REQUEST_TIMEOUT_S} s; stopped it')
            try:
                kind, payload = self._conn.recv()
            except EOFError:
                raise HilError(f'the simulator process exited during {method!r}') from None
        if kind == 'ok':
            return payload
        if kind == 'raise':
            name, message = payload
            if name == 'ValueError':
                raise ValueError(message)
            raise HilError(f'{name}: {message}')
        raise HilError(str(payload))

    def _kill(self) -> None:
        self._process.kill()
        self._process.join(timeout=5.0)

    # --- HilSim's interface, as the node uses it -----------------------------------------
    def start(self) -> None:
        """Plug both wires in (their links appear) and start the physics."""
        self._call('start')

    def stop(self) -> None:
        """Stop the physics and unplug both wires; the child exits. Idempotent."""
        if self._process.is_alive():
            try:
                self._call('stop')
            except HilError as exc:
                LOG.warning('stopping the simulator process: %s; killing it', exc)
                self._kill()
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._kill()
        self._conn.close()
        for link in self._links:  # a child that was killed left its links to dead ptys
            if link.is_symlink() and not link.exists():
                link.unlink(missing_ok=True)

    @property
    def sim_time(self) -> float:
        return float(self._call('sim_time'))

    @property
    def alive(self) -> bool:
        return self._process.is_alive()

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def ground_truth(self) -> GroundTruth:
        return self._call('ground_truth')

    def push(self, delta_v: Sequence[float]) -> None:
        """Kick the torso at the next physics step; ``ValueError`` for a malformed kick."""
        self._call('push', tuple(float(v) for v in delta_v))

    def set_missing_ids(self, ids: Sequence[int]) -> None:
        self._call('set_missing_ids', [int(i) for i in ids])

    def set_imu_plugged(self, plugged: bool) -> None:
        self._call('set_imu_plugged', bool(plugged))

    def status(self) -> dict[str, Any]:
        return self._call('status')
