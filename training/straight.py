"""How straight a policy walks on robots it was not judged on, and what turns it.

``python -m training.straight MODEL [--seeds 2027 8] [--factors]`` holds eight pure
translations (forward and backward 0.1 and 0.2 m/s, left and right 0.06 and 0.1 m/s) for
10 s with the same randomised robots per seed (make eval draws its robots with
``training.sweep.SWEEP_SEED``; other seeds are robots neither the calibration nor the
sweep saw) and reports each command's mean yaw rate over the robots, the spread between
robots and the largest single robot's. ``--factors`` separates the two things the
randomised robots add to the nominal one: the physics alone (randomised, no observation
noise) and the noise alone (nominal physics with noise); a map fitted to the nominal
robot and the noisy population cannot cancel a turn the two do not share.
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib

import numpy as np

LOG = logging.getLogger('training.straight')

#: (vx, vy, wz) pure translations of the sweep's range, both signs.
COMMANDS = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [-0.2, 0.0, 0.0],
                     [0.0, 0.06, 0.0], [0.0, -0.06, 0.0], [0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])


def yaw_figures(wz: np.ndarray) -> dict:
    """(commands, robots) achieved yaw rates -> the report's figures (rad/s)."""
    means = wz.mean(axis=1)
    return {'mean_per_command': np.round(means, 4).tolist(),
            'robot_std_mean': round(float(wz.std(axis=1).mean()), 4),
            'mean_abs_max': round(float(np.abs(means).max()), 4),
            'any_robot_abs_max': round(float(np.abs(wz).max()), 4)}


def measure(policy, *, robots: int, seed: int, randomized: bool = True,
            noise: bool = True, hold_s: float = 10.0) -> dict:
    """The yaw figures of ``policy`` over ``robots`` robots (the same ones per command)."""
    from training.tracking import hold_commands

    rows = np.repeat(COMMANDS, robots, axis=0)
    result = hold_commands(policy, rows, hold_s=hold_s, randomized=randomized, noise=noise,
                           seed=seed, same_robots=robots if randomized else 0)
    return yaw_figures(result.achieved[:, 2].reshape(len(COMMANDS), robots))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m training.straight', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('model', type=pathlib.Path)
    parser.add_argument('--seeds', type=int, nargs='+', default=[2027, 8])
    parser.add_argument('--robots', type=int, default=10)
    parser.add_argument('--factors', action='store_true',
                        help='also the randomised physics without noise and the nominal '
                        'physics with noise (first seed)')
    parser.add_argument('--out', type=pathlib.Path, default=None, help='JSON report')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    if args.robots < 1:
        parser.error('--robots must be at least 1')
    if not args.model.is_file():
        parser.error(f'{args.model}: no such file')
    from training.config import EnvConfig
    from training.evaluate import contract_for
    from training.tracking import onnx_policy

    policy = onnx_policy(args.model, contract_for(EnvConfig()))
    report: dict = {'model': str(args.model), 'commands': COMMANDS.tolist(),
                    'robots': args.robots, 'seeds': {}}
    for seed in args.seeds:
        report['seeds'][str(seed)] = measure(policy, robots=args.robots, seed=seed)
    if args.factors:
        seed = args.seeds[0]
        report['physics_only'] = measure(policy, robots=args.robots, seed=seed, noise=False)
        report['noise_only'] = measure(policy, robots=args.robots, seed=seed,
                                       randomized=False)
    for name, figures in [*(('seed ' + k, v) for k, v in report['seeds'].items()),
                          *((k, report[k]) for k in ('physics_only', 'noise_only')
                            if k in report)]:
        LOG.info('%s: mean over robots at most %.4f rad/s, spread between robots %.4f, '
                 'one robot at most %.4f; per command %s', name, figures['mean_abs_max'],
                 figures['robot_std_mean'], figures['any_robot_abs_max'],
                 figures['mean_per_command'])
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
