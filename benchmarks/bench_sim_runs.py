"""Consecutive real-time ``make sim`` runs beside a busy loop: does the graph trip its safety?

Issue 12's last deadline target: 20 consecutive real-time ``make sim`` runs with zero safety
trips while one unpinned busy-loop process at nice 0 keeps a core busy. Each run is the
installed ``run_sim`` with ``make sim``'s defaults (the shipped policy, flat scene, real
time, recorded), its own output directory, and the same busy loop running through all of
them. A trip is any node of the graph going ``safe`` (the report's ``controller_events``),
before or during the profile; a run that fails to produce a report counts as a trip.
Also per run: the VM's steal share, the wall time, whether the robot fell, and the
segments' measured speeds (so a run that "passes" standing still would show).

Environment: HEXAPOD_BENCH_SIM_RUNS (default 3; the issue's figure is 20),
HEXAPOD_BENCH_SIM_LOAD (1: the busy loop, 0: none), HEXAPOD_BENCH_SIM_ARGS (extra
``run_sim`` arguments, e.g. ``--realtime priority=80,gc=freeze``). Nothing is asserted;
figures go to out/bench/sim_runs.json.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import shlex
import subprocess
import sys
import time

from benchmarks.processes import cpu_times, steal_share, stop

LOG = logging.getLogger('bench_sim_runs')
#: Wall-clock allowance of one run (s): start-up on a loaded machine plus 30 s of profile.
RUN_TIMEOUT_S = 300.0


def _run_sim() -> pathlib.Path:
    from ament_index_python.packages import get_package_prefix
    return pathlib.Path(get_package_prefix('hexapod_bringup')) / 'lib' / 'hexapod_bringup' \
        / 'run_sim'


def one_run(out_dir: pathlib.Path, extra: list[str]) -> dict:
    """One ``run_sim`` into ``out_dir``: its trips, fall, speeds, steal and wall time."""
    since, start = cpu_times(), time.monotonic()
    with open(out_dir.with_suffix('.log'), 'w') as log:
        try:
            code = subprocess.run([str(_run_sim()), '--out', str(out_dir), *extra],
                                  stdout=log, stderr=subprocess.STDOUT,
                                  timeout=RUN_TIMEOUT_S).returncode
        except subprocess.TimeoutExpired:
            code = None
    figures = {'exit_code': code, 'wall_s': round(time.monotonic() - start, 1),
               'steal': steal_share(since)}
    try:
        report = json.loads((out_dir / 'report.json').read_text())
    except (OSError, ValueError) as exc:
        return {**figures, 'trips': [{'node': 'run_sim', 'reason': f'no report: {exc}'}]}
    trips = [e for e in report.get('controller_events', []) if e.get('state') == 'safe']
    return {**figures, 'trips': trips, 'fell': report.get('fell'),
            'controller': report.get('controller'),
            'segments': [(s['segment'], s['command'], s['measured'])
                         for s in report.get('segments', [])]}


def main(out_dir: pathlib.Path) -> dict:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    count = int(os.environ.get('HEXAPOD_BENCH_SIM_RUNS', '3'))
    load = os.environ.get('HEXAPOD_BENCH_SIM_LOAD', '1') != '0'
    extra = shlex.split(os.environ.get('HEXAPOD_BENCH_SIM_ARGS', ''))
    runs_dir = out_dir / 'sim_runs'
    runs_dir.mkdir(parents=True, exist_ok=True)
    busy = subprocess.Popen([sys.executable, '-c', 'while True: pass']) if load else None
    runs, since = [], cpu_times()
    try:
        for k in range(count):
            run = one_run(runs_dir / f'run{k:02d}', extra)
            runs.append(run)
            LOG.info('run %d/%d: %d trips, fell %s, %.0f s, steal %.1f %%', k + 1, count,
                     len(run['trips']), run.get('fell'), run['wall_s'], 100 * run['steal'])
    finally:
        if busy is not None:
            stop(busy)
    tripped = [k for k, r in enumerate(runs) if r['trips']]
    streak = best = 0
    for run in runs:
        streak = 0 if run['trips'] else streak + 1
        best = max(best, streak)
    figures = {'runs': count, 'busy_loop': load, 'run_sim_args': extra,
               'runs_with_trips': len(tripped), 'tripped_runs': tripped,
               'longest_clean_streak': best, 'falls': sum(bool(r.get('fell')) for r in runs),
               'steal': steal_share(since), 'steal_max_run': max(r['steal'] for r in runs),
               'per_run': runs}
    LOG.info('%d runs (busy loop %s): %d with a trip, longest clean streak %d, steal %.1f %%',
             count, load, len(tripped), best, 100 * figures['steal'])
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    target = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path('out/bench')
    result = main(target)
    (target / 'sim_runs.json').write_text(json.dumps(result, indent=2) + '\n')
