"""Recording a graph to rosbag2-compatible MCAP: the parts that need no ROS.

The ``record`` node (:mod:`hexapod_bringup.record`) hands each serialized message to a
:class:`QueuedWriter`; a thread of its own moves it into a :class:`BagWriter`, so a slow
disk fills a bounded queue (and counts what it drops) instead of blocking a callback.
The bag is a rosbag2 directory: ``<name>_0.mcap``, ``<name>_1.mcap``, ... (a new file
when :class:`SplitPolicy` says so) and ``metadata.yaml`` written on close. Each file is
an MCAP of the ``ros2`` profile as ``ros2 bag record -s mcap`` writes it: schemas in
``ros2msg`` (the ``.msg`` text with its dependencies), messages in ``cdr``, channel
metadata ``offered_qos_profiles``, zstd chunks. A file cut short (SIGKILL) keeps every
chunk written before; the open chunk is lost (its size bounds the loss).

Nothing here imports rclpy; the message files are found through an injectable reader,
so tests drive every part directly.
"""

from __future__ import annotations

import collections
import dataclasses
import importlib
import logging
import os
import pathlib
import re
import threading
from typing import IO, Any, Callable, Mapping, Sequence

import yaml

LOG = logging.getLogger('hexapod_bringup.recording')

#: The topics ``record`` takes by default (docs/design.md §3; ``/clock`` is absolute).
DEFAULT_TOPICS = ('cmd_vel', 'joint_states', 'imu/data', 'joint_effort_cmd',
                  'joint_position_cmd', '/diagnostics', 'sim/odom', '/clock', '/rosout')

#: rosbag2's storage identifier, message encoding and metadata version (Jazzy).
STORAGE_ID = 'mcap'
SERIALIZATION = 'cdr'
METADATA_VERSION = 9
#: The line between a definition and each of its dependencies (rosbag2's ``ros2msg``).
DEFINITION_SEPARATOR = '=' * 80


@dataclasses.dataclass(frozen=True)
class KnownTopic:
    """A topic of the contract: its type and the QoS its publishers offer."""

    type: str  #: ``package/msg/Name``
    reliable: bool
    transient_local: bool = False


#: docs/design.md §3, by the name a topic list uses. The recorder subscribes to these at
#: once (nothing after its start is missed); other topics wait for a publisher to appear.
KNOWN_TOPICS: dict[str, KnownTopic] = {
    'cmd_vel': KnownTopic('geometry_msgs/msg/Twist', True),
    'joint_states': KnownTopic('sensor_msgs/msg/JointState', False),
    'imu/data': KnownTopic('sensor_msgs/msg/Imu', False),
    'joint_effort_cmd': KnownTopic('sensor_msgs/msg/JointState', True),
    'joint_position_cmd': KnownTopic('sensor_msgs/msg/JointState', True),
    '/diagnostics': KnownTopic('diagnostic_msgs/msg/DiagnosticArray', True),
    'sim/odom': KnownTopic('nav_msgs/msg/Odometry', True),
    'sim/push': KnownTopic('geometry_msgs/msg/Vector3', True),
    '/clock': KnownTopic('rosgraph_msgs/msg/Clock', True),
    '/rosout': KnownTopic('rcl_interfaces/msg/Log', True, transient_local=True),
}


