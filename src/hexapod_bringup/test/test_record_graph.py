"""A graph with a recorder: it stops after the controllers, so their parting commands are
in the bag; ``bringup --record`` / ``HEXAPOD_RECORD`` name the bag after the graph."""

from __future__ import annotations

import datetime
import pathlib
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from hexapod_bringup.bringup import RECORD_ENV, recorded
from hexapod_bringup.graph import RECORDER_NAME, GraphRunner, load_graph, with_recorder
from hexapod_description.diagnostics import DIAGNOSTICS_TOPIC, values_of


def wait_for(predicate, limit_s: float) -> bool:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


def test_record_option_and_variable_name_the_bag_after_the_graph(tmp_path):
    graph = load_graph('sim_baseline')
    now = datetime.datetime(2026, 12, 24, 18, 30, 5)
    assert recorded(graph, None, {}) is graph
    by_option = recorded(graph, str(tmp_path), {RECORD_ENV: '/elsewhere'}, now=now)
    by_env = recorded(graph, None, {RECORD_ENV: str(tmp_path)}, now=now)
    for g in (by_option, by_env):
        first = g.nodes[0]
        assert (first.name, first.executable, first.stop_last, first.required) == \
            (RECORDER_NAME, 'record', True, False)
        expected = tmp_path.resolve() / 'sim_baseline_2026_12_24-18_30_05'
        assert first.overrides['output'] == str(expected)
        assert [n.name for n in g.nodes[1:]] == [n.name for n in graph.nodes]


def test_the_policys_parting_zero_command_is_recorded(tmp_path: pathlib.Path):
    bag = tmp_path / 'bag'
    graph = with_recorder(load_graph('sim_policy'), bag,
                          topics=['joint_effort_cmd', 'joint_states', '/rosout'])
    runner = GraphRunner(graph, log_dir=tmp_path / 'logs')
    rclpy.init()
    probe = Node('record_probe')
    commands: list[list[float]] = []
    probe.create_subscription(
        JointState, 'joint_effort_cmd', lambda m: commands.append(list(m.effort)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    # The recorder may find the policy seconds after this probe did (DDS discovery on a
    # loaded machine): the steps are counted from when its status says it has recorded
    # the commands.
    recording_since: list[int] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if not recording_since and status.name.endswith(f'{RECORDER_NAME}: recording') \
                    and '/joint_effort_cmd' in values_of(status).get('topics_recorded', ''):
                recording_since.append(len(commands))
    probe.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diagnostics, 50)

    def steps_recorded() -> int:
        start = recording_since[0] if recording_since else len(commands)
        return sum(any(v != 0.0 for v in c) for c in commands[start:])
    policy_log = tmp_path / 'logs' / 'policy_node.log'
    runner.start()
    try:
        # Some steps under the policy, as seen by a subscriber of the same QoS as the
        # recorder's (wall time alone proves nothing on a loaded machine).
        deadline = time.monotonic() + 180.0
        while steps_recorded() < 25:
            rclpy.spin_once(probe, timeout_sec=0.05)
            assert runner.poll() is None
            assert time.monotonic() < deadline, \
                policy_log.read_text()[-2000:] if policy_log.exists() else 'no policy log'
    finally:
        codes = runner.stop()
        probe.destroy_node()
        rclpy.try_shutdown()
    assert codes == {RECORDER_NAME: 0, 'policy_node': 0, 'sim_bridge': 0}, codes
    efforts = []
    with AnyReader([bag]) as reader:
        for conn, _stamp, raw in reader.messages():
            if conn.topic == '/joint_effort_cmd':
                efforts.append(list(deserialize_message(raw, JointState).effort))
    assert any(any(v != 0.0 for v in e) for e in efforts), 'no command under the policy'
    assert efforts[-1] == [0.0] * 18, efforts[-1]


def test_a_recording_decodes_to_the_figures_the_run_computed_live(tmp_path: pathlib.Path):
    """make sim's report from the live samples and from the bag agree: the bag holds what
    the run measured, and plot reads it with nothing but the definitions inside."""
    from hexapod_bringup.plot import plot_recording, recording_from_bag
    from hexapod_bringup.run_sim import RECORDING_CHECK_KEYS, run_graph_profile
    from hexapod_bringup.scenario import Segment, compute_report, profile_duration

    profile = (Segment('stand', 1.0), Segment('forward', 3.0, vx=0.1),
               Segment('turn', 2.0, wz=0.3))
    bag = tmp_path / 'recording'
    # Lockstep on sim time: the figures do not depend on this machine's load.
    rec, reason = run_graph_profile(
        load_graph('sim_baseline'), profile, overrides={'use_sim_time': True},
        node_overrides={'sim_bridge': {'mode': 'lockstep'}}, log_dir=tmp_path / 'logs',
        wall_limit_s=240.0, record=bag)
    logs = tmp_path / 'logs'
    assert reason is None, (reason, {p.name: p.read_text()[-1500:] for p in logs.glob('*.log')})
    assert rec.start_s is not None
    decoded = recording_from_bag(bag, rec.start_s, profile_duration(profile))
    live, again = compute_report(rec), compute_report(decoded)
    # One sim/odom per 20 ms step of the profile. Both subscribers are reliable, and the
    # recorder takes what is in flight before it stops; a few may be missed only where a
    # subscriber's history (100 messages) overflowed on a loaded machine.
    steps = round(profile_duration(profile) / 0.02)
    assert min(live['samples'], again['samples']) >= 0.95 * steps, (live, again)
    for key in RECORDING_CHECK_KEYS:
        if key in ('samples', 'fell'):
            continue
        # What was measured agrees to 0.01 (either side may lack a few samples). An RMSE
        # also depends on which command each sample is paired with: live, the one the
        # scenario sent for that instant; from the bag, the first one sent after the
        # sample, which is an earlier command wherever the scenario lagged the lockstep
        # bridge by a few steps on a loaded machine (up to 0.02 seen at a 0.3 rad/s step).
        tolerance = 0.04 if key.endswith('_rmse') else 0.01
        assert again[key] == pytest.approx(live[key], abs=tolerance, rel=0.05), \
            (key, live, again)
    assert again['fell'] == live['fell']
    figures = plot_recording(bag, tmp_path / 'plots', start_s=rec.start_s)
    assert all(p.is_file() and p.stat().st_size > 10_000 for p in figures)
