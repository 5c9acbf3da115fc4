"""``make stairs``: the paper's §6 through the ROS graph, torque policy against baseline.

For each course (``stairs_down`` at 0.1 m/s, the paper's simulation; ``stairs_up`` at
0.15 m/s, its hardware course) and each controller (``policy``: sim_bridge +
policy_node; ``baseline``: sim_bridge + rtmg_node with the bridge's joint PD, P 50 /
D 0.5), every seed runs the same randomised robot (start offset, foot friction, motor
strength, joint friction, damping, armature, payload, drawn within training's ranges)
in lockstep on sim time, steered back to the course's centre line by the same operator
rule (:class:`~hexapod_bringup.scenario.HeadingHold`, as a person at the teleop would;
``--no-steer`` runs the bare velocity command). A run succeeds when the torso passes the
end of the course without a fall within the time limit. Then push recovery on flat ground: lateral
impulses of rising size during walking, survival rate per impulse and controller.

``--hil`` runs the policy through the robot graph instead (``bringup hil``: hil_sim behind
the emulated bus and EBIMU, driver_node, imu_node, policy_node with the robot's
parameters), in real time, from a limp robot that the operator enables and that stands up
before the course starts; the same seeds' robots, courses, operator and pushes. The
position baseline needs the servos' own position loop, which hil_sim does not model.

Writes ``<out>/report.json``, ``<out>/fig10_rates.png`` (roll and pitch rate over time,
both controllers) and ``<out>/fig11_rms.png`` (RMS bars), like the paper's Fig. 10/11.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import os
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np

from hexapod_bringup.graph import GraphError, load_graph
from hexapod_bringup.run_sim import (HIL_STAND_UP_S, choose_controller, run_graph_profile,
                                     with_realtime)
from hexapod_bringup.scenario import HeadingHold, Recording, Segment, compute_report
from hexapod_description.model import STAIRS_COURSES

LOG = logging.getLogger('stairs')

#: Course -> commanded forward speed (m/s), as in the paper.
COURSE_SPEED = {'stairs_down': 0.10, 'stairs_up': 0.15}
#: The paper's figures: torso oscillation (position, torque) and the reduction.
PAPER = {'stairs_down': {'setting': 'simulation', 'baseline': 0.46253, 'policy': 0.34747,
                         'reduction_pct': 24.88},
         'stairs_up': {'setting': 'hardware', 'baseline': 0.12589, 'policy': 0.09915,
                       'reduction_pct': 21.24}}
#: Randomised parameters of a seed: (low, high), inside training's randomisation ranges
#: (a test keeps them inside training.config.RandomizationConfig).
SEED_RANGES = {
    'foot_friction': (0.6, 1.2), 'motor_strength': (0.9, 1.1),
    'joint_friction_scale': (0.7, 1.3), 'damping_scale': (0.8, 1.2),
    'armature_scale': (0.9, 1.1), 'base_mass_delta': (-0.2, 0.3),
    'start_x': (-0.05, 0.05), 'start_y': (-0.05, 0.05), 'start_yaw': (-0.05, 0.05),
}
#: Success: the torso centre this far past the last stair edge (body half-length + margin).
GOAL_PAST_LAST_EDGE = 0.25
#: Push recovery: lateral velocity kicks (m/s) of the torso while walking at 0.1 m/s on
#: flat ground. Up to 1.5 m/s both controllers survived every kick (2026-12-13), so the
#: range reaches on to where a tripod is knocked over.
PUSH_IMPULSES = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
PUSH_AT_S, PUSH_WATCH_S = 3.0, 4.0


def seed_physics(seed: int) -> dict[str, float]:
    """The physics overrides of one seed (the same robot for both controllers)."""
    rng = np.random.default_rng(1000 + seed)
    return {f'physics.{k}': float(rng.uniform(lo, hi)) for k, (lo, hi) in SEED_RANGES.items()}


def goal_x(course: str) -> float:
    return STAIRS_COURSES[course].last_edge_x + GOAL_PAST_LAST_EDGE


def time_limit(course: str) -> float:
    """Twice the nominal time to the goal, plus settling."""
    return 2.0 * goal_x(course) / COURSE_SPEED[course] + 5.0


def run_metrics(rec: Recording, course: str | None) -> dict:
    """Per-run figures: RMS roll/pitch rates, their norm, success, mean forward speed."""
    ground = STAIRS_COURSES[course].height_at if course else None
    report = compute_report(rec, ground=ground)
    reached = course is not None and max(p[0] for p in rec.pos) >= goal_x(course)
    return {'success': bool(reached and not report['fell']), 'fell': report['fell'],
            'rms_roll_rate': report['rms_roll_rate'], 'rms_pitch_rate': report['rms_pitch_rate'],
            'torso_osc': report['torso_osc'], 'mean_forward_speed': report['mean_forward_speed'],
            'sim_time_s': report['sim_time_s'], 'controller_events': report['controller_events']}


def aggregate(runs: list[dict]) -> dict:
    """Mean and spread over seeds of one controller on one course."""
    def stat(key: str) -> tuple[float, float]:
        values = np.array([r[key] for r in runs], dtype=float)
        return float(values.mean()), float(values.std(ddof=1) if values.size > 1 else 0.0)

    osc_mean, osc_std = stat('torso_osc')
    return {
        'n_runs': len(runs), 'success_rate': float(np.mean([r['success'] for r in runs])),
        'torso_osc_mean': osc_mean, 'torso_osc_std': osc_std,
        'rms_roll_rate': stat('rms_roll_rate')[0], 'rms_roll_rate_std': stat('rms_roll_rate')[1],
        'rms_pitch_rate': stat('rms_pitch_rate')[0],
        'rms_pitch_rate_std': stat('rms_pitch_rate')[1],
        'mean_forward_speed': stat('mean_forward_speed')[0],
    }


def reduction_pct(policy: dict, baseline: dict) -> float:
    """``1 - policy / baseline`` of the torso-oscillation figure, in percent."""
    return 100.0 * (1.0 - policy['torso_osc_mean'] / baseline['torso_osc_mean'])


@dataclasses.dataclass
class Harness:
    """How runs are started: graph per controller, model, logs, wall limit."""

    model: pathlib.Path | None
    out: pathlib.Path
    controllers: tuple[str, ...]
    operator: HeadingHold | None = HeadingHold()  #: steers the course runs (not the pushes)
    record: bool = True  #: one bag per run in <out>/recordings/
    hil: bool = False  #: the policy through ``bringup hil`` (real time) instead of the bridge
    realtime: str = ''  #: every node's real-time settings ('' = the graph file's)

    def graph(self, controller: str):
        if self.hil:
            graph = load_graph('hil')
        else:
            graph = load_graph('sim_policy' if controller == 'policy' else 'sim_baseline')
        return with_realtime(graph, self.realtime) if self.realtime else graph

    def run(self, controller: str, scene: str, seed: int, profile, until=None,
            events=(), tag: str = '', operator: HeadingHold | None = None
            ) -> tuple[Recording, str | None]:
        run = f'{tag or scene}_{controller}_{seed}'
        common = dict(until=until, events=events, log_dir=self.out / 'logs' / run,
                      wall_limit_s=600.0, operator=operator,
                      record=self.out / 'recordings' / run if self.record else None)
        if self.hil:
            # The robot graph as an operator runs it: the wall clock, the policy waiting
            # in standby for ~/enable, a failed driver configure repeated. Each run has
            # wires of its own: with the graph file's shared links a driver could open the
            # previous run's link before the new hil_sim replaced it.
            wires = pathlib.Path(tempfile.mkdtemp(prefix='stairs_hil_'))
            nodes = {'hil_sim': {'scene': scene, **seed_physics(seed),
                                 'dxl_link': str(wires / 'dxl'),
                                 'imu_link': str(wires / 'ebimu')},
                     'driver_node': {'port': str(wires / 'dxl')},
                     'imu_node': {'port': str(wires / 'ebimu')},
                     'policy_node': {'model_path': str(self.model)}}
            try:
                return run_graph_profile(self.graph(controller), profile,
                                         node_overrides=nodes, enable='policy_node/enable',
                                         enable_at_start=True, reconfigure='driver_node',
                                         rearm='driver_node/torque', settle_s=HIL_STAND_UP_S,
                                         **common)
            finally:
                shutil.rmtree(wires, ignore_errors=True)
        nodes = {'sim_bridge': {'scene': scene, 'mode': 'lockstep', **seed_physics(seed)}}
        if controller == 'policy':
            # In lockstep the bridge waits for the policy, so no start-up stall can starve
            # it, and in standby (no commands) each sim step waits out the lockstep timeout:
            # take over at once.
            nodes['policy_node'] = {'model_path': str(self.model), 'autostart_steady_s': 0.0}
        return run_graph_profile(self.graph(controller), profile, node_overrides=nodes,
                                 overrides={'use_sim_time': True}, **common)


def run_course(h: Harness, course: str, seeds: int) -> tuple[dict, dict]:
    """All seeds of both controllers on one course; also keeps seed 0's time series."""
    results, traces = {}, {}
    profile = (Segment('course', time_limit(course), vx=COURSE_SPEED[course]),)
    goal = goal_x(course)
    for controller in h.controllers:
        runs = []
        for seed in range(seeds):
            rec, reason = h.run(controller, course, seed, profile,
                                until=lambda r: r.pos[-1][0] >= goal or r.up_z[-1] < 0.5,
                                operator=h.operator)
            if reason is not None:
                raise RuntimeError(f'{course} {controller} seed {seed}: {reason}')
            metrics = run_metrics(rec, course)
            # The seed's robot beside its result, so failures can be set against friction,
            # mass and motor strength without redrawing them.
            physics = {k.removeprefix('physics.'): round(v, 4)
                       for k, v in seed_physics(seed).items()}
            runs.append({'seed': seed, 'physics': physics, **metrics})
            LOG.info('%s %-8s seed %2d: success %s, torso osc %.4f rad/s, %.3f m/s',
                     course, controller, seed, metrics['success'], metrics['torso_osc'],
                     metrics['mean_forward_speed'])
            if seed == 0:
                traces[controller] = (np.asarray(rec.t), np.asarray(rec.vel)[:, 3:5])
        results[controller] = {**aggregate(runs), 'runs': runs}
    return results, traces