# --- message definitions --------------------------------------------------------------
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def split_type(type_name: str) -> tuple[str, str]:
    """``('sensor_msgs', 'JointState')`` of ``sensor_msgs/msg/JointState`` (or ``pkg/Name``)."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'not a message type: {type_name!r}')


def field_types(definition: str, package: str) -> list[str]:
    """The non-primitive field types of a ``.msg`` text, as ``package/msg/Name``."""
    out: list[str] = []
    for line in definition.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        base = re.split(r'[\[<]', tokens[0], maxsplit=1)[0]
        if len(tokens) < 2 or base in _PRIMITIVES:  # constants are primitives too
            continue
        if '/' not in base:
            base = f'std_msgs/{base}' if base == 'Header' else f'{package}/{base}'
        pkg, name = split_type(base)
        out.append(f'{pkg}/msg/{name}')
    return out


def message_definition(type_name: str, read_msg: Callable[[str], str]) -> str:
    """The complete ``ros2msg`` definition: the type's text, then each dependency once.

    ``read_msg('pkg/msg/Name')`` returns a ``.msg`` file's text (:func:`read_msg_file`).
    """
    pkg, name = split_type(type_name)
    top = f'{pkg}/msg/{name}'
    texts = {top: read_msg(top)}
    order: list[str] = []
    pending = field_types(texts[top], pkg)
    while pending:
        dep = pending.pop(0)
        if dep in texts:
            continue
        texts[dep] = read_msg(dep)
        order.append(dep)
        pending.extend(field_types(texts[dep], split_type(dep)[0]))
    parts = [texts[top].rstrip('\n')]
    for dep in order:
        parts.append(f'{DEFINITION_SEPARATOR}\nMSG: {dep}\n{texts[dep].rstrip(chr(10))}')
    return '\n'.join(parts) + '\n'


def read_msg_file(type_name: str) -> str:
    """The ``.msg`` text of an installed type: ``<prefix>/share/<pkg>/msg/<Name>.msg``.

    The prefix is the ament index's, else the one above the Python package (a venv of
    PyPI ROS wheels installs share/ beside lib/ without indexing every message package).
    """
    pkg, name = split_type(type_name)
    candidates: list[pathlib.Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(pathlib.Path(get_package_share_directory(pkg)))
    except (LookupError, OSError, ValueError):
        pass
    module_file = getattr(importlib.import_module(pkg), '__file__', None)
    if module_file:
        for parent in pathlib.Path(module_file).resolve().parents[1:6]:
            candidates.append(parent / 'share' / pkg)
    for share in candidates:
        path = share / 'msg' / f'{name}.msg'
        if path.is_file():
            return path.read_text(encoding='utf-8')
    raise FileNotFoundError(f'no {name}.msg of {pkg} in {[str(c) for c in candidates]}')


# --- QoS --------------------------------------------------------------------------------
def _duration(ns: int) -> dict[str, int]:
    return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}


#: rosbag2's "infinite" duration (RMW_DURATION_INFINITE) in ns.
INFINITE_NS = 2 ** 63 - 1


@dataclasses.dataclass(frozen=True)
class Qos:
    """One offered QoS profile, in the words of rosbag2's v9 metadata."""

    reliability: str = 'reliable'  #: reliable, best_effort
    durability: str = 'volatile'  #: volatile, transient_local
    history: str = 'keep_last'
    depth: int = 10
    liveliness: str = 'automatic'
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness_lease_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict[str, Any]:
        return {'history': self.history, 'depth': self.depth,
                'reliability': self.reliability, 'durability': self.durability,
                'deadline': _duration(self.deadline_ns), 'lifespan': _duration(self.lifespan_ns),
                'liveliness': self.liveliness,
                'liveliness_lease_duration': _duration(self.liveliness_lease_ns),
                'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions}


def qos_yaml(profiles: Sequence[Qos]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (a YAML list)."""
    if not profiles:
        return ''
    return yaml.safe_dump([p.as_dict() for p in profiles], default_flow_style=False,
                          sort_keys=False).strip()


def contract_qos(known: KnownTopic) -> Qos:
    """What the contract says a topic's publishers offer (used until one is seen)."""
    return Qos(reliability='reliable' if known.reliable else 'best_effort',
               durability='transient_local' if known.transient_local else 'volatile')


# --- the bag ----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TopicInfo:
    """What a bag needs to know of a topic besides its messages."""

    name: str  #: fully qualified (``/cmd_vel``, ``/hexapod/joint_states``)
    type: str  #: ``package/msg/Name``
    definition: str  #: ``ros2msg`` text (:func:`message_definition`)
    offered_qos: str  #: :func:`qos_yaml`


@dataclasses.dataclass(frozen=True)
class SplitPolicy:
    """When to start the next file: past ``max_bytes`` or ``max_duration_ns`` (0 = never)."""

    max_bytes: int = 0
    max_duration_ns: int = 0

    def due(self, file_bytes: int, first_ns: int | None, now_ns: int) -> bool:
        if self.max_bytes and file_bytes >= self.max_bytes:
            return True
        return bool(self.max_duration_ns and first_ns is not None
                    and now_ns - first_ns >= self.max_duration_ns)


@dataclasses.dataclass
class FileStats:
    """One file of a bag: its name and the log-time span of its messages."""

    path: str  #: relative to the bag directory
    first_ns: int | None = None
    last_ns: int = 0
    messages: int = 0

    def add(self, log_ns: int) -> None:
        self.first_ns = log_ns if self.first_ns is None else min(self.first_ns, log_ns)
        self.last_ns = max(self.last_ns, log_ns)
        self.messages += 1


def bag_metadata(files: Sequence[FileStats], topics: Mapping[str, tuple[TopicInfo, int]],
                 compression: str, ros_distro: str) -> dict[str, Any]:
    """The content of a rosbag2 ``metadata.yaml`` (version 9) for these files and topics."""
    def span(items: Sequence[FileStats]) -> tuple[int, int]:
        firsts = [f.first_ns for f in items if f.first_ns is not None]
        if not firsts:
            return 0, 0
        start = min(firsts)
        return start, max(f.last_ns for f in items if f.messages) - start

    start, duration = span(files)
    topic_entries = []
    for info, count in topics.values():
        topic_entries.append({
            'topic_metadata': {
                'name': info.name, 'type': info.type, 'serialization_format': SERIALIZATION,
                'offered_qos_profiles': yaml.safe_load(info.offered_qos) or [],
                'type_description_hash': ''},
            'message_count': count})
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.messages for f in files),
        'topics_with_message_count': topic_entries,
        # MCAP chunk compression is inside the file: for rosbag2 the bag is uncompressed.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [{'path': f.path,
                   'starting_time': {'nanoseconds_since_epoch': span([f])[0]},
                   'duration': {'nanoseconds': span([f])[1]},
                   'message_count': f.messages} for f in files],
        'custom_data': {'recorder': 'hexapod_bringup record', 'chunk_compression': compression},
        'ros_distro': ros_distro,
    }}


