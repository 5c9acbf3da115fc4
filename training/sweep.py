"""The command-tracking sweep of ``make eval``: a grid of constant commands, judged as issue 10.

Conditions: the nominal robot without observation noise on flat ground, ten randomised
robots (the training randomisation ranges, with noise) on flat ground, the same ten for
every command (from session 22; before, each command drew ten robots of its own, and the
draw's spread, 0.015-0.025 rad/s of yaw between robots, swamped a 0.01 rad/s straight line
and a 5 % mirror on their means), and
forward / backward / lateral walks on 4-6 cm bumps (five terrains). Every command is
held for 10 s; achieved = body velocity averaged over whole gait cycles from 2 s on.

Criteria (``criteria``): every single-axis and combined grid point within
``max(10 % of |command|, 0.01 m/s | 0.03 rad/s)`` on every axis (randomised: each robot,
and the mean of the ten); |yaw rate| <= 0.01 rad/s under pure translation; mirror
commands within 5 % of each other; no fall and no stall on the bumps.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import pathlib
import time

import numpy as np

from training.config import EnvConfig
from training.tracking import PolicyFn, TrackingResult, hold_commands, pure_translation

LOG = logging.getLogger('training.sweep')

SINGLE_AXIS_LEVELS = {0: (0.05, 0.10, 0.15, 0.20), 1: (0.04, 0.06, 0.08, 0.10),
                      2: (0.1, 0.2, 0.3, 0.4, 0.5)}
COMBINED = ((0.1, 0.05, 0.0), (0.1, -0.05, 0.0), (0.15, 0.0, 0.3), (0.15, 0.0, -0.3),
            (0.1, 0.05, 0.2), (0.1, -0.05, -0.2), (-0.1, 0.05, 0.2), (-0.1, -0.05, -0.2))
ROUGH_COMMANDS = ((0.15, 0.0, 0.0), (-0.15, 0.0, 0.0), (0.0, 0.08, 0.0), (0.0, -0.08, 0.0))
ROUGH_HEIGHTS = (0.04, 0.045, 0.05, 0.055, 0.06)
#: Seed of make eval's randomised robots and bumps (`--seed` draws others).
SWEEP_SEED = 2026
YAW_DRIFT_LIMIT = 0.01
MIRROR_LIMIT = 0.05
AXES = ('vx', 'vy', 'wz')


def grid() -> np.ndarray:
    """(M, 3) the sweep's commands: each axis alone with both signs, then combined."""
    rows = []
    for axis, levels in SINGLE_AXIS_LEVELS.items():
        for level in levels:
            for sign in (1.0, -1.0):
                cmd = [0.0, 0.0, 0.0]
                cmd[axis] = sign * level
                rows.append(cmd)
    rows.extend(list(c) for c in COMBINED)
    return np.array(rows)


def _rows(result: TrackingResult) -> list[dict]:
    within = result.within()
    return [{'command': result.commands[i].round(4).tolist(),
             'achieved': result.achieved[i].round(4).tolist(),
             'within': within[i].tolist(), 'fell': bool(result.fell[i]),
             'stalled': bool(result.stalled[i]), 'torso_osc': round(float(result.torso_osc[i]), 4)}
            for i in range(len(result.commands))]


def _mirror_pairs(commands: np.ndarray, achieved: np.ndarray) -> list[dict]:
    """Left/right and +/- yaw pairs of single-axis commands: relative magnitude difference."""
    pairs = []
    for axis in (1, 2):
        for i, c in enumerate(commands):
            if c[axis] <= 0 or np.count_nonzero(c) != 1:
                continue
            mirror = np.flatnonzero(np.all(np.isclose(commands, c * np.where(
                np.arange(3) == axis, -1.0, 1.0)), axis=1))
            if mirror.size == 0:
                continue
            j = int(mirror[0])
            a, b = abs(achieved[i, axis]), abs(achieved[j, axis])
            pairs.append({'axis': AXES[axis], 'command': float(c[axis]),
                          'plus': round(float(achieved[i, axis]), 4),
                          'minus': round(float(achieved[j, axis]), 4),
                          'difference': round(float(abs(a - b) / max(a, b, 1e-9)), 4)})
    return pairs


