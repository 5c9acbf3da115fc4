"""Graph files: parsing, ros2-run resolution of executables and parameter files."""

import pathlib

import pytest

from hexapod_bringup.bringup import parse_set
from hexapod_bringup.graph import GraphError, load_graph, node_command, parse_graph

GRAPHS = ('sim_policy', 'sim_baseline', 'robot', 'robot_baseline')


@pytest.mark.parametrize('name', GRAPHS)
def test_shipped_graphs_resolve_every_executable_and_params_file(name: str) -> None:
    graph = load_graph(name)
    assert graph.nodes
    for node in graph.nodes:
        argv = node_command(node, namespace='/hexapod', extra_overrides={'use_sim_time': True})
        exe = pathlib.Path(argv[0])
        assert exe.is_file() and exe.parent.name == node.package
        assert f'__node:={node.name}' in argv and '__ns:=/hexapod' in argv
        assert 'use_sim_time:=true' in argv
        files = [argv[i + 1] for i, a in enumerate(argv) if a == '--params-file']
        assert len(files) == len(node.params)
        assert all(pathlib.Path(f).is_file() for f in files)


@pytest.mark.parametrize(('data', 'message'), [
    ({}, 'nodes'),
    ({'nodes': [{'name': 'a', 'package': 'p'}]}, 'missing keys'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e', 'colour': 1}]}, 'unknown'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e'}] * 2}, 'duplicate'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e', 'respawn': True}]},
     'cannot respawn'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e', 'realtime': 'priority=120'}]},
     'node a: realtime: priority must be 0-99'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e'}],
      'kernel_worker_priority': 100}, 'kernel_worker_priority must be an integer 0-99'),
    ({'nodes': [{'name': 'a', 'package': 'p', 'executable': 'e'}],
      'kernel_worker_priority': 'high'}, 'kernel_worker_priority must be'),
])
def test_invalid_graphs_name_the_problem(data: dict, message: str) -> None:
    with pytest.raises(GraphError, match=message):
        parse_graph(data)


def test_unknown_package_and_params_file_are_clear_errors() -> None:
    graph = parse_graph({'nodes': [{'name': 'a', 'package': 'no_such_pkg', 'executable': 'e'}]})
    with pytest.raises(GraphError, match='no_such_pkg'):
        node_command(graph.nodes[0])
    graph = parse_graph({'nodes': [{'name': 'a', 'package': 'hexapod_rtmg',
                                    'executable': 'rtmg_node',
                                    'params': ['hexapod_rtmg/missing.yaml']}]})
    with pytest.raises(GraphError, match='missing.yaml'):
        node_command(graph.nodes[0])


def test_parse_set_reads_yaml_values() -> None:
    assert parse_set(['sim_bridge.scene=rough', 'policy_node.autostart=false',
                      'sim_bridge.kp=40']) == {
        'sim_bridge': {'scene': 'rough', 'kp': 40}, 'policy_node': {'autostart': False}}
    with pytest.raises(GraphError):
        parse_set(['noequals'])


def test_run_sims_realtime_option_reaches_every_node_and_is_validated() -> None:
    from hexapod_bringup.run_sim import with_realtime

    graph = with_realtime(load_graph('sim_policy'), 'priority=80,gc=freeze')
    assert {n.realtime for n in graph.nodes} == {'priority=80,gc=freeze'}
    with pytest.raises(GraphError, match='--realtime: priority must be 0-99'):
        with_realtime(load_graph('sim_policy'), 'priority=500')


def test_discovery_stays_local_unless_opened_explicitly():
    from hexapod_bringup.bringup import discovery_range

    assert discovery_range(None, {}) == ('LOCALHOST', '')
    # An inherited SUBNET alone does not open the robot; it is said.
    chosen, note = discovery_range(None, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    assert chosen == 'LOCALHOST' and 'replaced by LOCALHOST' in note
    assert discovery_range(None, {'HEXAPOD_DISCOVERY': 'subnet'})[0] == 'SUBNET'
    # The argument wins over the unit-file variable.
    assert discovery_range('localhost', {'HEXAPOD_DISCOVERY': 'subnet'})[0] == 'LOCALHOST'
    with pytest.raises(GraphError, match='HEXAPOD_DISCOVERY'):
        discovery_range(None, {'HEXAPOD_DISCOVERY': 'everywhere'})
