"""Start, supervise and stop a graph of ROS 2 nodes without ``ros2 launch``.

``ros2 launch`` is not on our registries, so a graph is a YAML file (see
``config/*.yaml``) naming, per node, the package, the executable, the parameter files
and overrides. Executables are resolved exactly like ``ros2 run`` does (ament index,
``<prefix>/lib/<package>/<executable>``), parameter files in ``share/<package>/config``.
Each node runs in its own process group so one signal stops it and its children.

This module imports no rclpy: it only manages processes, so tests drive it directly.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import pathlib
import signal
import subprocess
import threading
import time
from typing import IO, Any, Callable, Mapping, Sequence

import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from hexapod_description.params import flatten
from hexapod_description.realtime import ENV_VAR as REALTIME_ENV, RealtimeError, RealtimeSettings
from hexapod_description.realtime import KernelWorkerBoost

LOG = logging.getLogger('hexapod_bringup.graph')


class GraphError(Exception):
    """A graph file is invalid or a node cannot be started."""


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of a graph."""

    name: str  #: node name (``__node`` remap) and log prefix
    package: str  #: ament package of the executable
    executable: str  #: console script in ``<prefix>/lib/<package>``
    params: tuple[str, ...] = ()  #: ``<package>/<file>`` in share/<package>/config, or a path
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)  #: -p name:=value
    args: tuple[str, ...] = ()  #: extra command-line arguments before --ros-args
    required: bool = True  #: the graph stops when a required node exits
    respawn: bool = False  #: restart the node when it exits (not for required nodes)
    max_respawns: int = 3  #: give up restarting after this many exits
    #: Real-time settings of the process (``HEXAPOD_REALTIME``, hexapod_description.realtime),
    #: e.g. ``priority=80,cpus=3,lock_memory=1,gc=freeze``; '' = normal scheduling.
    realtime: str = ''
    #: Stopped only once every other node has exited (a recorder that must see the
    #: controllers' parting commands).
    stop_last: bool = False
    #: Names of this node's parameters that hold paths (a serial port a simulator creates):
    #: the node starts only once each exists, made after the graph started (not a link
    #: left by an earlier run), within :data:`WAIT_FOR_TIMEOUT_S`.
    wait_for: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class GraphSpec:
    """A named set of nodes that run together."""

    name: str
    nodes: tuple[NodeSpec, ...]
    env: Mapping[str, str] = dataclasses.field(default_factory=dict)
    #: SCHED_FIFO priority for the kernel's unbound workers while the graph runs (they move
    #: serial bytes to the readers: ``hexapod_description.realtime.KernelWorkerBoost``);
    #: 0 leaves them alone.
    kernel_worker_priority: int = 0


_NODE_KEYS = {f.name for f in dataclasses.fields(NodeSpec)}


def parse_graph(data: Mapping[str, Any], source: str = '<graph>') -> GraphSpec:
    """Build a :class:`GraphSpec` from parsed YAML, naming the offending entry on error."""
    if not isinstance(data, Mapping) or not isinstance(data.get('nodes'), list):
        raise GraphError(f'{source}: expected a mapping with a "nodes" list')
    nodes = []
    for i, entry in enumerate(data['nodes']):
        if not isinstance(entry, Mapping):
            raise GraphError(f'{source}: nodes[{i}] is not a mapping')
        unknown = set(entry) - _NODE_KEYS
        missing = {'name', 'package', 'executable'} - set(entry)
        if unknown or missing:
            raise GraphError(f'{source}: nodes[{i}]: unknown keys {sorted(unknown)}, '
                             f'missing keys {sorted(missing)}')
        fields = dict(entry)
        fields['params'] = tuple(fields.get('params', ()))
        fields['args'] = tuple(str(a) for a in fields.get('args', ()))
        fields['overrides'] = dict(fields.get('overrides') or {})
        fields['realtime'] = str(fields.get('realtime') or '')
        fields['wait_for'] = tuple(str(a) for a in fields.get('wait_for', ()))
        node = NodeSpec(**fields)
        try:
            RealtimeSettings.parse(node.realtime)
        except RealtimeError as exc:
            raise GraphError(f'{source}: node {node.name}: realtime: {exc}') from exc
        if node.required and node.respawn:
            raise GraphError(f'{source}: node {node.name}: a required node cannot respawn')
        nodes.append(node)
    names = [n.name for n in nodes]
    if len(set(names)) != len(names):
        raise GraphError(f'{source}: duplicate node names in {names}')
    env = {str(k): str(v) for k, v in (data.get('env') or {}).items()}
    workers = data.get('kernel_worker_priority', 0)
    if isinstance(workers, bool) or not isinstance(workers, int) or not 0 <= workers <= 99:
        raise GraphError(f'{source}: kernel_worker_priority must be an integer 0-99, '
                         f'got {workers!r}')
    return GraphSpec(name=str(data.get('name', source)), nodes=tuple(nodes), env=env,
                     kernel_worker_priority=workers)


