"""``ros2 run hexapod_bringup bringup <graph>``: start a whole graph and supervise it.

Graphs are ``config/<graph>.yaml`` of this package (``sim_policy``, ``sim_baseline``,
``robot``, ``robot_baseline``) or a path. Ctrl-C stops every node cleanly (SIGINT, then
SIGTERM, then SIGKILL); a required node that dies stops the graph with exit code 1.

Discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless it
is opened on purpose: ``--discovery subnet`` or ``HEXAPOD_DISCOVERY=subnet`` (the
systemd unit's variable) lets a teleop or a viewer on the robot's subnet join the graph.
An inherited ``ROS_AUTOMATIC_DISCOVERY_RANGE`` alone does not open it.

``--record DIR`` (or ``HEXAPOD_RECORD=DIR``, the systemd unit's variable) adds the
``record`` node: each run writes the bag ``DIR/<graph>_<date-time>/``.
"""

from __future__ import annotations

import argparse
import datetime
import logging
import os
import pathlib
import sys
from typing import Any

import yaml

from hexapod_bringup.graph import GraphError, GraphSpec, load_graph, run_graph, \
    with_recorder

LOG = logging.getLogger('hexapod_bringup')
#: ``--discovery`` choices -> ROS_AUTOMATIC_DISCOVERY_RANGE.
DISCOVERY = {'localhost': 'LOCALHOST', 'subnet': 'SUBNET'}
#: The unit-file variable that picks the discovery range when no argument does.
DISCOVERY_ENV = 'HEXAPOD_DISCOVERY'
#: The unit-file variable that turns recording on when no ``--record`` is given.
RECORD_ENV = 'HEXAPOD_RECORD'


def recorded(graph: GraphSpec, record_dir: str | None, env: dict[str, str],
             now: datetime.datetime | None = None) -> GraphSpec:
    """``graph`` with a recorder into ``<dir>/<graph>_<date-time>`` when a directory is
    given (``--record`` first, then ``HEXAPOD_RECORD``); unchanged otherwise."""
    directory = record_dir or env.get(RECORD_ENV, '').strip()
    if not directory:
        return graph
    stamp = (now or datetime.datetime.now()).strftime('%Y_%m_%d-%H_%M_%S')
    return with_recorder(graph, pathlib.Path(directory).resolve() / f'{graph.name}_{stamp}')


def discovery_range(choice: str | None, env: dict[str, str]) -> tuple[str, str]:
    """The ROS_AUTOMATIC_DISCOVERY_RANGE the graph gets, and a note to log ('' if none).

    ``choice`` (the argument) wins, then ``HEXAPOD_DISCOVERY``, then localhost; an
    unknown value is a GraphError, not a silent fallback.
    """
    source = '--discovery' if choice else DISCOVERY_ENV
    value = (choice or env.get(DISCOVERY_ENV) or 'localhost').strip().lower()
    if value not in DISCOVERY:
        raise GraphError(f'{source}={value!r}: expected one of {sorted(DISCOVERY)}')
    chosen = DISCOVERY[value]
    inherited = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')
    note = ''
    if inherited and inherited != chosen:
        note = (f'ROS_AUTOMATIC_DISCOVERY_RANGE={inherited} from the environment replaced by '
                f'{chosen} (open the graph with --discovery subnet or {DISCOVERY_ENV}=subnet)')
    return chosen, note


def parse_set(items: list[str]) -> dict[str, dict[str, Any]]:
    """Parse ``node.param=value`` overrides (value parsed as YAML)."""
    result: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not node or not param:
            raise GraphError(f'--set expects node.param=value, got {item!r}')
        result.setdefault(node, {})[param] = yaml.safe_load(value)
    return result


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('graph', help='graph name (config/<graph>.yaml) or a graph file')
    parser.add_argument('--namespace', default='', help='ROS namespace for every node')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='set use_sim_time on every node (with sim_bridge lockstep mode)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override a parameter of one node (repeatable)')
    parser.add_argument('--log-dir', type=pathlib.Path, default=None,
                        help='write each node\'s output to <dir>/<node>.log')
    parser.add_argument('--discovery', choices=sorted(DISCOVERY), default=None,
                        help=f'DDS discovery range (default: ${DISCOVERY_ENV}, else '
                             'localhost); subnet lets a teleop or viewer on the robot\'s '
                             'network join')
    parser.add_argument('--record', default=None, metavar='DIR',
                        help=f'record the graph\'s topics to DIR/<graph>_<date-time>/ '
                             f'(rosbag2 MCAP; default: ${RECORD_ENV}, else no recording)')
    return parser


def main(args: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format='[bringup] %(message)s')
    opts = build_parser().parse_args(args)
    try:
        chosen, note = discovery_range(opts.discovery, dict(os.environ))
        if note:
            LOG.warning('%s', note)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = chosen
        LOG.info('discovery range %s', chosen)
        graph = recorded(load_graph(opts.graph), opts.record, dict(os.environ))
        overrides = {'use_sim_time': True} if opts.use_sim_time else {}
        return run_graph(graph, namespace=opts.namespace, overrides=overrides,
                         node_overrides=parse_set(opts.set), log_dir=opts.log_dir)
    except GraphError as exc:
        LOG.error('%s', exc)
        return 2


if __name__ == '__main__':
    sys.exit(main())
