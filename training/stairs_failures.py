"""Which robots fail the stairs: every seed's physics beside its results over many runs.

``make stairs`` draws each seed's robot (foot friction, motor strength, joint friction,
damping, armature, torso mass) from ``hexapod_bringup.stairs.SEED_RANGES``; the runs of a
``stairs.json`` record it (older files did not, and the seed redraws it). Over several
policies' files this prints, per course and seed, the robot and how many runs failed,
then, per physical parameter, its mean over failed and over passed runs and their rank
correlation with failing (Spearman's), so a failure that follows a parameter shows.

    python -m training.stairs_failures training/results/*/stairs20*.json
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib
from typing import Sequence

import numpy as np

from hexapod_bringup.stairs import seed_physics

LOG = logging.getLogger('training.stairs_failures')
PHYSICS = ('foot_friction', 'motor_strength', 'joint_friction_scale', 'damping_scale',
           'armature_scale', 'base_mass_delta')


def _physics(run: dict) -> dict[str, float]:
    if 'physics' in run:
        return run['physics']
    return {k.removeprefix('physics.'): v for k, v in seed_physics(run['seed']).items()}


def collect(paths: Sequence[pathlib.Path]) -> dict[str, list[tuple[str, dict, bool]]]:
    """Per course, (file, physics, success) of every policy run in the files."""
    rows: dict[str, list[tuple[str, dict, bool]]] = {}
    for path in paths:
        data = json.loads(path.read_text())
        for course, result in data.get('courses', {}).items():
            for run in result.get('policy', {}).get('runs', []):
                rows.setdefault(course, []).append((str(path), _physics(run),
                                                    bool(run['success'])))
    return rows


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks with ties given their mean rank (a pass/fail column is nearly all ties)."""
    values, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return (first + (counts - 1) / 2.0)[inverse]


def summary(rows: list[tuple[str, dict, bool]]) -> dict[str, dict[str, float]]:
    """Per parameter: mean over failed runs, over passed runs, Spearman rho with failing."""
    failed = np.array([not ok for _, _, ok in rows], dtype=float)
    out = {}
    for name in PHYSICS:
        values = np.array([phys[name] for _, phys, _ in rows])
        rho = float(np.corrcoef(_ranks(values), _ranks(failed))[0, 1]) \
            if failed.any() and not failed.all() else float('nan')
        out[name] = {'failed_mean': float(values[failed == 1].mean()) if failed.any()
                     else float('nan'),
                     'passed_mean': float(values[failed == 0].mean()) if not failed.all()
                     else float('nan'),
                     'spearman_with_failing': rho}
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('files', nargs='+', type=pathlib.Path, help="make stairs' JSON files")
    opts = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    for course, rows in sorted(collect(opts.files).items()):
        fails = sum(not ok for _, _, ok in rows)
        LOG.info('%s: %d runs, %d failed', course, len(rows), fails)
        for name, s in summary(rows).items():
            LOG.info('  %-22s failed %.3f  passed %.3f  rho %+.2f', name, s['failed_mean'],
                     s['passed_mean'], s['spearman_with_failing'])
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
