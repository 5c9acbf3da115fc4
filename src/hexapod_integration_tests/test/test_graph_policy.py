"""Whole graph over real rclpy and DDS: sim_bridge + policy_node with generated ONNX files."""

import os
import signal
import time

import numpy as np
import pytest
import rclpy
from std_srvs.srv import Trigger

from graph_rig import running_graph, speeds_as_sent, spin_until, standing_policy
from hexapod_description.constants import SERVO_STALL_TORQUE
from hexapod_policy.testing import linear_model, nan_model, save_model, with_metadata


#: A generous lockstep timeout: on a loaded machine the bridge must wait for the policy
#: rather than advance on its own (that fallback is for a dead controller).
LOCKSTEP = {'mode': 'lockstep', 'lockstep_timeout': 2.0}


def overrides(model: str, mode: str) -> dict:
    """The bridge in ``mode``; in lockstep the policy takes over at once (no start-up stall
    can starve it there, and in standby each sim step waits out the lockstep timeout)."""
    if mode == 'lockstep':
        return {'sim_bridge': LOCKSTEP, 'policy_node': {'model_path': model,
                                                        'autostart_steady_s': 0.0}}
    return {'sim_bridge': {'mode': mode}, 'policy_node': {'model_path': model}}


@pytest.mark.slow
def test_policy_drives_the_sim_at_the_control_rate_with_clipped_torques(tmp_path) -> None:
    model = standing_policy(tmp_path / 'stand.onnx')
    with running_graph('sim_policy', overrides(model, 'lockstep'), tmp_path,
                       {'use_sim_time': True}) as (runner, probe):
        spin_until(probe, runner, lambda: len(probe.efforts) >= 200, 60.0, '200 torque commands')
        spin_until(probe, runner, lambda: probe.state() == 'active', 10.0, 'active state')
    gaps = np.diff([s for s, _ in probe.efforts[-150:]])
    # One command per 20 ms of sim time (50 Hz in the graph's own clock), never two for one
    # sample. A command lost between the policy and the probe shows as a 40 ms gap (a
    # whole multiple of the period, never a shorter one); with the probe's shallow history
    # of before, 12 % were once lost in the full suite, where the probe shares its process
    # with the other tests. The history now holds them all.
    assert gaps.min() >= 0.02 - 1e-6, gaps
    assert np.allclose(gaps / 0.02, np.round(gaps / 0.02), atol=1e-4), gaps
    assert np.mean(np.isclose(gaps, 0.02, atol=1e-6)) >= 0.75, gaps
    efforts = np.array([e for _, e in probe.efforts])
    assert efforts.shape[1] == 18
    assert np.abs(efforts).max() <= SERVO_STALL_TORQUE + 1e-9


@pytest.mark.slow
def test_saturating_policy_is_clipped_to_the_torque_limit(tmp_path) -> None:
    model = standing_policy(tmp_path / 'saturate.onnx', saturate_joint=0)
    nodes = overrides(model, 'lockstep')
    # The clip alone: the torque-speed envelope would shave the limit at measured speed.
    nodes['policy_node']['torque_speed_limit'] = False
    with running_graph('sim_policy', nodes, tmp_path,
                       {'use_sim_time': True}) as (runner, probe):
        spin_until(probe, runner, lambda: probe.state() == 'active', 60.0, 'active state')
        start = len(probe.efforts)
        spin_until(probe, runner, lambda: len(probe.efforts) >= start + 50, 60.0,
                   '50 active torque commands')
        assert probe.state() == 'active', probe.policy_status[-1]
    efforts = np.array([e for _, e in probe.efforts[start:]])
    np.testing.assert_allclose(efforts[:, 0], SERVO_STALL_TORQUE)
    assert np.abs(efforts).max() <= SERVO_STALL_TORQUE + 1e-9


@pytest.mark.slow
def test_sim_bridge_death_sends_the_policy_to_safe(tmp_path) -> None:
    model = standing_policy(tmp_path / 'stand.onnx')
    nodes = overrides(model, 'realtime')
    # Wall-clock mode on a loaded CI machine: tolerate scheduling hiccups of a few periods
    # so that the node reaches active before the bridge is killed (the default of 3
    # periods is exercised by the policy package's sim-time tests).
    nodes['policy_node']['stale_periods'] = 10.0
    # Active at the first fresh inputs: a second of them without a hiccup can take long on
    # a loaded machine, and what is tested here is the bridge's death, not the start.
    nodes['policy_node']['autostart_steady_s'] = 0.0
    with running_graph('sim_policy', nodes, tmp_path) as (runner, probe):
        # A start-up stall of the real-time bridge (340 ms seen in CI) may send the policy
        # to safe before the kill; an operator enables it again.
        enable = probe.create_client(Trigger, 'policy_node/enable')
        asked = 0.0

        def active() -> bool:
            nonlocal asked
            if probe.state() == 'safe' and time.monotonic() - asked > 1.0 \
                    and enable.service_is_ready():
                enable.call_async(Trigger.Request())
                asked = time.monotonic()
            return probe.state() == 'active'

        spin_until(probe, runner, active, 60.0, 'active state')
        os.killpg(runner.pids()['sim_bridge'], signal.SIGKILL)
        # Not spin_until: its graph check would (rightly) report the dead bridge.
        deadline = time.monotonic() + 5.0
        while probe.state() != 'safe' and time.monotonic() < deadline:
            rclpy.spin_once(probe, timeout_sec=0.02)
    messages = [m for _, m in probe.policy_status]
    assert probe.state() == 'safe', messages[-3:]
    # Both of the bridge's sensor streams stop; whichever the supervisor finds stale first
    # (imu/data goes out just before joint_states, but either may be the last one taken).
    assert 'stale' in messages[-1] and (
        'joint_states' in messages[-1] or 'imu/data' in messages[-1]), messages[-1]


