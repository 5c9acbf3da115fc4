"""``ros2 run hexapod_bringup record``: a graph's topics into a rosbag2 MCAP directory.

Subscribes to each topic of ``topics`` as serialized CDR (``raw=True``: nothing is
decoded) with the QoS its publishers offer, and hands every message, stamped with the
node clock at receipt (sim time on ``use_sim_time``) as log time and the publisher's send
time (its system clock) as publish time, as rosbag2 does, to the writer thread of
:class:`hexapod_bringup.recording.QueuedWriter`. The contract's topics
(:data:`~hexapod_bringup.recording.KNOWN_TOPICS`) are subscribed at once; any other waits
until a publisher shows its type. SIGINT/SIGTERM first take what is still in the
subscriptions (until none arrived for ``drain_quiet`` s, at most ``drain_timeout`` s: a
recorder that lags a loaded machine would otherwise lose the run's last second; after a
lag at least ``drain_resend`` s, for what reliable writers resend at their heartbeat), then
write what is queued and close the bag (``metadata.yaml``); ``bringup`` stops this node
after the others, so the controllers' parting commands are in it.
"""

from __future__ import annotations

import datetime
import functools
import importlib
import pathlib
import sys
import time
from typing import Any, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hexapod_bringup.recording import (DEFAULT_TOPICS, KNOWN_TOPICS, BagWriter, KnownTopic,
                                       Qos, QueuedWriter, SplitPolicy, TopicInfo,
                                       contract_qos, message_definition, qos_yaml,
                                       read_msg_file)
from hexapod_description.diagnostics import KIND_SOFTWARE, DiagnosticsPublisher, Level, \
    hardware_id
from hexapod_description.params import Param, ParamTable
from hexapod_description.ros_spin import StartupError, run_node

#: Every parameter the node declares.
PARAMETERS = ParamTable(
    node='recorder', package='hexapod_bringup', executable='record',
    summary='Records topics into a rosbag2 directory of MCAP files (ros2msg schemas, CDR\n'
            'messages, zstd chunks) that ros2 bag and Foxglove open. Log time is the node\n'
            'clock at receipt (use_sim_time: sim time). Status on /diagnostics at 1 Hz.',
    params=(
        Param('topics', list(DEFAULT_TOPICS),
              'topics to record (relative names resolve in the node\'s namespace)'),
        Param('output', '', 'bag directory (must not exist or be empty); \'\' = '
              './hexapod_<YYYY_MM_DD-HH_MM_SS>'),
        Param('max_bag_size', 0, 'start the next file past this many bytes (0 = never)',
              low=0),
        Param('max_bag_duration', 0.0,
              'start the next file after this many seconds of log time (0 = never)', low=0.0),
        Param('compression', 'zstd', 'MCAP chunk compression',
              choices=('zstd', 'lz4', 'none')),
        Param('chunk_size', 256 * 1024, 'bytes per MCAP chunk before compression; a kill '
              'loses at most the open chunk', low=1024, high=64 * 1024 * 1024),
        Param('queue_depth', 5000, 'messages the writer queue holds; beyond, messages are '
              'dropped and counted', low=1, high=1_000_000),
        Param('reliable_reserve', 0.25, 'share of the queue only reliable topics may fill '
              '(best-effort ones are dropped first)', low=0.0, high=1.0, open_high=True),
        Param('subscription_depth', 100, 'history depth of each subscription', low=1,
              high=100_000),
        Param('discovery_period', 0.5, 'how often topics outside the contract are looked '
              'for (s)', low=0.01, high=60.0),
        Param('drain_quiet', 0.3, 'on a stop signal, keep taking messages until none came '
              'for this long (s)', low=0.0, high=10.0),
        Param('drain_lag', 0.02, 'a message received this long after it was sent (s) '
              'means this node lagged, and a reliable publisher may still resend',
              low=0.001, high=10.0),
        Param('drain_resend', 3.5, 'after a lag, keep taking messages this long after the '
              'stop signal (s): a Fast DDS writer announces what it sent every 3 s and '
              'resends what a lagging reader lost', low=0.0, high=60.0),
        Param('drain_timeout', 4.0, 'on a stop signal, stop taking messages after this '
              'long at most (s; bringup allows a node 5 s to exit)', low=0.0, high=60.0),
    ))


def default_output(now: datetime.datetime | None = None) -> pathlib.Path:
    """``./hexapod_<date-time>``, named like ``ros2 bag record``'s default."""
    stamp = (now or datetime.datetime.now()).strftime('%Y_%m_%d-%H_%M_%S')
    return pathlib.Path(f'hexapod_{stamp}')


