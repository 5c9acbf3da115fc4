"""Evaluate an ONNX policy in MuJoCo without ROS: tracking, falls, torso oscillation.

``python -m training.evaluate policy.onnx --out eval.json`` runs, per terrain, a fixed
seeded set of episodes (one random command each, from the training ranges) through the
same observation module and the same ``PolicyRunner`` as ``policy_node``; robots are
independent simulations stepped together. Tracking errors compare the commanded
velocity with the body velocity averaged over one gait cycle (as ``make sim`` reports),
after a settling time; the torso figure is the 2-norm of the RMS roll and pitch rates.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import pathlib
import sys

import numpy as np

from hexapod_bringup.scenario import moving_average
from hexapod_policy.runner import PolicyRunner
from training.config import DecapConfig, EnvConfig, RandomizationConfig, TerrainConfig
from training.env import HexapodBatchEnv
from training.export import contract_for
from training.rewards import RewardConfig

LOG = logging.getLogger('training.evaluate')
SHIPPED = (pathlib.Path(__file__).resolve().parents[1] / 'src' / 'hexapod_policy'
           / 'hexapod_policy' / 'models' / 'policy.onnx')


def eval_env_config(terrain: str, episodes: int, episode_s: float, rough_height: float,
                    base: EnvConfig | None = None) -> EnvConfig:
    """An evaluation environment: no DecAP, no pushes, one command per episode."""
    base = base or EnvConfig()
    rand = dataclasses.replace(RandomizationConfig(), push_interval_s=0.0)
    return dataclasses.replace(
        base, num_envs=episodes, episode_s=episode_s, decap=DecapConfig(enabled=False),
        randomization=rand,
        commands=dataclasses.replace(base.commands, resample_s=episode_s + 1.0,
                                     standing_prob=0.0),
        terrain=TerrainConfig(kind='flat' if terrain == 'flat' else 'rough',
                              rough_height=(rough_height, rough_height), curriculum_levels=1))


#: Seed of the episodes' commands and robots (``--seed`` without ``--sweep``).
EPISODE_SEED = 123


def evaluate(model: pathlib.Path, terrain: str = 'flat', episodes: int = 20,
             episode_s: float = 20.0, settle_s: float = 2.0, rough_height: float = 0.04,
             seed: int = EPISODE_SEED) -> dict:
    """Run ``episodes`` episodes on ``terrain``; return per-terrain figures."""
    cfg = eval_env_config(terrain, episodes, episode_s, rough_height)
    env = HexapodBatchEnv(cfg, RewardConfig(weights={}), seed=seed)
    env.episode_steps[:] = 0  # one whole episode per robot (training spreads time-outs)
    runner = PolicyRunner(model, contract_for(cfg))
    n, steps = env.num, env.max_episode_steps
    vel = np.zeros((steps, n, 5))
    cmd = env.command.copy()
    alive = np.ones(n, dtype=bool)
    action = np.zeros((n, 18))
    obs = env._observe().copy()
    for t in range(steps):
        for i in range(n):
            runner.obs[0] = obs[i]
            runner.run()
            action[i] = runner.actions[0]
        obs, _, done, extras = env.step(action)
        obs = obs.copy()
        vel[t, :, :2] = env.last_lin_body[:, :2]
        vel[t, :, 2] = env.last_ang_body[:, 2]
        vel[t, :, 3:] = env.last_ang_body[:, :2]
        fell = done & ~extras['time_outs']
        alive[fell] = False
        if done.all() or t == steps - 1:
            break
    start = int(settle_s / env.dt)
    window = max(1, int(round(env.rtmg.params.gait_period / env.dt)))
    per_episode = []
    for i in range(n):
        v = vel[:, i]
        smooth = moving_average(v[:, :3], window)[start:]
        err = smooth - cmd[i]
        per_episode.append({
            'command': cmd[i].tolist(), 'fell': bool(not alive[i]),
            'lin_vel_rmse': float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))),
            'yaw_rate_rmse': float(np.sqrt(np.mean(err[:, 2] ** 2))),
            'torso_osc': float(np.hypot(*np.sqrt(np.mean(v[start:, 3:] ** 2, axis=0)))),
        })
    ok = [e for e in per_episode if not e['fell']] or per_episode
    return {
        'terrain': terrain, 'episodes': n, 'episode_s': episode_s,
        'rough_height': rough_height if terrain != 'flat' else 0.0,
        'fall_rate': float(np.mean([e['fell'] for e in per_episode])),
        'lin_vel_rmse': float(np.sqrt(np.mean([e['lin_vel_rmse'] ** 2 for e in ok]))),
        'yaw_rate_rmse': float(np.sqrt(np.mean([e['yaw_rate_rmse'] ** 2 for e in ok]))),
        'torso_osc': float(np.mean([e['torso_osc'] for e in ok])),
        'per_episode': per_episode,
    }


def _sweep(model: pathlib.Path, out_dir: pathlib.Path, quick: bool, latency_s: float,
           seed: int | None) -> int:
    from training.sweep import SWEEP_SEED, run_sweep, write
    from training.tracking import onnx_policy

    base = dataclasses.replace(EnvConfig(), action_latency_s=(latency_s, latency_s))
    report = run_sweep(onnx_policy(model, contract_for(EnvConfig())), quick=quick, base=base,
                       seed=SWEEP_SEED if seed is None else seed)
    report['model'] = str(model)
    report['action_latency_s'] = latency_s
    path = write(report, out_dir, title=model.name)
    for name in ('nominal', 'randomized', 'rough'):
        r = report[name]
        ratios = ' '.join(f"{k} {v['ratio']:.2f}" for k, v in r['per_axis'].items())
        LOG.info('%s: %d/%d points within tolerance, ratios %s, yaw drift %.3f rad/s, '
                 'mirror worst %.1f%%, falls %d, stalls %d', name, r['points_within_mean'],
                 r['points'], ratios, r['yaw_drift_max'], 100 * r['mirror_worst'], r['falls'],
                 r['stalls'])
    verdicts = [f'{k} {"PASS" if v else "FAIL"}' for k, v in report['criteria'].items()]
    LOG.info('criteria: %s', ', '.join(verdicts))
    LOG.info('wrote %s and tracking.png (%.0f s)', path, report['wall_s'])
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m training.evaluate', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('model', type=pathlib.Path, nargs='?', default=SHIPPED,
                        help='ONNX policy (default: the shipped one)')
    parser.add_argument('--sweep', action='store_true',
                        help='the command-tracking sweep of make eval (training.sweep): '
                        'tracking.json and tracking.png in --out-dir')
    parser.add_argument('--quick', action='store_true', help='a cheaper sweep (3 robots, 6 s)')
    parser.add_argument('--latency', type=float, default=0.0, metavar='S',
                        help='sweep with this action latency (s; the robot graph through '
                        'hexapod_hil measures about one control period, 0.02)')
    parser.add_argument('--out-dir', type=pathlib.Path, default=pathlib.Path('out/eval'))
    parser.add_argument('--terrains', nargs='+', default=['flat', 'rough'],
                        choices=['flat', 'rough'])
    parser.add_argument('--episodes', type=int, default=20)
    parser.add_argument('--episode-s', type=float, default=20.0)
    parser.add_argument('--rough-height', type=float, default=0.04)
    parser.add_argument('--seed', type=int, default=None,
                        help=f'episodes\' seed (default {EPISODE_SEED}); with --sweep, draws '
                        'other randomised robots and bumps than make eval\'s (default '
                        'training.sweep.SWEEP_SEED)')
    parser.add_argument('--out', type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    if args.sweep:
        return _sweep(args.model, args.out_dir, args.quick, args.latency, args.seed)
    seed = EPISODE_SEED if args.seed is None else args.seed
    results = {t: evaluate(args.model, t, args.episodes, args.episode_s,
                           rough_height=args.rough_height, seed=seed)
               for t in args.terrains}
    for name, r in results.items():
        LOG.info('%s: fall rate %.2f, lin-vel RMSE %.3f m/s, yaw-rate RMSE %.3f rad/s, '
                 'torso osc %.3f rad/s', name, r['fall_rate'], r['lin_vel_rmse'],
                 r['yaw_rate_rmse'], r['torso_osc'])
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