def summarise(result: TrackingResult, robots: int = 1) -> dict:
    """Figures of one condition; ``robots`` > 1 means each command was held by that many
    randomised robots (consecutive rows), judged per robot and as their mean."""
    m = len(result.commands) // robots
    cmds = result.commands.reshape(m, robots, 3)[:, 0]
    per_robot = result.achieved.reshape(m, robots, 3)
    mean = per_robot.mean(axis=1)
    # np.asarray: an axis reduction is typed "scalar or array"; here it is an (m,) array.
    mean_result = TrackingResult(cmds, mean,
                                 np.asarray(result.fell.reshape(m, robots).any(axis=1)),
                                 np.asarray(result.stalled.reshape(m, robots).any(axis=1)),
                                 result.torso_osc.reshape(m, robots).mean(axis=1))
    within_mean = mean_result.within().all(axis=1)
    within_each = result.within().all(axis=1).reshape(m, robots)
    translation = pure_translation(cmds)
    pairs = _mirror_pairs(cmds, mean)
    per_axis = {}
    for axis, name in enumerate(AXES):
        single = np.flatnonzero((np.count_nonzero(cmds, axis=1) == 1) & (cmds[:, axis] != 0))
        if single.size == 0:
            continue
        per_axis[name] = {
            'commanded': cmds[single, axis].round(4).tolist(),
            'achieved': mean[single, axis].round(4).tolist(),
            'achieved_std': per_robot[single, :, axis].std(axis=1).round(4).tolist(),
            'ratio': round(float(np.mean(mean[single, axis] / cmds[single, axis])), 4),
            'worst_error': round(float(np.max(np.abs(mean[single, axis] - cmds[single, axis]))),
                                 4)}
    yaw = np.abs(per_robot[translation, :, 2])
    return {
        'robots_per_command': robots, 'per_axis': per_axis,
        'points': len(cmds), 'points_within_mean': int(within_mean.sum()),
        'points_within_every_robot': int(within_each.all(axis=1).sum()),
        'robots_within': round(float(within_each.mean()), 4),
        'failed_points': [cmds[i].round(4).tolist() for i in np.flatnonzero(~within_mean)],
        'yaw_drift_max': round(float(np.max(np.abs(mean[translation, 2]), initial=0.0)), 4),
        'yaw_drift_max_any_robot': round(float(yaw.max(initial=0.0)), 4),
        'mirror_pairs': pairs,
        'mirror_worst': max((p['difference'] for p in pairs), default=float('nan')),
        'falls': int(result.fell.sum()), 'stalls': int(result.stalled.sum()),
        'torso_osc_mean': round(float(result.torso_osc.mean()), 4),
        'rows': _rows(result),
    }


def criteria(report: dict) -> dict[str, bool]:
    """Pass/fail of each issue-10 target that the sweep measures."""
    nominal, rand = report['nominal'], report['randomized']
    rough = report['rough']
    return {
        'nominal_every_point_within': nominal['points_within_mean'] == nominal['points'],
        'randomized_mean_every_point_within': rand['points_within_mean'] == rand['points'],
        'randomized_every_robot_every_point_within': (rand['points_within_every_robot']
                                                      == rand['points']),
        'nominal_straight_lines': nominal['yaw_drift_max'] <= YAW_DRIFT_LIMIT,
        'randomized_straight_lines': rand['yaw_drift_max'] <= YAW_DRIFT_LIMIT,
        'nominal_mirror': nominal['mirror_worst'] <= MIRROR_LIMIT,
        'randomized_mirror': rand['mirror_worst'] <= MIRROR_LIMIT,
        'rough_no_fall_no_stall': rough['falls'] == 0 and rough['stalls'] == 0,
    }


def run_sweep(policy: PolicyFn, *, robots: int = 10, hold_s: float = 10.0,
              seed: int = SWEEP_SEED, quick: bool = False, base: EnvConfig | None = None) -> dict:
    """Every condition of the sweep; ``quick`` holds 6 s and uses 3 robots and 2 terrains;
    ``base``: the environment the conditions vary (an action latency, say)."""
    if quick:
        robots, hold_s = 3, 6.0
    commands = grid()
    started = time.perf_counter()
    report: dict = {'hold_s': hold_s, 'settle_s': 2.0, 'seed': seed}
    LOG.info('nominal robot, %d commands', len(commands))
    report['nominal'] = summarise(hold_commands(policy, commands, hold_s=hold_s, seed=seed,
                                                base=base))
    LOG.info('%d randomised robots per command', robots)
    report['randomized'] = summarise(hold_commands(
        policy, np.repeat(commands, robots, axis=0), hold_s=hold_s, randomized=True,
        noise=True, seed=seed + 1, base=base, same_robots=robots), robots=robots)
    report['randomized']['same_robots'] = True
    heights = ROUGH_HEIGHTS[::2][:2] if quick else ROUGH_HEIGHTS
    rough = [hold_commands(policy, np.array(ROUGH_COMMANDS), hold_s=hold_s, terrain='rough',
                           rough_height=h, terrain_seed=k, seed=seed + 2 + k, base=base)
             for k, h in enumerate(heights)]
    merged = TrackingResult(*(np.concatenate([getattr(r, f.name) for r in rough])
                              for f in dataclasses.fields(TrackingResult)))
    report['rough'] = summarise(merged)
    report['rough']['heights'] = list(heights)
    report['criteria'] = criteria(report)
    report['wall_s'] = round(time.perf_counter() - started, 1)
    return report