def message_class(type_name: str) -> Any:
    """The Python class of ``package/msg/Name``."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def offered_qos(endpoint_qos: Any) -> Qos:
    """A publisher's rclpy QoSProfile in rosbag2's words."""
    def name(policy: Any) -> str:
        return str(policy.name).lower()

    return Qos(reliability=name(endpoint_qos.reliability),
               durability=name(endpoint_qos.durability), history=name(endpoint_qos.history),
               depth=int(endpoint_qos.depth), liveliness=name(endpoint_qos.liveliness),
               deadline_ns=int(endpoint_qos.deadline.nanoseconds),
               lifespan_ns=int(endpoint_qos.lifespan.nanoseconds),
               liveliness_lease_ns=int(endpoint_qos.liveliness_lease_duration.nanoseconds),
               avoid_ros_namespace_conventions=bool(
                   endpoint_qos.avoid_ros_namespace_conventions))


#: Period of the recorder's steady-clock tick (s), and the gap between two ticks that means
#: the process itself was held up (SIGSTOP, a starved machine; or ``drain_lag`` where that
#: is longer): then it counts as lagged.
HELD_UP_TICK_S = 0.05
HELD_UP_S = 0.25


class RecorderNode(Node):
    """The recorder; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        p = PARAMETERS.declare(self)
        self._depth = p['subscription_depth']
        self._drain_quiet, self._drain_timeout = p['drain_quiet'], p['drain_timeout']
        self._drain_resend = p['drain_resend']
        self._drain_lag_ns = int(p['drain_lag'] * 1e9)
        self._late_at: float | None = None  # monotonic time of the last late message
        self._drain: tuple[float, float, int] | None = None  # started, last arrival, count
        self._drained_from = 0  # messages received when the stop signal came
        output = pathlib.Path(p['output']) if p['output'] else default_output()
        try:
            self.bag = BagWriter(
                output, SplitPolicy(p['max_bag_size'],
                                    int(p['max_bag_duration'] * 1e9)),
                compression=p['compression'], chunk_size=p['chunk_size'])
        except (OSError, ValueError) as exc:
            raise StartupError(f'cannot record to {output}: {exc}') from exc
        self.writer = QueuedWriter(self.bag.write, p['queue_depth'], p['reliable_reserve'],
                                   on_close=self.bag.close)
        #: requested name -> fully qualified topic name
        self._wanted = {t: self.resolve_topic_name(t) for t in p['topics']}
        self._infos: dict[str, TopicInfo] = {}
        self._reliable: dict[str, bool] = {}
        self._subscribed: set[str] = set()
        self._warned_drops = 0
        self._closed = False
        self._diagnostics = DiagnosticsPublisher(self)
        for requested, topic in self._wanted.items():
            known = KNOWN_TOPICS.get(requested)
            if known is not None:
                self._subscribe(topic, known)
        self.create_timer(p['discovery_period'], self._discover)
        self.create_timer(1.0, self._publish_diagnostics)
        # A recorder that was itself held up (stopped, starved) lagged too, though no
        # message may have reached it late yet: its steady-clock tick says so.
        self._tick_at = time.monotonic()
        self.create_timer(HELD_UP_TICK_S, self._tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording {sorted(self._wanted.values())} to {output}')

    # --- subscriptions -----------------------------------------------------------------
    def _subscribe(self, topic: str, known: KnownTopic) -> None:
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self._depth,
            reliability=ReliabilityPolicy.RELIABLE if known.reliable
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if known.transient_local
            else DurabilityPolicy.VOLATILE)
        self.create_subscription(message_class(known.type), topic,
                                 functools.partial(self._on_message, topic, known),
                                 qos, raw=True)
        self._subscribed.add(topic)

    def _discover(self) -> None:
        """Subscribe to wanted topics outside the contract once a publisher shows one."""
        missing = set(self._wanted.values()) - self._subscribed
        if not missing:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic not in missing or len(types) != 1:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            profiles = [pub.qos_profile for pub in publishers]
            self._subscribe(topic, KnownTopic(
                types[0],
                reliable=all(q.reliability == ReliabilityPolicy.RELIABLE for q in profiles),
                transient_local=all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for q in profiles)))
            self.get_logger().info(f'subscribed to {topic} ({types[0]})')

    def _topic_info(self, topic: str, known: KnownTopic) -> TopicInfo:
        """Type, definition and offered QoS of a topic, built at its first message."""
        info = self._infos.get(topic)
        if info is None:
            offered = [offered_qos(pub.qos_profile)
                       for pub in self.get_publishers_info_by_topic(topic)]
            info = TopicInfo(topic, known.type, message_definition(known.type, read_msg_file),
                             qos_yaml(offered or [contract_qos(known)]))
            self._infos[topic] = info
            # At once, not at the next second: run_sim starts its profile on this news.
            self._publish_diagnostics()
        return info

    def _on_message(self, topic: str, known: KnownTopic, data: bytes,
                    info: dict[str, int]) -> None:
        now = self.get_clock().now().nanoseconds
        # The publisher's send time orders messages of different publishers even when
        # this node lags: plot pairs each odometry sample with the command sent after it.
        sent = info.get('source_timestamp') or None
        if sent is not None and time.time_ns() - sent > self._drain_lag_ns:
            self._late_at = time.monotonic()
        self.writer.offer(self._topic_info(topic, known), bytes(data), now, known.reliable,
                          publish_ns=sent)

    def _tick(self) -> None:
        now = time.monotonic()
        if now - self._tick_at > max(HELD_UP_S, self._drain_lag_ns / 1e9):
            self._late_at = now
        self._tick_at = now

    # --- status and shutdown -----------------------------------------------------------
    def still_receiving(self, now: float | None = None) -> bool:
        """After a stop signal: whether to keep spinning for messages still in flight.

        True until none arrived for ``drain_quiet`` s, at most ``drain_timeout`` s since the
        first call. When this node lagged (a message within ``drain_resend`` s of the
        signal, or after it, came ``drain_lag`` s after it was sent), a reliable writer may
        have lost messages on the way (a stopped or starved reader's buffers overflow) and
        resends them only after its next heartbeat: then at least ``drain_resend`` s.
        ``now`` is a monotonic time (tests pass their own).
        """
        now = time.monotonic() if now is None else now
        received = self.writer.totals().received
        if self._drain is None:
            self._drain = (now, now, received)
            self._drained_from = received
        started, last, count = self._drain
        if received != count:
            self._drain = (started, now, received)
            last = now
        lagged = self._late_at is not None and self._late_at > started - self._drain_resend
        wait = self._drain_resend if lagged else 0.0
        if (now - last < self._drain_quiet or now - started < wait) \
                and now - started < self._drain_timeout:
            return True
        self.get_logger().info(
            f'after the stop signal: {received - self._drained_from} more messages taken in '
            f'{now - started:.2f} s' + (' (it had lagged: waited for resends)' if lagged else ''))
        return False

    def diagnostic_status(self) -> Any:
        """Messages written and dropped, bytes, queue fill; WARN on drops, ERROR on failure."""
        totals = self.writer.totals()
        if self.writer.error is not None:
            level, message = Level.ERROR, f'writing failed: {self.writer.error}'
        elif totals.dropped:
            level, message = Level.WARN, f'{totals.dropped} messages dropped (queue full)'
        else:
            level, message = Level.OK, f'recording to {self.bag.directory}'
        if totals.dropped > self._warned_drops:
            self.get_logger().warning(
                f'{totals.dropped - self._warned_drops} messages dropped in the last second '
                f'(writer queue full: the disk is slower than the topics)')
            self._warned_drops = totals.dropped
        values = {
            'output': str(self.bag.directory), 'files': len(self.bag.files),
            'topics_subscribed': len(self._subscribed),
            'topics_recorded': ','.join(sorted(self._infos)),
            'messages_received': totals.received,
            'messages_written': totals.written, 'messages_dropped': totals.dropped,
            'bytes_written': self.writer.bytes_written, 'queue_depth': self.writer.queued,
            'queue_depth_max': self.writer.max_queued, 'queue_capacity': self.writer.depth,
        }
        return self._diagnostics.status('recording', level, message, values,
                                        hardware_id(KIND_SOFTWARE, self.get_name()))

    def _publish_diagnostics(self) -> None:
        self._diagnostics.publish([self.diagnostic_status()])

    def close(self) -> None:
        """Write what is queued and close the bag (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        totals = self.writer.totals()
        size = sum(p.stat().st_size for p in self.bag.directory.glob('*.mcap'))
        self.get_logger().info(
            f'bag closed: {self.bag.directory}, {totals.written} messages written, '
            f'{totals.dropped} dropped, {size} bytes')

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run hexapod_bringup record [--ros-args ...]``; ``--help`` exits without ROS."""
    return run_node(PARAMETERS, RecorderNode, args, drain=RecorderNode.still_receiving)


if __name__ == '__main__':
    sys.exit(main())
