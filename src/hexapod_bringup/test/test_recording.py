"""The recorder's pure parts: definitions, split policy, bag files, the bounded queue."""

from __future__ import annotations

import pathlib
import threading

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from hexapod_bringup.recording import (DEFINITION_SEPARATOR, KNOWN_TOPICS, BagWriter, Qos,
                                       QueuedWriter, SplitPolicy, TopicInfo, field_types,
                                       message_definition, qos_yaml, read_msg_file)


def _info(name: str = '/cmd_vel') -> TopicInfo:
    type_name = 'geometry_msgs/msg/Twist'
    return TopicInfo(name, type_name, message_definition(type_name, read_msg_file),
                     qos_yaml([Qos()]))


def _twist_cdr(x: float) -> bytes:
    from geometry_msgs.msg import Twist
    from rclpy.serialization import serialize_message
    msg = Twist()
    msg.linear.x = x
    return serialize_message(msg)


@pytest.mark.parametrize('topic', sorted(KNOWN_TOPICS))
def test_every_contract_type_has_a_complete_definition(topic):
    """Each dependency is there once, after the 80-character separator, fully named."""
    type_name = KNOWN_TOPICS[topic].type
    blocks = message_definition(type_name, read_msg_file).split(DEFINITION_SEPARATOR + '\n')
    bodies = [(type_name, blocks[0])]
    for block in blocks[1:]:
        header, body = block.split('\n', 1)
        assert header.startswith('MSG: ') and header.count('/') == 2, header
        bodies.append((header[5:], body))
    named = [name for name, _ in bodies]
    assert len(named) == len(set(named))
    for name, body in bodies:
        assert set(field_types(body, name.split('/')[0])) <= set(named), name


def test_split_policy():
    assert not SplitPolicy().due(10 ** 12, 0, 10 ** 15)
    assert SplitPolicy(max_bytes=100).due(100, 0, 0)
    assert not SplitPolicy(max_bytes=100).due(99, 0, 0)
    assert SplitPolicy(max_duration_ns=5).due(0, 10, 15)
    assert not SplitPolicy(max_duration_ns=5).due(0, None, 15)


def test_bag_splits_by_size_and_every_reader_reads_it(tmp_path: pathlib.Path):
    bag = BagWriter(tmp_path / 'run', SplitPolicy(max_bytes=4096), chunk_size=1024)
    info = _info()
    for k in range(2000):
        bag.write(info, _twist_cdr(k * 0.001), 1_000_000_000 + k * 20_000_000)
    bag.close()
    files = sorted(p.name for p in (tmp_path / 'run').glob('*.mcap'))
    assert len(files) > 2 and files[0] == 'run_0.mcap'
    meta = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())
    info_yaml = meta['rosbag2_bagfile_information']
    assert info_yaml['message_count'] == 2000
    assert sum(f['message_count'] for f in info_yaml['files']) == 2000
    assert info_yaml['duration']['nanoseconds'] == 1999 * 20_000_000
    with AnyReader([tmp_path / 'run']) as reader:
        values = [reader.deserialize(raw, c.msgtype).linear.x
                  for c, _, raw in reader.messages()]
    assert values == pytest.approx([k * 0.001 for k in range(2000)])
    count = 0
    for name in files:
        with open(tmp_path / 'run' / name, 'rb') as stream:
            reader = make_reader(stream)
            assert reader.get_header().profile == 'ros2'
            for schema, channel, _message in reader.iter_messages():
                assert (schema.encoding, channel.message_encoding) == ('ros2msg', 'cdr')
                assert 'offered_qos_profiles' in channel.metadata
                count += 1
    assert count == 2000


def test_bag_refuses_a_directory_that_holds_files(tmp_path: pathlib.Path):
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'x').write_text('')
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'old')


def test_queue_drops_best_effort_first_and_counts_everything():
    release = threading.Event()
    written: list[bytes] = []

    def slow_sink(_topic: TopicInfo, data: bytes, _log_ns: int, _publish_ns: int | None) -> int:
        release.wait()
        written.append(data)
        return len(data)

    writer = QueuedWriter(slow_sink, depth=8, reliable_reserve=0.5)
    fast, safe = _info('/joint_states'), _info('/cmd_vel')
    # The thread takes one item and blocks in the sink; then the queue fills.
    assert writer.offer(fast, b'first', 0, reliable=False)
    while writer.queued:
        pass
    accepted_fast = sum(writer.offer(fast, b'f', 0, reliable=False) for _ in range(20))
    accepted_safe = sum(writer.offer(safe, b's', 0, reliable=True) for _ in range(20))
    assert accepted_fast == 4 and accepted_safe == 4
    release.set()
    assert writer.close(timeout=30.0)
    counts = writer.counts
    assert counts['/joint_states'].received == 21 and counts['/joint_states'].dropped == 16
    assert counts['/cmd_vel'].dropped == 16
    for c in counts.values():
        assert c.written + c.dropped == c.received
    assert len(written) == 9 and writer.bytes_written == len(b'first') + 8


def test_a_failing_sink_stops_writing_and_counts_the_rest():
    def broken(_topic: TopicInfo, _data: bytes, _log_ns: int, _publish_ns: int | None) -> int:
        raise OSError(28, 'No space left on device')

    writer = QueuedWriter(broken, depth=100)
    for _ in range(10):
        writer.offer(_info(), b'x', 0, reliable=True)
    assert writer.close(timeout=30.0)
    totals = writer.totals()
    assert isinstance(writer.error, OSError)
    assert totals.received == 10 and totals.written == 0 and totals.dropped == 10