def plot(report: dict, path: pathlib.Path, title: str = '') -> None:
    """Commanded against achieved per axis (nominal and randomised mean ± std), ideal line."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    units = {'vx': 'm/s', 'vy': 'm/s', 'wz': 'rad/s'}
    for ax, name in zip(axes, AXES):
        nom = report['nominal']['per_axis'][name]
        rnd = report['randomized']['per_axis'][name]
        c = np.array(nom['commanded'])
        order = np.argsort(c)
        lim = 1.15 * np.abs(c).max()
        line = np.linspace(-lim, lim, 3)
        ax.plot(line, line, 'k--', lw=1, label='ideal')
        floor = 0.03 if name == 'wz' else 0.01
        band = np.maximum(0.1 * np.abs(line), floor)
        ax.fill_between(line, line - band, line + band, color='0.85', label='tolerance')
        ax.plot(c[order], np.array(nom['achieved'])[order], 'o-', label='nominal')
        ax.errorbar(np.array(rnd['commanded'])[order], np.array(rnd['achieved'])[order],
                    yerr=np.array(rnd['achieved_std'])[order], fmt='s', ms=4, capsize=3,
                    label='randomised mean ± std')
        ax.set_xlabel(f'commanded {name} ({units[name]})')
        ax.set_ylabel(f'achieved {name} ({units[name]})')
        ax.grid(alpha=0.3)
        ax.set_title(f"{name}: ratio {nom['ratio']:.2f} nominal, {rnd['ratio']:.2f} randomised")
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _mean_achieved(summary: dict) -> dict[tuple[float, ...], np.ndarray]:
    """Command -> achieved velocity, the mean over the robots that held it."""
    held: dict[tuple[float, ...], list] = {}
    for row in summary['rows']:
        held.setdefault(tuple(row['command']), []).append(row['achieved'])
    return {c: np.mean(a, axis=0) for c, a in held.items()}


def table(report: dict) -> str:
    """The sweep as the README's markdown table: per grid command the achieved velocity
    on the nominal robot and the mean over the randomised ones, then the headline
    figures (``python -m training.sweep tracking.json`` prints it for any sweep file)."""
    conditions = ('nominal', 'randomized')
    means = [_mean_achieved(report[c]) for c in conditions]
    names = {(0, 1): 'forward', (0, -1): 'backward', (1, 1): 'left', (1, -1): 'right',
             (2, 1): 'turn left', (2, -1): 'turn right'}
    units = ('m/s', 'm/s', 'rad/s')
    lines = ['| | nominal robot, no noise | mean of 10 randomised robots |', '| --- | --- | --- |']
    for (axis, sign), name in names.items():
        levels = SINGLE_AXIS_LEVELS[axis]
        commands = [tuple(float(v) for v in np.eye(3)[axis] * sign * lv) for lv in levels]
        cells = [' / '.join(f'{mean[c][axis]:.3f}' for c in commands) for mean in means]
        head = ' / '.join(f'{sign * lv:g}' for lv in levels)
        lines.append(f'| {name} {head} {units[axis]} | {cells[0]} | {cells[1]} |')
    for command in COMBINED:
        cells = [' / '.join(f'{v:.3f}' for v in mean[tuple(float(c) for c in command)])
                 for mean in means]
        lines.append(f'| combined ({", ".join(f"{c:g}" for c in command)}) | {cells[0]} | '
                     f'{cells[1]} |')
    figures = (('grid points within tolerance', lambda r: f"{r['points_within_mean']} of "
                f"{r['points']}"),
               ('largest yaw rate under a pure translation',
                lambda r: f"{r['yaw_drift_max']:.4f} rad/s"),
               ('worst mirror pair (left/right, +/- yaw)',
                lambda r: f"{100 * r['mirror_worst']:.1f} %"),
               ('falls, stalls', lambda r: f"{r['falls']}, {r['stalls']}"))
    for name, figure in figures:
        lines.append(f'| {name} | ' + ' | '.join(figure(report[c]) for c in conditions) + ' |')
    return '\n'.join(lines) + '\n'


def write(report: dict, out_dir: pathlib.Path, title: str = '') -> pathlib.Path:
    """``tracking.json``, ``tracking.png`` and ``tracking.md`` (``table``) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / 'tracking.json'
    path.write_text(json.dumps(report, indent=2) + '\n')
    plot(report, out_dir / 'tracking.png', title)
    (out_dir / 'tracking.md').write_text(table(report))
    return path


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog='python -m training.sweep',
                                     description='print a sweep file as a markdown table')
    parser.add_argument('tracking', type=pathlib.Path, help='a tracking.json of make eval')
    args = parser.parse_args(argv)
    try:
        report = json.loads(args.tracking.read_text())
        sys.stdout.write(table(report))
    except (OSError, ValueError, KeyError) as exc:
        LOG.error('%s: not a sweep file (%s)', args.tracking, exc)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
