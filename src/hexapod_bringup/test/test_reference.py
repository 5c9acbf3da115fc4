"""The no-ROS reference run and the parameters it takes from a graph."""

import numpy as np
import pytest
import yaml

from hexapod_bringup.graph import GraphError, NodeSpec, load_graph, node_parameters, parse_graph
from hexapod_bringup.reference import run_reference
from hexapod_bringup.scenario import Segment, compute_report, segment_speeds
from hexapod_policy.testing import slice_copy_model


def test_node_parameters_read_params_files_then_overrides(tmp_path) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'kp': 10.0, 'sensors': {'seed': 3, 'gyro_noise': 0.1}}},
        'sim_bridge': {'ros__parameters': {'kp': 20.0}},
        'other_node': {'ros__parameters': {'kd': 9.0}},
    }))
    node = NodeSpec('sim_bridge', 'hexapod_sim_bridge', 'sim_bridge', params=(str(params),),
                    overrides={'sensors.seed': 4})
    values = node_parameters(node, {'scene': 'rough'})
    assert values == {'kp': 20.0, 'sensors.seed': 4, 'sensors.gyro_noise': 0.1,
                      'scene': 'rough'}


def test_the_shipped_sim_policy_graph_turns_the_bridge_envelope_off() -> None:
    sim = next(n for n in load_graph('sim_policy').nodes if n.name == 'sim_bridge')
    values = node_parameters(sim)
    assert values['torque_speed_envelope'] is False
    assert values['sensors.joint_velocity_resolution'] > 0.0  # from sim_bridge.yaml


def _graph(tmp_path, model: str):
    return parse_graph({'name': 'ref', 'nodes': [
        {'name': 'sim_bridge', 'package': 'hexapod_sim_bridge', 'executable': 'sim_bridge',
         'params': ['hexapod_sim_bridge/sim_bridge.yaml']},
        {'name': 'policy_node', 'package': 'hexapod_policy', 'executable': 'policy_node',
         'params': ['hexapod_policy/policy.yaml'], 'overrides': {'model_path': model}}]})


def test_a_zero_torque_policy_lets_the_reference_robot_sink(tmp_path) -> None:
    # A model that answers 0 N m: the robot is not held, so it must settle low, and the
    # recording must follow the profile's clock from 0 s.
    model = tmp_path / 'zero.onnx'
    model.write_bytes(slice_copy_model([]).SerializeToString())
    profile = (Segment('forward', 1.0, vx=0.1),)
    rec = run_reference(_graph(tmp_path, str(model)), profile, settle_s=0.5)
    assert rec.t[0] == pytest.approx(0.02) and rec.t[-1] == pytest.approx(1.0)
    assert rec.cmd[0] == (0.1, 0.0, 0.0)
    assert compute_report(rec)['min_torso_height_m'] < 0.10  # home height is 0.135 m
    assert segment_speeds(rec, profile)[0]['measured'][0] < 0.05


def test_the_reference_needs_a_bridge_and_a_policy_node() -> None:
    with pytest.raises(GraphError, match='no policy_node'):
        run_reference(load_graph('sim_baseline'), (Segment('s', 0.1),))


def test_the_shipped_policy_walks_forward_in_the_reference() -> None:
    rec = run_reference(load_graph('sim_policy'), (Segment('forward', 4.0, vx=0.1),))
    vx = np.asarray(rec.vel)[:, 0]
    assert vx[100:].mean() > 0.03
