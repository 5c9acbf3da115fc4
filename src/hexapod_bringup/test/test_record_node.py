"""The ``record`` node over real rclpy/DDS: round trip, counts, other readers, SIGKILL.

Each rig runs in a namespace of its own on sim time: a test publisher steps ``/clock``
and the recorder stamps each message with the sim time at receipt. No wall-clock time is
asserted; waits are on conditions with generous limits.
"""

from __future__ import annotations

import itertools
import os
import pathlib
import signal
import subprocess
import threading
import time
from typing import Any, Callable

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, Vector3
from ament_index_python.packages import get_package_prefix
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rcl_interfaces.msg import Log
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from hexapod_bringup.record import RecorderNode, message_class
from hexapod_description.diagnostics import values_of
from hexapod_bringup.recording import KNOWN_TOPICS

_counter = itertools.count()
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


def wait_for(condition: Callable[[], bool], timeout: float = 60.0, what: str = '') -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.002)


class Rig:
    """A recorder spun in a thread, and a publisher node in the test's thread."""

    def __init__(self, out: pathlib.Path, topics: list[str], **params: Any) -> None:
        self.ns = f'/rec{os.getpid()}_{next(_counter)}'
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        overrides = [Parameter('use_sim_time', value=True), Parameter('output', value=str(out)),
                     Parameter('topics', value=topics)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.recorder = RecorderNode(context=self.ctx, namespace=self.ns,
                                     parameter_overrides=overrides)
        self.pub_node = Node('publisher', context=self.ctx, namespace=self.ns)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.recorder)
        self._rosout: list[bytes] = []
        self.recorder.writer.offer = self._tap(self.recorder.writer.offer)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def publisher(self, msg_type: Any, topic: str, qos: Any) -> Any:
        pub = self.pub_node.create_publisher(msg_type, topic, qos)
        wait_for(lambda: pub.get_subscription_count() > 0, what=f'the recorder on {topic}')
        return pub

    def name(self, topic: str) -> str:
        """The fully qualified name the recorder gives a topic of the list."""
        return topic if topic.startswith('/') else f'{self.ns}/{topic}'

    def received(self) -> int:
        return self.recorder.writer.totals().received

    def handled(self) -> int:
        """Messages the writer thread is done with (written or dropped)."""
        totals = self.recorder.writer.totals()
        return totals.written + totals.dropped

    def rosout_lines(self) -> list[Any]:
        """The /rosout messages the recorder has taken so far, decoded."""
        return [deserialize_message(data, Log) for data in list(self._rosout)]

    def _tap(self, offer: Callable[..., Any]) -> Callable[..., Any]:
        """Wrap the writer's ``offer`` to keep a copy of each /rosout message."""
        def tapped(info: Any, data: bytes, *args: Any, **kwargs: Any) -> Any:
            if info.name == '/rosout':
                self._rosout.append(data)
            return offer(info, data, *args, **kwargs)
        return tapped

    def pause(self) -> None:
        """Stop spinning the recorder (a lagging recorder); :meth:`spin_until` resumes."""
        self._stop = True
        self._thread.join(30.0)

    def spin_until(self, condition: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + 60.0
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.pause()
        self.recorder.destroy_node()
        self.pub_node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _samples() -> dict[str, tuple[Any, Any]]:
    """One distinctive message per contract topic (but /rosout) and its publisher QoS."""
    joints = JointState(name=['lf_base', 'lf_shoulder'], position=[0.1, -0.2],
                        velocity=[1.5, 2.5], effort=[0.25, -3.75])
    joints.header.stamp = Time(sec=12, nanosec=345)
    joints.header.frame_id = 'base_link'
    imu = Imu()
    imu.orientation.w, imu.angular_velocity.x = 0.5, 0.125
    imu.orientation_covariance = [float(k) for k in range(9)]
    odom = Odometry(child_frame_id='base_link')
    odom.pose.pose.position.z = 0.135
    odom.twist.twist.angular.y = -0.75
    odom.pose.covariance = [0.5] * 36
    twist = Twist()
    twist.linear.x, twist.angular.z = 0.1, -0.3
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=b'\x02', name='policy_node: policy', message='safe', hardware_id='hexapod:x',
        values=[KeyValue(key='state', value='safe')])])
    return {
        'cmd_vel': (twist, RELIABLE),
        'joint_states': (joints, qos_profile_sensor_data),
        'imu/data': (imu, qos_profile_sensor_data),
        'joint_effort_cmd': (JointState(name=['a'], effort=[1.0]), RELIABLE),
        'joint_position_cmd': (JointState(name=['b'], position=[2.0], velocity=[0.5]),
                               RELIABLE),
        '/diagnostics': (diag, RELIABLE),
        'sim/odom': (odom, RELIABLE),
        'sim/push': (Vector3(x=0.5, y=-1.0), RELIABLE),
        '/clock': (Clock(clock=Time(sec=3, nanosec=7)), RELIABLE),
    }


