"""How calm a policy climbs at a given speed: a stairs course's shake against its speed.

Within one policy's ``make stairs`` runs the faster climbs shake more (the seeds' robots
differ in friction and strength), so two policies' mean torso oscillations compare
walking speeds as much as calm. This fits each file's successful runs with a line,
oscillation against mean forward speed, and reads it at one speed (by default the
position baseline's on the ascent), so policies are compared at the speed the operator
asked for:

    python -m training.stairs_frontier training/results/*/stairs10_up.json

prints, per file, the successful runs, their mean speed and oscillation, the slope
(rad/s per m/s), the oscillation at ``--speed`` and how far that is above or below
``--baseline-osc`` (both default to the position baseline's figures on ``--course``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import pathlib
from typing import Sequence

import numpy as np

LOG = logging.getLogger('training.stairs_frontier')
#: The position baseline per course, (speed m/s, oscillation rad/s): README's stairs table.
BASELINES = {'stairs_up': (0.139, 0.3174), 'stairs_down': (0.096, 0.445)}
#: Fewer successful runs than this fit no line.
MIN_RUNS = 4


@dataclasses.dataclass(frozen=True)
class Frontier:
    """One file's successful runs on one course, and the line through them."""

    runs: int  #: successful runs
    mean_speed: float  #: m/s
    mean_osc: float  #: rad/s
    slope: float  #: rad/s of oscillation per m/s of speed; nan under MIN_RUNS runs
    osc_at_speed: float  #: the line at the requested speed; nan under MIN_RUNS runs


def frontier(report: dict, course: str, speed: float) -> Frontier | None:
    """The line of ``course``'s successful policy runs in a ``make stairs`` report (None
    when the report has no such runs)."""
    runs = report.get('courses', {}).get(course, {}).get('policy', {}).get('runs', [])
    ok = [r for r in runs if r.get('success')]
    if not ok:
        return None
    v = np.array([r['mean_forward_speed'] for r in ok], dtype=float)
    osc = np.array([r['torso_osc'] for r in ok], dtype=float)
    slope = at = float('nan')
    if len(ok) >= MIN_RUNS and np.ptp(v) > 1e-6:
        slope, intercept = np.polyfit(v, osc, 1)
        at = slope * speed + intercept
    return Frontier(len(ok), float(v.mean()), float(osc.mean()), float(slope), float(at))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('files', nargs='+', type=pathlib.Path, help="make stairs' JSON files")
    parser.add_argument('--course', default='stairs_up', choices=sorted(BASELINES))
    parser.add_argument('--speed', type=float, default=None,
                        help="speed (m/s) to read each line at (default: the baseline's on "
                             'the course)')
    parser.add_argument('--baseline-osc', type=float, default=None,
                        help="the baseline oscillation (rad/s) at that speed (default: the "
                             "baseline's on the course)")
    opts = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    speed, osc = BASELINES[opts.course]
    opts.speed = speed if opts.speed is None else opts.speed
    opts.baseline_osc = osc if opts.baseline_osc is None else opts.baseline_osc
    LOG.info('%s, read at %.3f m/s against %.4f rad/s', opts.course, opts.speed,
             opts.baseline_osc)
    for path in opts.files:
        line = frontier(json.loads(path.read_text()), opts.course, opts.speed)
        if line is None:
            LOG.info('%s: no successful %s run', path, opts.course)
            continue
        change = (line.osc_at_speed / opts.baseline_osc - 1.0) * 100.0
        side = 'above' if change > 0 else 'below'
        LOG.info('%s: %d runs at %.3f m/s, osc %.4f; slope %.2f; at %.3f m/s %.4f '
                 '(%.1f %% %s the baseline)', path, line.runs, line.mean_speed,
                 line.mean_osc, line.slope, opts.speed, line.osc_at_speed, abs(change), side)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
