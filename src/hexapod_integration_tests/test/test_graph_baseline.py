"""Whole graph over real rclpy and DDS: sim_bridge (lockstep) + rtmg_node walk through ROS."""

import math

import pytest

from graph_rig import speeds_as_sent
from hexapod_bringup.graph import load_graph
from hexapod_bringup.run_sim import run_graph_profile
from hexapod_bringup.scenario import Segment, compute_report


@pytest.mark.slow
def test_baseline_graph_walks_0p1_m_s_through_ros_in_lockstep(tmp_path) -> None:
    """The position baseline walks a 10 s forward command at its speed (0.100 m/s, within
    the policy issue's 10 %) through DDS and the sim clock. The operator is a process the
    lockstep bridge does not wait for: held up on a loaded machine it sends late in sim
    time, and rtmg_node zeroed the command after its 0.5 s timeout (session 17, 1 of 10
    suite runs with one busy core: 0.62 m in 10 s). So rtmg_node holds a late command and
    the speed is taken over the samples the operator had sent it for, as
    ``test_the_shipped_policy_walks_through_ros_as_in_the_no_ros_reference`` does."""
    profile = (Segment('forward', 10.0, vx=0.1),)
    rec, reason = run_graph_profile(
        load_graph('sim_baseline'), profile,
        node_overrides={'sim_bridge': {'mode': 'lockstep'}, 'rtmg_node': {'cmd_timeout': 60.0}},
        overrides={'use_sim_time': True}, log_dir=tmp_path, wall_limit_s=120.0)
    assert reason is None, reason
    report = compute_report(rec)
    assert report['sim_time_s'] >= 9.9
    assert report['fell'] is False
    (vx, vy, wz), = speeds_as_sent(rec, profile)
    assert abs(vx - 0.1) <= 0.01 and abs(vy) <= 0.01 and abs(wz) <= 0.03, (vx, vy, wz, report)
    assert math.isfinite(report['torso_osc'])