def _mcap_file(bag: pathlib.Path) -> pathlib.Path:
    files = sorted(bag.glob('*.mcap'))
    assert len(files) == 1, files
    return files[0]


def test_round_trip_of_every_recorded_type(tmp_path: pathlib.Path):
    """Each contract type comes back equal through rclpy, rosbags and mcap_ros2."""
    samples = _samples()
    bag = tmp_path / 'bag'
    sent_after = time.time_ns()
    rig = Rig(bag, list(KNOWN_TOPICS))
    try:
        for topic, (msg, qos) in samples.items():
            rig.publisher(type(msg), topic, qos).publish(msg)
        rig.pub_node.get_logger().info('a line for /rosout')
        # The recorder's own start-up line is on /rosout too: wait for the publisher's.
        wait_for(lambda: all(rig.recorder.writer.counts.get(rig.name(t)) for t in samples)
                 and any(line.name.endswith('publisher') for line in rig.rosout_lines()),
                 what="one message on every topic and the publisher's /rosout line")
    finally:
        rig.close()
    sent_before = time.time_ns()
    expected = {rig.name(t): m for t, (m, _q) in samples.items()}
    # Every message per topic: /diagnostics also carries the recorder's own status, which
    # a loaded machine may record before the test's message.
    seen: dict[str, list[Any]] = {}
    with AnyReader([bag]) as reader:
        for conn, _stamp, raw in reader.messages():
            back = deserialize_message(raw, message_class(conn.msgtype))
            if conn.topic in expected:
                seen.setdefault(conn.topic, []).append(back)
                decoded = reader.deserialize(raw, conn.msgtype)  # rosbags' own CDR decoder
                assert decoded.__msgtype__ == conn.msgtype
            if conn.topic == '/rosout' and back.name.endswith('publisher'):
                assert back.msg == 'a line for /rosout'
                seen['/rosout'] = [back]
    assert '/rosout' in seen
    for topic, msg in expected.items():
        assert msg in seen.get(topic, []), (topic, seen.get(topic))
    with open(_mcap_file(bag), 'rb') as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages())
    assert set(expected) <= {channel.topic for _s, channel, _m, _d in decoded}
    # Log time is the sim clock at receipt; publish time the publisher's system clock.
    for _s, channel, message, _d in decoded:
        assert sent_after <= message.publish_time <= sent_before, channel.topic
        assert message.log_time < 10 * 10**9, channel.topic


FIFTY_HZ_TOPICS = {
    'cmd_vel': (Twist, RELIABLE),
    'joint_states': (JointState, qos_profile_sensor_data),
    'imu/data': (Imu, qos_profile_sensor_data),
    'joint_effort_cmd': (JointState, RELIABLE),
    'sim/odom': (Odometry, RELIABLE),
    '/clock': (Clock, RELIABLE),
}
STEPS = 3000  # 60 s of sim time at 50 Hz