@pytest.mark.slow
def test_nan_policy_goes_safe_and_publishes_no_nan(tmp_path) -> None:
    model = save_model(nan_model(), tmp_path / 'nan.onnx')
    with running_graph('sim_policy', overrides(model, 'realtime'), tmp_path) as (runner, probe):
        spin_until(probe, runner, lambda: probe.state() == 'safe', 30.0, 'safe state')
        spin_until(probe, runner, lambda: len(probe.efforts) >= 5, 10.0, 'safe commands')
    assert 'non-finite' in probe.policy_status[-1][1]
    assert all(np.isfinite(e).all() for _, e in probe.efforts)


@pytest.mark.slow
def test_a_run_records_why_the_controller_went_safe(tmp_path) -> None:
    """make sim and make stairs report the controller's safety-state changes, so a robot
    that stood still or sank says why (here: a policy that answers NaN)."""
    from hexapod_bringup.graph import load_graph
    from hexapod_bringup.run_sim import run_graph_profile
    from hexapod_bringup.scenario import Segment, compute_report

    model = save_model(nan_model(), tmp_path / 'nan.onnx')
    rec, reason = run_graph_profile(load_graph('sim_policy'), (Segment('forward', 1.0, vx=0.1),),
                                    node_overrides=overrides(model, 'lockstep'),
                                    overrides={'use_sim_time': True}, log_dir=tmp_path,
                                    wall_limit_s=60.0)
    assert reason is None, reason
    events = compute_report(rec)['controller_events']
    assert events and events[-1]['state'] == 'safe', events
    assert 'policy_node' in events[-1]['node'] and 'non-finite' in events[-1]['reason'], events


def test_wrong_onnx_stops_the_graph_with_the_mismatch_named(tmp_path) -> None:
    bad = with_metadata(linear_model(np.zeros((18, 65))),
                        overrides={'hexapod.obs_layout_version': '"hexapod-obs-v0"'})
    model = save_model(bad, tmp_path / 'wrong.onnx')
    with running_graph('sim_policy', overrides(model, 'realtime'), tmp_path) as (runner, probe):
        deadline = time.monotonic() + 30.0
        reason = None
        while reason is None and time.monotonic() < deadline:
            reason = runner.poll()
            time.sleep(0.05)
    assert reason is not None and 'policy_node' in reason
    log = (tmp_path / 'policy_node.log').read_text()
    assert 'obs_layout_version' in log or 'layout' in log, log[-2000:]


@pytest.mark.slow
def test_the_shipped_policy_walks_through_ros_as_in_the_no_ros_reference(tmp_path) -> None:
    """The ROS layer (DDS, the sim clock, the joint_states trigger) adds nothing the policy
    would notice: the graph walks a profile at the speeds of the same physics and policy
    step called directly (hexapod_bringup.reference)."""
    from hexapod_bringup.graph import load_graph
    from hexapod_bringup.reference import run_reference
    from hexapod_bringup.run_sim import run_graph_profile
    from hexapod_bringup.scenario import Segment, segment_speeds

    # Lockstep on sim time: the bridge waits for each command, so a loaded machine slows the
    # run down but cannot starve the policy of samples (real-time make sim's deadlines are
    # measured by make bench, not asserted here). The operator is a third process that the
    # bridge does not wait for: held up on a loaded machine it sends each segment's command
    # late in sim time (at 10x real time a 100 ms stall is a second), so each segment is
    # measured from when the operator sent its command (the recording holds what it sent),
    # and the policy holds a late command instead of zeroing it after 0.5 s (in 1 of 10
    # suite runs with one busy core the forward segment lost a quarter of its speed so).
    profile = (Segment('forward', 6.0, vx=0.15), Segment('turn', 5.0, wz=0.3))
    graph = load_graph('sim_policy')
    nodes = {'sim_bridge': LOCKSTEP,
             'policy_node': {'autostart_steady_s': 0.0, 'cmd_timeout': 60.0}}
    rec, reason = run_graph_profile(graph, profile, node_overrides=nodes,
                                    overrides={'use_sim_time': True}, log_dir=tmp_path,
                                    wall_limit_s=240.0)
    assert reason is None, reason
    reference = run_reference(graph, profile, node_overrides=nodes)
    ros_speeds = speeds_as_sent(rec, profile)
    for segment, ros, ref in zip(profile, ros_speeds, segment_speeds(reference, profile)):
        np.testing.assert_allclose(ros, ref['measured'], atol=0.015,
                                   err_msg=f"{segment.name}; controller states {rec.events}")
    assert ros_speeds[0][0] > 0.03  # it does walk