class BagWriter:
    """A rosbag2 directory of MCAP files; one writer thread calls :meth:`write`.

    ``open_file(path)`` gives the binary stream of a new file (default: ``open(path,
    'wb')``). The stream is flushed whenever the MCAP writer completes a chunk, so a
    killed process leaves every completed chunk on disk.
    """

    def __init__(self, directory: pathlib.Path, split: SplitPolicy = SplitPolicy(), *,
                 compression: str = 'zstd', chunk_size: int = 256 * 1024,
                 ros_distro: str | None = None,
                 open_file: Callable[[pathlib.Path], IO[bytes]] | None = None) -> None:
        from mcap.writer import CompressionType

        self.directory = pathlib.Path(directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise FileExistsError(f'{self.directory} exists and is not empty')
        self.directory.mkdir(parents=True, exist_ok=True)
        self.split = split
        self.compression = compression
        self._compression = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                             'none': CompressionType.NONE}[compression]
        self.chunk_size = chunk_size
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO', 'jazzy')
        self._open_file = open_file or (lambda path: open(path, 'wb'))
        self.files: list[FileStats] = []
        #: topic name -> (info, messages in the whole bag)
        self.topics: dict[str, tuple[TopicInfo, int]] = {}
        self._stream: IO[bytes] | None = None
        self._mcap: Any = None
        self._channels: dict[str, int] = {}
        self._flushed_at = 0
        self.closed = False

    @property
    def bytes_written(self) -> int:
        """Bytes of the finished files plus what the open one holds so far."""
        done = sum((self.directory / f.path).stat().st_size for f in self.files[:-1])
        return done + (self._stream.tell() if self._stream is not None else 0)

    def _open(self) -> None:
        from mcap.writer import Writer

        path = f'{self.directory.name}_{len(self.files)}.mcap'
        self._stream = self._open_file(self.directory / path)
        self._mcap = Writer(self._stream, chunk_size=self.chunk_size,
                            compression=self._compression)
        self._mcap.start(profile='ros2', library='hexapod_bringup record')
        self._mcap.add_metadata('rosbag2', {'ROS_DISTRO': self.ros_distro})
        self._channels = {}
        self._flushed_at = 0
        self.files.append(FileStats(path))
        LOG.info('recording to %s', self.directory / path)

    def _close_file(self) -> None:
        if self._mcap is None or self._stream is None:
            return
        self._mcap.finish()
        self._stream.close()
        self._mcap = self._stream = None

    def write(self, topic: TopicInfo, data: bytes, log_ns: int,
              publish_ns: int | None = None) -> int:
        """Append one serialized message; returns the bytes the files grew by.

        ``log_ns``: receipt time (the recorder's clock, sim time on ``use_sim_time``);
        ``publish_ns``: the publisher's send time (its system clock), as rosbag2 writes
        them; default ``log_ns``.
        """
        if self.closed:
            raise ValueError('the bag is closed')
        before = self.bytes_written
        if self._mcap is None:
            self._open()
        elif self.split.due(self._stream.tell() if self._stream else 0,
                            self.files[-1].first_ns, log_ns):
            self._close_file()
            self._open()
        channel = self._channels.get(topic.name)
        if channel is None:
            schema = self._mcap.register_schema(topic.type, 'ros2msg',
                                                topic.definition.encode())
            channel = self._mcap.register_channel(
                topic.name, SERIALIZATION, schema,
                {'offered_qos_profiles': topic.offered_qos})
            self._channels[topic.name] = channel
        count = self.topics.get(topic.name, (topic, 0))[1]
        self.topics[topic.name] = (topic, count + 1)
        self._mcap.add_message(channel, log_time=log_ns, data=data,
                               publish_time=log_ns if publish_ns is None else publish_ns,
                               sequence=count)
        self.files[-1].add(log_ns)
        assert self._stream is not None
        if self._stream.tell() != self._flushed_at:  # a chunk went out: put it on disk
            self._stream.flush()
            self._flushed_at = self._stream.tell()
        return self.bytes_written - before

    def close(self) -> pathlib.Path:
        """Finish the open file and write ``metadata.yaml``; returns the bag directory."""
        if not self.closed:
            self._close_file()
            self.closed = True
            meta = bag_metadata(self.files, self.topics, self.compression, self.ros_distro)
            (self.directory / 'metadata.yaml').write_text(
                yaml.safe_dump(meta, default_flow_style=False, sort_keys=False),
                encoding='utf-8')
        return self.directory