def test_sixty_seconds_at_fifty_hz_recorded_plus_dropped_equals_published(tmp_path):
    """3000 sim steps of six topics, as fast as the recorder writes them (10 steps in flight).

    Paced on the writer, not on receipt: paced on receipt, the executor took messages
    faster than the bag writer (a thread of the same process) wrote them while another
    process kept one core busy, and the 5000-message queue filled (session 16, 72 of 3000
    reliable messages dropped), which is the queue doing its job, not a lost message.
    """
    bag = tmp_path / 'bag'
    rig = Rig(bag, list(FIFTY_HZ_TOPICS))
    published = {t: 0 for t in FIFTY_HZ_TOPICS}
    try:
        pubs = {t: rig.publisher(m, t, q) for t, (m, q) in FIFTY_HZ_TOPICS.items()}
        joints = JointState(name=[f'j{k}' for k in range(18)], position=[0.1] * 18,
                            velocity=[0.2] * 18, effort=[0.3] * 18)
        msgs = {'cmd_vel': Twist(), 'joint_states': joints, 'imu/data': Imu(),
                'joint_effort_cmd': JointState(name=joints.name, effort=joints.effort),
                'sim/odom': Odometry()}
        for step in range(STEPS):
            stamp = Time(sec=step // 50, nanosec=(step % 50) * 20_000_000)
            pubs['/clock'].publish(Clock(clock=stamp))
            for topic, msg in msgs.items():
                pubs[topic].publish(msg)
            published_total = (step + 1) * len(FIFTY_HZ_TOPICS)
            for topic in published:
                published[topic] += 1
            wait_for(lambda: rig.handled() >= published_total - 10 * len(FIFTY_HZ_TOPICS),
                     what=f'the recorder at step {step}')
        # Every message, not "nearly all, then a pause": the counts below are exact, and a
        # recorder that falls behind on a loaded host takes its time with the last ones.
        wait_for(lambda: rig.received() == sum(published.values()), timeout=30.0,
                 what='the last messages')
    finally:
        rig.close()
    counts = {t: rig.recorder.writer.counts[rig.name(t)]
              for t in FIFTY_HZ_TOPICS}
    recorded: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            recorded[conn.topic] = conn.msgcount
        last_stamp = max(stamp for _c, stamp, _r in reader.messages())
    for topic, (_type, qos) in FIFTY_HZ_TOPICS.items():
        name = rig.name(topic)
        assert recorded[name] == counts[topic].written
        assert recorded[name] + counts[topic].dropped == published[topic], topic
        if qos.reliability == ReliabilityPolicy.RELIABLE:
            assert counts[topic].dropped == 0, topic
    # Log time is the sim clock at receipt: the last step is 59.98 s.
    assert 59.0e9 <= last_stamp <= 60.0e9


def _record_executable(ns: str, bag: pathlib.Path, *params: str) -> subprocess.Popen:
    """``record`` as ``ros2 run`` starts it, recording ``cmd_vel`` in namespace ``ns``."""
    exe = pathlib.Path(get_package_prefix('hexapod_bringup')) / 'lib' / 'hexapod_bringup' \
        / 'record'
    args = [str(exe), '--ros-args', '-r', f'__ns:={ns}', '-p', f'output:={bag}',
            '-p', "topics:=['cmd_vel']"]
    for param in params:
        args += ['-p', param]
    log = open(bag.parent / f'{bag.name}.record.log', 'wb')  # kept for a failing run
    try:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    finally:
        log.close()  # the child has its own descriptor


def _twist_values(bag: pathlib.Path) -> list[float]:
    with AnyReader([bag]) as reader:
        return [deserialize_message(raw, Twist).linear.x for _c, _s, raw in reader.messages()]


def test_a_stopping_recorder_first_takes_what_is_in_flight(tmp_path: pathlib.Path):
    """Messages sent while the recorder lagged (here: it was stopped) reach the bag even
    though the stop signal is already there when it wakes."""
    bag = tmp_path / 'drained'
    ns = f'/drain{os.getpid()}'
    proc = _record_executable(ns, bag)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('lagged', context=ctx, namespace=ns)
    sent = 100
    try:
        pub = node.create_publisher(
            Twist, 'cmd_vel', QoSProfile(depth=sent, reliability=ReliabilityPolicy.RELIABLE))
        # Both ends matched: the recorder says it recorded a first message. (A publisher
        # that counts the subscription may still be unknown to the reader, which then
        # drops what it sends until discovery ends: one run in seven here.)
        recorded: list[str] = []
        node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: recorded.extend(
            values_of(s).get('topics_recorded', '') for s in m.status
            if s.name.startswith(ns.strip('/') + '/')), 50)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + 120.0
        while not any(f'{ns}/cmd_vel' in r.split(',') for r in recorded):
            assert time.monotonic() < deadline, 'the recorder never recorded cmd_vel'
            pub.publish(Twist(linear=Vector3(x=-1.0)))
            executor.spin_once(timeout_sec=0.1)
        proc.send_signal(signal.SIGSTOP)
        for k in range(sent):
            pub.publish(Twist(linear=Vector3(x=float(k))))
        time.sleep(0.5)  # the recorder lags half a second
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGCONT)
        assert proc.wait(60.0) == 0  # the DDS writer resends from its own threads
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    values = _twist_values(bag)
    assert 0.0 in values, values
    assert values[values.index(0.0):] == [float(k) for k in range(sent)], values