#: How often a graph with ``kernel_worker_priority`` looks for new kernel workers (s).
KERNEL_WORKER_RESCAN_S = 1.0
#: How long a node's ``wait_for`` paths may take to appear (s).
WAIT_FOR_TIMEOUT_S = 60.0
#: A ``wait_for`` path older than the graph's start by more than this is stale (s).
_FRESH_SLACK_S = 0.5

#: The recorder ``with_recorder`` adds (``ros2 run hexapod_bringup record``).
RECORDER_NAME = 'recorder'


def with_recorder(graph: GraphSpec, bag: pathlib.Path | str,
                  topics: Sequence[str] | None = None) -> GraphSpec:
    """``graph`` with a ``record`` node writing the bag directory ``bag``.

    It starts first (it sees every node's first message) and stops last (it sees their
    parting ones); it is not required, so a recorder that fails leaves the robot running.
    """
    overrides: dict[str, Any] = {'output': str(bag)}
    if topics is not None:
        overrides['topics'] = list(topics)
    recorder = NodeSpec(name=RECORDER_NAME, package='hexapod_bringup', executable='record',
                        overrides=overrides, required=False, stop_last=True)
    if any(n.name == RECORDER_NAME for n in graph.nodes):
        raise GraphError(f'graph {graph.name} already has a node named {RECORDER_NAME}')
    return dataclasses.replace(graph, nodes=(recorder, *graph.nodes))


def load_graph(name_or_path: str) -> GraphSpec:
    """Load a graph by name (``config/<name>.yaml`` of this package) or by file path."""
    path = pathlib.Path(name_or_path)
    if not path.is_file():
        share = pathlib.Path(get_package_share_directory('hexapod_bringup'))
        path = share / 'config' / f'{name_or_path}.yaml'
    if not path.is_file():
        raise GraphError(f'no graph file {name_or_path!r} (looked for {path})')
    return parse_graph(yaml.safe_load(path.read_text()), str(path))