# --- the writer thread ------------------------------------------------------------------
@dataclasses.dataclass
class TopicCounts:
    """Per topic: messages offered, written, dropped (queue full or writer failed)."""

    received: int = 0
    written: int = 0
    dropped: int = 0


class QueuedWriter:
    """A bounded queue in front of a sink, drained by a thread of its own.

    :meth:`offer` never blocks: a message that finds the queue full is dropped and
    counted. Best-effort topics may use only ``1 - reliable_reserve`` of the queue, so
    when the disk falls behind they are dropped first and the reliable topics (commands,
    diagnostics) keep the rest. ``sink(topic, data, log_ns, publish_ns)`` (as
    :meth:`BagWriter.write`) returns the bytes written;
    an exception from it stops the writing (``error``), and later messages count as
    dropped.
    """

    def __init__(self, sink: Callable[[TopicInfo, bytes, int, int | None], int], depth: int,
                 reliable_reserve: float = 0.25,
                 on_close: Callable[[], Any] | None = None) -> None:
        if depth < 1 or not 0.0 <= reliable_reserve < 1.0:
            raise ValueError('depth must be >= 1 and reliable_reserve in [0, 1)')
        self._sink = sink
        self._on_close = on_close
        self.depth = depth
        self.best_effort_limit = max(1, int(depth * (1.0 - reliable_reserve)))
        self._queue: collections.deque[tuple[TopicInfo, bytes, int, int | None]] = \
            collections.deque()
        self._cond = threading.Condition()
        self._closing = False
        self.counts: dict[str, TopicCounts] = {}
        self.bytes_written = 0
        self.max_queued = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()

    def _counts(self, topic: str) -> TopicCounts:
        counts = self.counts.get(topic)
        if counts is None:
            counts = self.counts[topic] = TopicCounts()
        return counts

    @property
    def queued(self) -> int:
        return len(self._queue)

    def offer(self, topic: TopicInfo, data: bytes, log_ns: int, reliable: bool,
              publish_ns: int | None = None) -> bool:
        """Queue one message for the writer; False (and counted) when it was dropped."""
        with self._cond:
            counts = self._counts(topic.name)
            counts.received += 1
            limit = self.depth if reliable else self.best_effort_limit
            if self._closing or self.error is not None or len(self._queue) >= limit:
                counts.dropped += 1
                return False
            self._queue.append((topic, data, log_ns, publish_ns))
            self.max_queued = max(self.max_queued, len(self._queue))
            self._cond.notify()
            return True

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait()
                if not self._queue:
                    return
                topic, data, log_ns, publish_ns = self._queue.popleft()
            try:
                written = self._sink(topic, data, log_ns, publish_ns)
            except Exception as exc:  # a full disk: stop writing, keep counting
                LOG.error('writing %s failed, recording stops: %s', topic.name, exc)
                with self._cond:
                    self.error = exc
                    self._counts(topic.name).dropped += 1
                    for item in self._queue:
                        self._counts(item[0].name).dropped += 1
                    self._queue.clear()
                continue
            with self._cond:
                self._counts(topic.name).written += 1
                self.bytes_written += written

    def close(self, timeout: float | None = None) -> bool:
        """Write what is queued, stop the thread, then ``on_close``; False on timeout."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout)
        if self._thread.is_alive():
            return False
        if self._on_close is not None:
            self._on_close()
        return True

    def totals(self) -> TopicCounts:
        """The counts summed over every topic."""
        with self._cond:
            return TopicCounts(sum(c.received for c in self.counts.values()),
                               sum(c.written for c in self.counts.values()),
                               sum(c.dropped for c in self.counts.values()))
