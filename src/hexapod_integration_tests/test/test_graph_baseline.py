"""Whole graph over real rclpy and DDS: sim_bridge (lockstep) + rtmg_node walk through ROS."""

import math

import pytest

from hexapod_bringup.graph import load_graph
from hexapod_bringup.run_sim import run_graph_profile
from hexapod_bringup.scenario import Segment, compute_report


@pytest.mark.slow
def test_baseline_graph_walks_0p8_m_in_10_s_at_0p1_m_s_in_lockstep(tmp_path) -> None:
    rec, reason = run_graph_profile(
        load_graph('sim_baseline'), (Segment('forward', 10.0, vx=0.1),),
        node_overrides={'sim_bridge': {'mode': 'lockstep'}}, overrides={'use_sim_time': True},
        log_dir=tmp_path, wall_limit_s=120.0)
    assert reason is None, reason
    report = compute_report(rec)
    assert report['sim_time_s'] >= 9.9
    assert report['fell'] is False
    assert report['displacement_m'][0] >= 0.8, report
    assert abs(report['displacement_m'][1]) < 0.15, report
    assert math.isfinite(report['torso_osc'])