def _ros_value(value: Any) -> str:
    """Render a parameter override the way ``-p name:=value`` parses it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        # Always a decimal point and never an exponent: YAML would read '1e-05' as a
        # string, and ROS drops an override whose type differs from the parameter's.
        text = f'{value:.9f}'.rstrip('0')
        return text + '0' if text.endswith('.') else text
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_ros_value(v) for v in value) + ']'
    return str(value)


def resolve_params_file(ref: str) -> pathlib.Path:
    """``<package>/<file>`` -> ``share/<package>/config/<file>``; other refs are paths."""
    path = pathlib.Path(ref)
    if path.is_absolute() or path.is_file():
        return path
    package, _, filename = ref.partition('/')
    try:
        share = pathlib.Path(get_package_share_directory(package))
    except Exception as exc:  # PackageNotFoundError or a missing AMENT_PREFIX_PATH
        raise GraphError(f'parameter file {ref!r}: package {package!r} not found') from exc
    resolved = share / 'config' / filename
    if not resolved.is_file():
        raise GraphError(f'parameter file {ref!r}: {resolved} does not exist')
    return resolved


def node_parameters(node: NodeSpec, extra_overrides: Mapping[str, Any] | None = None
                    ) -> dict[str, Any]:
    """The parameters ``node`` starts with beyond its declared defaults: its params files
    (wildcard ``/**`` and its own name's sections, in order), then its overrides."""
    values: dict[str, Any] = {}
    for ref in node.params:
        data = yaml.safe_load(resolve_params_file(ref).read_text()) or {}
        for section in ('/**', node.name, f'/{node.name}'):
            values.update(flatten((data.get(section) or {}).get('ros__parameters') or {}))
    values.update(node.overrides)
    values.update(extra_overrides or {})
    return values


def node_command(node: NodeSpec, namespace: str = '',
                 extra_overrides: Mapping[str, Any] | None = None) -> list[str]:
    """The argv that ``ros2 run`` would execute for ``node`` with its parameters."""
    try:
        prefix = pathlib.Path(get_package_prefix(node.package))
    except Exception as exc:
        raise GraphError(f'node {node.name}: package {node.package!r} not found') from exc
    exe = prefix / 'lib' / node.package / node.executable
    if not exe.is_file():
        raise GraphError(f'node {node.name}: no executable {exe}')
    argv = [str(exe), *node.args, '--ros-args', '-r', f'__node:={node.name}']
    if namespace:
        argv += ['-r', f'__ns:={namespace}']
    for ref in node.params:
        argv += ['--params-file', str(resolve_params_file(ref))]
    overrides = {**node.overrides, **(extra_overrides or {})}
    for key, value in overrides.items():
        argv += ['-p', f'{key}:={_ros_value(value)}']
    return argv


@dataclasses.dataclass
class _Running:
    spec: NodeSpec
    argv: list[str]
    process: subprocess.Popen[bytes]
    log_file: IO[bytes] | None = None
    respawns: int = 0


#: The simulator parameter and value that make a graph step as fast as its controller
#: answers (``hexapod_sim_bridge``'s ``mode``), instead of on the wall clock.
LOCKSTEP = ('mode', 'lockstep')


def free_running(graph: GraphSpec, node_overrides: Mapping[str, Mapping[str, Any]]) -> bool:
    """Whether a node of ``graph`` runs in lockstep (its file's or the run's overrides):
    then no node sleeps between periods, and their ``realtime:`` settings do not apply."""
    key, value = LOCKSTEP
    return any({**node.overrides, **node_overrides.get(node.name, {})}.get(key) == value
               for node in graph.nodes)


class GraphRunner:
    """Runs the nodes of a graph as child processes and supervises them.

    Args:
        graph: what to run.
        namespace: ROS namespace for every node (moves the whole robot).
        overrides: extra ``-p`` overrides applied to every node (e.g. use_sim_time).
        node_overrides: per node name, extra overrides.
        log_dir: where each node's stdout/stderr goes (``<name>.log``); None = inherit.
        clock: monotonic clock, injectable for tests.
    """

    def __init__(self, graph: GraphSpec, *, namespace: str = '',
                 overrides: Mapping[str, Any] | None = None,
                 node_overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 log_dir: pathlib.Path | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.graph = graph
        self.namespace = namespace
        self.overrides = dict(overrides or {})
        self.node_overrides = {k: dict(v) for k, v in (node_overrides or {}).items()}
        unknown = set(self.node_overrides) - {n.name for n in graph.nodes}
        if unknown:
            raise GraphError(f'overrides for nodes not in graph {graph.name}: {sorted(unknown)}')
        if free_running(graph, self.node_overrides) and any(n.realtime for n in graph.nodes):
            LOG.info('%s steps in lockstep: its nodes run at normal priority (a free-running '
                     'loop at SCHED_FIFO would starve every other process)', graph.name)
            self.graph = dataclasses.replace(graph, nodes=tuple(
                dataclasses.replace(n, realtime='') for n in graph.nodes))
        self.log_dir = log_dir
        self._clock = clock
        self._running: dict[str, _Running] = {}
        self.exit_reason: str | None = None
        self._workers: KernelWorkerBoost | None = None
        self._workers_stop = threading.Event()
        self._workers_thread: threading.Thread | None = None

    def _log_file(self, spec: NodeSpec) -> IO[bytes] | None:
        if self.log_dir is None:
            return None
        self.log_dir.mkdir(parents=True, exist_ok=True)
        return open(self.log_dir / f'{spec.name}.log', 'ab')  # closed by stop()

    def _spawn(self, spec: NodeSpec, argv: list[str],
               out: IO[bytes] | None) -> subprocess.Popen[bytes]:
        env = {**os.environ, **self.graph.env}
        if spec.realtime:
            env[REALTIME_ENV] = spec.realtime
        LOG.info('starting %s: %s', spec.name, ' '.join(argv))
        return subprocess.Popen(
            argv, env=env, stdout=out, stderr=subprocess.STDOUT if out else None,
            stdin=subprocess.DEVNULL, start_new_session=True)

    def start(self) -> None:
        """Start every node in file order (build all argv first so errors come before spawns)."""
        commands = {
            n.name: node_command(n, self.namespace,
                                 {**self.overrides, **self.node_overrides.get(n.name, {})})
            for n in self.graph.nodes}
        started = time.time()
        if self.graph.kernel_worker_priority:
            self._boost_kernel_workers(self.graph.kernel_worker_priority)
        for spec in self.graph.nodes:
            self._wait_for(spec, started)
            argv, log_file = commands[spec.name], self._log_file(spec)
            self._running[spec.name] = _Running(spec, argv, self._spawn(spec, argv, log_file),
                                                log_file)

    @property
    def kernel_worker_boost(self) -> KernelWorkerBoost | None:
        """The kernel workers raised for this graph (None when it asks for none, or after
        :meth:`stop`)."""
        return self._workers

    def _boost_kernel_workers(self, priority: int) -> None:
        """Raise the kernel's unbound workers now and, for those it makes later, every
        :data:`KERNEL_WORKER_RESCAN_S` until :meth:`stop` puts them back."""
        boost = self._workers = KernelWorkerBoost(priority)
        self._workers_stop.clear()

        def apply() -> None:
            said = bool(boost.refused)
            raised = boost.apply()
            if raised:
                LOG.debug('kernel workers %s at SCHED_FIFO %d', raised, priority)
            if boost.refused and not said:  # once: a refusal repeats for every new worker
                LOG.warning('kernel workers stay at normal priority: %s', boost.refused)

        apply()
        if not boost.found:
            LOG.warning('kernel workers stay at normal priority: none visible in /proc '
                        '(a PID namespace without the kernel threads?)')
        LOG.info('kernel workers: %d at SCHED_FIFO %d while the graph runs',
                 len(boost.boosted), priority)

        def loop() -> None:
            while not self._workers_stop.wait(KERNEL_WORKER_RESCAN_S):
                apply()

        self._workers_thread = threading.Thread(target=loop, name='kernel-workers',
                                                daemon=True)
        self._workers_thread.start()

    def _wait_for(self, spec: NodeSpec, started: float) -> None:
        """Block until the paths of ``spec.wait_for`` exist and are fresh, or raise."""
        if not spec.wait_for:
            return
        values = node_parameters(spec, {**self.overrides,
                                        **self.node_overrides.get(spec.name, {})})
        paths = [pathlib.Path(str(values.get(name, ''))) for name in spec.wait_for]
        deadline = self._clock() + WAIT_FOR_TIMEOUT_S

        def fresh(path: pathlib.Path) -> bool:
            try:
                return path.lstat().st_mtime >= started - _FRESH_SLACK_S
            except OSError:
                return False

        while not all(fresh(p) for p in paths):
            failure = self.poll()
            if failure is not None:
                raise GraphError(f'{failure} while {spec.name} waited for '
                                 f'{[str(p) for p in paths]}')
            if self._clock() > deadline:
                raise GraphError(f'node {spec.name}: {[str(p) for p in paths]} did not appear '
                                 f'within {WAIT_FOR_TIMEOUT_S:.0f} s')
            time.sleep(0.05)

    def poll(self) -> str | None:
        """Check the children once; respawn where allowed. Returns a stop reason or None."""
        for name, run in self._running.items():
            code = run.process.poll()
            if code is None:
                continue
            if run.spec.respawn and run.respawns < run.spec.max_respawns:
                run.respawns += 1
                LOG.warning('%s exited with %s; respawn %d/%d', name, code, run.respawns,
                            run.spec.max_respawns)
                run.process = self._spawn(run.spec, run.argv, run.log_file)
                continue
            if run.spec.required or run.spec.respawn:
                return f'node {name} exited with code {code}'
        return None

    def pids(self) -> dict[str, int]:
        """Process id of each node (for tests and diagnostics)."""
        return {name: run.process.pid for name, run in self._running.items()}

    def alive(self) -> dict[str, bool]:
        """Whether each node's process is still running."""
        return {name: run.process.poll() is None for name, run in self._running.items()}

    def exit_codes(self) -> dict[str, int | None]:
        """Exit status of each node's process (None while it runs)."""
        return {name: run.process.poll() for name, run in self._running.items()}

    def spin(self, until: Callable[[], bool] | None = None, period: float = 0.2) -> str:
        """Supervise until a node fails, ``until()`` is true, or SIGINT/SIGTERM arrives."""
        stop: dict[str, str | None] = {'reason': None}

        def _on_signal(signum: int, _frame: Any) -> None:
            stop['reason'] = f'received {signal.Signals(signum).name}'

        previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            while (reason := stop['reason']) is None:
                failure = self.poll()
                if failure is not None:
                    stop['reason'] = failure
                elif until is not None and until():
                    stop['reason'] = 'done'
                else:
                    time.sleep(period)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        # stop['reason'] again: a signal that came after the loop ended has the last word.
        self.exit_reason = stop['reason'] or reason
        return self.exit_reason

    def stop(self, grace_s: float = 5.0, term_s: float = 2.0) -> dict[str, int | None]:
        """SIGINT every node (reverse start order), then SIGTERM, then SIGKILL stragglers.

        Nodes marked ``stop_last`` get the same sequence once all the others are gone.
        """
        runs = list(self._running.values())[::-1]
        self._stop_group([r for r in runs if not r.spec.stop_last], grace_s, term_s)
        self._stop_group([r for r in runs if r.spec.stop_last], grace_s, term_s)
        codes: dict[str, int | None] = {}
        for run in runs:
            codes[run.spec.name] = run.process.poll()
            if run.log_file is not None:
                run.log_file.close()
        if self._workers is not None and self._workers_thread is not None:
            self._workers_stop.set()
            self._workers_thread.join()
            self._workers.restore()
            self._workers = None
        return codes

    def _stop_group(self, runs: list[_Running], grace_s: float, term_s: float) -> None:
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, term_s),
                            (signal.SIGKILL, 1.0)):
            pending = [r for r in runs if r.process.poll() is None]
            if not pending:
                break
            for run in pending:
                if sig != signal.SIGINT:
                    LOG.warning('%s did not stop; sending %s', run.spec.name, sig.name)
                try:
                    os.killpg(run.process.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = self._clock() + wait_s
            while self._clock() < deadline and any(r.process.poll() is None for r in pending):
                time.sleep(0.05)


def run_graph(graph: GraphSpec, **kwargs: Any) -> int:
    """Start ``graph``, supervise it until a failure or a signal, stop it; exit code."""
    runner = GraphRunner(graph, **kwargs)
    runner.start()
    try:
        reason = runner.spin()
    finally:
        runner.stop()
    LOG.info('graph %s stopped: %s', graph.name, reason)
    return 0 if reason in ('done', 'received SIGINT', 'received SIGTERM') else 1