def test_a_stopping_recorder_waits_for_resends_only_after_it_lagged(tmp_path: pathlib.Path):
    """A recorder that kept up stops after ``drain_quiet``; one whose last messages came
    late waits ``drain_resend`` for what a reliable writer resends at its next heartbeat."""
    results = {}
    # (how long the message waits, the lag that counts): 0.4 s against 0.2 s is late; a
    # message taken at once against 5 s is not, however slowly a loaded host delivers it.
    for lag_s, drain_lag in ((0.0, 5.0), (0.4, 0.2)):
        rig = Rig(tmp_path / f'lag{lag_s}', ['cmd_vel'], drain_lag=drain_lag, drain_quiet=0.3,
                  drain_resend=3.5, drain_timeout=4.0)
        try:
            pub = rig.publisher(Twist, 'cmd_vel', RELIABLE)
            rig.pause()
            pub.publish(Twist())
            time.sleep(lag_s)
            rig.spin_until(lambda: rig.received() == 1, 'the message')
            t = time.monotonic()
            results[lag_s] = [rig.recorder.still_receiving(t + dt)
                              for dt in (0.0, 0.2, 0.5, 3.0, 3.6)]
        finally:
            rig.close()
    assert results[0.0] == [True, True, False, False, False]
    assert results[0.4] == [True, True, True, True, False]


def test_a_recorder_that_was_itself_held_up_waits_for_resends(tmp_path: pathlib.Path):
    """A recorder whose process stood still (here: nobody spun it for 0.6 s) lagged too,
    though no message reached it late: it waits ``drain_resend`` on the stop signal; one
    that kept spinning does not."""
    results = {}
    for held_s in (0.0, 0.6):
        rig = Rig(tmp_path / f'held{held_s}', ['cmd_vel'], drain_lag=5.0 if held_s == 0.0
                  else 0.02, drain_quiet=0.3, drain_resend=3.5, drain_timeout=4.0)
        try:
            rig.pause()
            time.sleep(held_s)
            ticks = rig.recorder._tick_at
            rig.spin_until(lambda: rig.recorder._tick_at > ticks + 0.1, 'two ticks')
            t = time.monotonic()
            results[held_s] = [rig.recorder.still_receiving(t + dt) for dt in (0.0, 0.5, 3.6)]
        finally:
            rig.close()
    assert results[0.0] == [True, False, False]
    assert results[0.6] == [True, True, False]


def test_sigkill_leaves_a_readable_file(tmp_path: pathlib.Path):
    """The record executable, killed mid-run, leaves every completed chunk readable."""
    bag = tmp_path / 'killed'
    ns = f'/kill{os.getpid()}'
    proc = _record_executable(ns, bag, 'chunk_size:=2048')
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('killer', context=ctx, namespace=ns)
    try:
        pub = node.create_publisher(Twist, 'cmd_vel', RELIABLE)
        wait_for(lambda: pub.get_subscription_count() > 0, timeout=120.0, what='the recorder')
        msg = Twist()
        k = 0

        def enough() -> bool:
            files = list(bag.glob('*.mcap'))
            return bool(files) and files[0].stat().st_size > 20_000

        while not enough():
            msg.linear.x = float(k)
            pub.publish(msg)
            k += 1
            time.sleep(0.001)
            assert k < 200_000, 'no chunk reached the disk'
        proc.send_signal(signal.SIGKILL)
        proc.wait(30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    path = _mcap_file(bag)
    assert not (bag / 'metadata.yaml').exists()
    values = []
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Message):
                    values.append(deserialize_message(record.data, Twist).linear.x)
        except Exception:  # the cut-off chunk at the end; everything before it was read
            pass
    assert len(values) > 50
    # Consecutive from the first the recorder got (discovery may cost the first few).
    assert values == [values[0] + k for k in range(len(values))]
