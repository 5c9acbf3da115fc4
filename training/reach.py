"""How fast a network walks along one axis when asked, past the operator's range.

``python -m training.reach MODEL --axis vy --levels 0.06 0.1 0.14`` holds each level, both
signs, on the nominal robot on flat ground (``training.tracking.hold_commands``: 10 s,
achieved = body velocity over whole gait cycles from 2 s) and prints commanded -> achieved.
It answers what the sweep cannot: whether a shortfall at the edge of the range is the
robot's (it cannot go faster) or the network's (a wider training range and the command
map's headroom can fix it). Give a stage's own network, not a calibrated file, to see the
network alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib

import numpy as np

from training.tracking import PolicyFn, hold_commands

LOG = logging.getLogger('training.reach')

AXES = ('vx', 'vy', 'wz')


def reach(policy: PolicyFn, axis: str, levels: tuple[float, ...],
          hold_s: float = 10.0) -> list[dict[str, float | bool]]:
    """Hold every level of ``axis`` with both signs, one robot each; one row per command."""
    index = AXES.index(axis)
    commanded = [sign * level for level in levels for sign in (1.0, -1.0)]
    commands = np.zeros((len(commanded), 3))
    commands[:, index] = commanded
    result = hold_commands(policy, commands, hold_s=hold_s)
    return [{'command': float(c), 'achieved': round(float(a[index]), 4), 'fell': bool(f)}
            for c, a, f in zip(commanded, result.achieved, result.fell)]


def main(argv: list[str] | None = None) -> int:
    from training.config import EnvConfig
    from training.export import contract_for
    from training.tracking import onnx_policy

    parser = argparse.ArgumentParser(prog='python -m training.reach', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('model', type=pathlib.Path)
    parser.add_argument('--axis', choices=AXES, default='vy')
    parser.add_argument('--levels', type=float, nargs='+', default=[0.06, 0.1, 0.12, 0.14])
    parser.add_argument('--hold-s', type=float, default=10.0)
    parser.add_argument('--out', type=pathlib.Path, default=None, help='JSON of the rows')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    rows = reach(onnx_policy(args.model, contract_for(EnvConfig())), args.axis,
                 tuple(args.levels), args.hold_s)
    LOG.info('%s %s: %s', args.model, args.axis, ', '.join(
        f"{r['command']:+.3f} -> {r['achieved']:+.3f}{' (fell)' if r['fell'] else ''}"
        for r in rows))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({'model': str(args.model), 'axis': args.axis,
                                        'rows': rows}, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    import sys
    sys.exit(main())
