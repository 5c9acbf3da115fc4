"""A graph with a recorder: it stops after the controllers, so their parting commands are
in the bag; ``bringup --record`` / ``HEXAPOD_RECORD`` name the bag after the graph."""

from __future__ import annotations

import datetime
import pathlib
import time

import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from hexapod_bringup.bringup import RECORD_ENV, recorded
from hexapod_bringup.graph import RECORDER_NAME, GraphRunner, load_graph, with_recorder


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
    runner.start()
    policy_log = tmp_path / 'logs' / 'policy_node.log'
    try:
        assert wait_for(lambda: policy_log.exists() and '-> active' in policy_log.read_text(),
                        180.0), policy_log.read_text()[-2000:] if policy_log.exists() else ''
        time.sleep(1.0)  # some steps under the policy
        assert runner.poll() is None
    finally:
        codes = runner.stop()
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
    # One sim/odom per 20 ms step of the profile. Both sides may miss a few on a loaded
    # machine: the scenario's best-effort subscriber (5 % seen in CI), and the recorder the
    # last ones still in flight when the graph stops at the profile's end (up to 0.74 s of
    # the 6 s seen under load: a known limitation, noted in the README).
    steps = round(profile_duration(profile) / 0.02)
    assert min(live['samples'], again['samples']) >= 0.8 * steps, (live, again)
    for key in RECORDING_CHECK_KEYS:
        if key in ('samples', 'fell'):
            continue
        # 0.01: the live best-effort subscriber loses a few of the ~300 samples (the bag
        # has them all), and each RMSE averages over a gait cycle of samples.
        assert again[key] == pytest.approx(live[key], abs=0.01, rel=0.05), (key, live, again)
    assert again['fell'] == live['fell']
    figures = plot_recording(bag, tmp_path / 'plots', start_s=rec.start_s)
    assert all(p.is_file() and p.stat().st_size > 10_000 for p in figures)