def run_pushes(h: Harness, seeds: int,
               impulses: tuple[float, ...] = PUSH_IMPULSES) -> dict:
    """Survival rate per lateral impulse and controller, walking at 0.1 m/s on flat."""
    profile = (Segment('walk', PUSH_AT_S + PUSH_WATCH_S, vx=0.1),)
    out: dict = {}
    for controller in h.controllers:
        rows = []
        for impulse in impulses:
            survived = []
            for seed in range(seeds):
                def kick(node, dv=impulse, s=seed):
                    node.push(0.0, dv if s % 2 == 0 else -dv)
                rec, reason = h.run(controller, 'flat', seed, profile, events=[(PUSH_AT_S, kick)],
                                    until=lambda r: r.up_z[-1] < 0.5, tag=f'push{impulse}')
                if reason is not None:
                    raise RuntimeError(f'push {impulse} {controller} seed {seed}: {reason}')
                survived.append(not compute_report(rec)['fell'])
            rows.append({'impulse_m_s': impulse, 'survival_rate': float(np.mean(survived)),
                         'n_runs': seeds})
            LOG.info('push %.2f m/s %-8s: survival %.2f', impulse, controller, rows[-1]
                     ['survival_rate'])
        out[controller] = rows
    return out


def plot_figures(out: pathlib.Path, courses: dict, traces: dict) -> None:
    """Fig. 10 (roll and pitch rate over time) and Fig. 11 (RMS bars) per course."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    colours = {'baseline': 'tab:blue', 'policy': 'tab:orange'}
    names = {'baseline': 'position (RTMG + PD)', 'policy': 'torque (RL policy)'}
    fig, axes = plt.subplots(2, len(traces), figsize=(6 * len(traces), 6), squeeze=False)
    for col, (course, per_ctrl) in enumerate(traces.items()):
        for ctrl, (t, rates) in per_ctrl.items():
            for row, label in enumerate(('roll rate [rad/s]', 'pitch rate [rad/s]')):
                ax = axes[row, col]
                ax.plot(t, rates[:, row], color=colours[ctrl], lw=1.0, label=names[ctrl])
                ax.set_ylabel(label)
                ax.grid(alpha=0.3)
        axes[0, col].set_title(f'{course} (seed 0)')
        axes[-1, col].set_xlabel('time [s]')
        axes[0, col].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'fig10_rates.png', dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(courses), figsize=(5 * len(courses), 4), squeeze=False)
    for col, (course, res) in enumerate(courses.items()):
        ax = axes[0, col]
        keys = (('rms_roll_rate', 'roll'), ('rms_pitch_rate', 'pitch'), ('torso_osc_mean', 'norm'))
        x = np.arange(len(keys))
        for i, ctrl in enumerate(c for c in ('baseline', 'policy') if c in res):
            values = [res[ctrl][k] for k, _ in keys]
            errs = [res[ctrl].get(f'{k}_std', res[ctrl].get('torso_osc_std')) for k, _ in keys]
            ax.bar(x + (i - 0.5) * 0.38, values, 0.38, yerr=errs, color=colours[ctrl],
                   label=names[ctrl], capsize=3)
        ax.set_xticks(x, [n for _, n in keys])
        ax.set_ylabel('RMS angular rate [rad/s]')
        ax.set_title(course)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis='y')
    fig.tight_layout()
    fig.savefig(out / 'fig11_rms.png', dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='run_stairs', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seeds', type=int, default=10, help='runs per controller and course')
    parser.add_argument('--push-seeds', type=int, default=4,
                        help='runs per impulse and controller (0 skips push recovery)')
    parser.add_argument('--push-impulses', type=float, nargs='+', default=list(PUSH_IMPULSES),
                        metavar='M_S', help='lateral velocity kicks of push recovery (m/s, > 0; '
                        'default %(default)s)')
    parser.add_argument('--courses', nargs='+', default=list(COURSE_SPEED),
                        choices=list(COURSE_SPEED))
    parser.add_argument('--controllers', nargs='+', default=['baseline', 'policy'],
                        choices=['baseline', 'policy'])
    parser.add_argument('--model', type=pathlib.Path, default=None,
                        help='ONNX policy (default: the shipped policy)')
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('out/stairs'))
    parser.add_argument('--no-record', action='store_true',
                        help='do not write a bag per run (<out>/recordings/<run>/)')
    parser.add_argument('--no-steer', action='store_true',
                        help='no operator: the course runs get the bare forward command')
    parser.add_argument('--hil', action='store_true',
                        help='the policy through the robot graph (bringup hil: hil_sim, '
                             'driver_node, imu_node, policy_node), in real time; needs '
                             '--controllers policy')
    parser.add_argument('--realtime', default='', metavar='SETTINGS',
                        help="every node's real-time settings instead of the graph file's, "
                             'as run_sim --realtime (priority=0: normal scheduling)')
    return parser


def main(args: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format='[stairs] %(message)s')
    parser = build_parser()
    opts = parser.parse_args(args)
    if opts.hil and opts.controllers != ['policy']:
        parser.error('--hil runs the torque policy only (hil_sim does not model the servos\' '
                     'position loop the baseline needs): add --controllers policy')
    if not all(math.isfinite(v) and v > 0 for v in opts.push_impulses):
        parser.error(f'--push-impulses: every impulse must be a positive number of m/s, got '
                     f'{opts.push_impulses}')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    opts.out.mkdir(parents=True, exist_ok=True)
    model = None
    if 'policy' in opts.controllers:
        try:
            _, model = choose_controller('policy', opts.model)
        except GraphError as exc:
            LOG.error('%s', exc)
            return 2
    h = Harness(model, opts.out, tuple(opts.controllers),
                None if opts.no_steer else HeadingHold(), record=not opts.no_record,
                hil=opts.hil, realtime=opts.realtime)
    try:
        h.graph(opts.controllers[0])
    except GraphError as exc:
        LOG.error('%s', exc)
        return 2
    wall0 = time.monotonic()
    report: dict = {'model': str(model) if model else None, 'seeds': opts.seeds,
                    'graph': 'hil' if opts.hil else 'sim (lockstep bridge)',
                    'realtime': opts.realtime or "the graph file's",
                    'seed_ranges': SEED_RANGES,
                    'operator': dataclasses.asdict(h.operator) if h.operator else None,
                    'courses': {}}
    traces = {}
    for course in opts.courses:
        results, traces[course] = run_course(h, course, opts.seeds)
        entry = {'speed_m_s': COURSE_SPEED[course], 'goal_x_m': goal_x(course),
                 'time_limit_s': time_limit(course), **results, 'paper': PAPER[course]}
        if {'policy', 'baseline'} <= set(results):
            entry['reduction_pct'] = reduction_pct(results['policy'], results['baseline'])
        report['courses'][course] = entry
    if opts.push_seeds > 0:
        report['push_recovery'] = run_pushes(h, opts.push_seeds, tuple(opts.push_impulses))
    report['wall_time_s'] = round(time.monotonic() - wall0, 1)
    (opts.out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    plot_figures(opts.out, {c: report['courses'][c] for c in opts.courses}, traces)
    for course, entry in report['courses'].items():
        line = ', '.join(f"{c} {entry[c]['torso_osc_mean']:.4f}±{entry[c]['torso_osc_std']:.4f} "
                         f"(success {entry[c]['success_rate']:.0%})"
                         for c in opts.controllers)
        red = entry.get('reduction_pct')
        LOG.info('%s: %s%s', course, line,
                 f', reduction {red:.1f} % (paper {PAPER[course]["reduction_pct"]} %)'
                 if red is not None and math.isfinite(red) else '')
    LOG.info('report: %s', opts.out / 'report.json')
    return 0


if __name__ == '__main__':
    sys.exit(main())
