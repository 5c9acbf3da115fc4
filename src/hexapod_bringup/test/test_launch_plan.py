"""The launch files of a real Jazzy install run the same graphs as ``bringup``."""

from __future__ import annotations

import ast
import pathlib

import pytest
from ament_index_python.packages import get_package_share_directory

from hexapod_bringup.graph import _ros_value, load_graph, node_command
from hexapod_bringup.launch_plan import LAUNCH_ARGUMENTS, plan

SOURCE = pathlib.Path(__file__).resolve().parents[1]
GRAPHS = sorted(p.stem for p in (SOURCE / 'config').glob('*.yaml'))


def _argv_parts(argv: list[str]) -> tuple[list[str], dict[str, str], list[str]]:
    """Params files, -p overrides and the arguments before --ros-args of a node argv."""
    ros = argv.index('--ros-args')
    files, overrides = [], {}
    for flag, value in zip(argv[ros:], argv[ros + 1:]):
        if flag == '--params-file':
            files.append(value)
        elif flag == '-p':
            key, _, text = value.partition(':=')
            overrides[key] = text
    return files, overrides, argv[1:ros]


def test_one_launch_file_per_graph_each_naming_its_own_graph():
    launch_dir = SOURCE / 'launch'
    files = sorted(p.name for p in launch_dir.glob('*.launch.py'))
    assert files == [f'{g}.launch.py' for g in GRAPHS]
    for graph in GRAPHS:
        tree = ast.parse((launch_dir / f'{graph}.launch.py').read_text())
        calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                 and getattr(n.func, 'id', '') == 'generate_for']
        assert [c.args[0].value for c in calls] == [graph]
        assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
                   for n in tree.body)


def test_launch_files_are_installed():
    share = pathlib.Path(get_package_share_directory('hexapod_bringup'))
    for graph in GRAPHS:
        assert (share / 'launch' / f'{graph}.launch.py').is_file()


@pytest.mark.parametrize('graph', GRAPHS)
@pytest.mark.parametrize('use_sim_time', [False, True])
def test_plan_matches_what_bringup_runs(graph, use_sim_time):
    spec = load_graph(graph)
    extra = {'use_sim_time': True} if use_sim_time else {}
    entries = plan(spec, '/hexapod', use_sim_time)
    assert [e['name'] for e in entries] == [n.name for n in spec.nodes]
    for entry, node in zip(entries, spec.nodes):
        argv = node_command(node, '/hexapod', extra)
        files, overrides, arguments = _argv_parts(argv)
        assert argv[0].endswith(f'/lib/{entry["package"]}/{entry["executable"]}')
        assert entry['namespace'] == '/hexapod' and '__ns:=/hexapod' in argv
        assert f'__node:={entry["name"]}' in argv
        given = [p for p in entry['parameters'] if isinstance(p, str)]
        assert given == files
        dicts = [p for p in entry['parameters'] if isinstance(p, dict)]
        launch_overrides = {k: _ros_value(v) for d in dicts for k, v in d.items()}
        assert launch_overrides == overrides
        assert entry['arguments'] == arguments
        assert entry['required'] == node.required and entry['respawn'] == node.respawn
        if node.realtime:
            assert entry['env']['HEXAPOD_REALTIME'] == node.realtime


def test_launch_arguments_default_to_a_local_graph():
    assert LAUNCH_ARGUMENTS['discovery'][0] == 'localhost'
    assert LAUNCH_ARGUMENTS['namespace'][0] == ''


def test_generate_for_builds_a_launch_description_where_launch_is_installed():
    pytest.importorskip('launch_ros', reason='launch is not on PyPI; a Jazzy install has it')
    from hexapod_bringup.launch_plan import generate_for

    description = generate_for('sim_policy')
    assert len(description.entities) == len(LAUNCH_ARGUMENTS) + 1
