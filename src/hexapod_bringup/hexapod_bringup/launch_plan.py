"""``ros2 launch`` on a real Jazzy install, from the same graph files as ``bringup``.

Each ``launch/<graph>.launch.py`` of this package is three lines that call
:func:`generate_for` with its graph's name, so a launch file cannot drift from
``config/<graph>.yaml``: both ``bringup`` and ``ros2 launch`` read the graph file, and
:func:`plan` is the one translation of a graph into node actions (what
``launch_ros.actions.Node`` gets), tested against the argv ``bringup`` runs.

``launch`` and ``launch_ros`` are imported only inside :func:`generate_for` (they are not
on PyPI, so this repository's venv has neither; a Jazzy install has both).
"""

from __future__ import annotations

from typing import Any

from hexapod_description.realtime import ENV_VAR as REALTIME_ENV
from hexapod_bringup.graph import GraphSpec, load_graph, resolve_params_file

#: Launch arguments every generated launch file takes, with defaults and help.
LAUNCH_ARGUMENTS: dict[str, tuple[str, str]] = {
    'namespace': ('', 'ROS namespace for every node (moves the whole robot)'),
    'use_sim_time': ('false', 'set use_sim_time on every node (sim_bridge lockstep)'),
    'discovery': ('localhost', 'DDS discovery range: localhost, or subnet to let a teleop '
                               'or a viewer on the robot\'s network join'),
}


def plan(graph: GraphSpec, namespace: str = '', use_sim_time: bool = False
         ) -> list[dict[str, Any]]:
    """One dict of ``launch_ros.actions.Node`` arguments per node, in start order.

    Keys: package, executable, name, namespace, parameters (params-file paths, then one
    dict of overrides), arguments, respawn, required (the launch stops when it exits),
    env (the graph's env plus the node's real-time settings).
    """
    nodes = []
    for node in graph.nodes:
        overrides = dict(node.overrides)
        if use_sim_time:
            overrides['use_sim_time'] = True
        env = dict(graph.env)
        if node.realtime:
            env[REALTIME_ENV] = node.realtime
        nodes.append({
            'package': node.package, 'executable': node.executable, 'name': node.name,
            'namespace': namespace,
            'parameters': [str(resolve_params_file(ref)) for ref in node.params]
            + ([overrides] if overrides else []),
            'arguments': list(node.args), 'respawn': node.respawn,
            'max_respawns': node.max_respawns, 'required': node.required, 'env': env,
        })
    return nodes


def generate_for(graph_name: str) -> Any:
    """The LaunchDescription of ``config/<graph_name>.yaml`` (needs launch, launch_ros)."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
    from launch.actions import Shutdown
    from launch_ros.actions import Node

    from hexapod_bringup.bringup import discovery_range

    def nodes(context: Any) -> list[Any]:
        config = context.launch_configurations
        chosen, _ = discovery_range(config['discovery'], {})
        actions: list[Any] = [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', chosen)]
        sim_time = config['use_sim_time'].strip().lower() in ('true', '1', 'yes')
        for entry in plan(load_graph(graph_name), config['namespace'], sim_time):
            actions.append(Node(
                package=entry['package'], executable=entry['executable'],
                name=entry['name'], namespace=entry['namespace'],
                parameters=entry['parameters'], arguments=entry['arguments'],
                respawn=entry['respawn'], additional_env=entry['env'] or None,
                on_exit=Shutdown(reason=f'{entry["name"]} exited') if entry['required']
                else None, output='screen'))
        return actions

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in LAUNCH_ARGUMENTS.items()]
        + [OpaqueFunction(function=nodes)])
