"""One training stage: rsl-rl PPO over the batch environment, resumable, logged.

The loop is rsl-rl's on-policy loop (act, process_env_step, compute_returns, update)
with what this project needs around it: the DecAP global step saved in checkpoints, a
one-line progress report with steps/s and ETA, every ``reward/<name>`` term in
TensorBoard and in ``history.csv`` (the source of the reward-curve figures).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import logging
import math
import pathlib
import time
from collections import deque

import numpy as np
import torch
from rsl_rl.algorithms import PPO

from training.config import StageConfig
from training.env import HexapodBatchEnv
from training.symmetry import mirror_augmentation
from training.tracking import HELD_OUT_COMMANDS, held_out_summary, hold_commands, torch_policy
from training.vecenv import RslVecEnv

LOG = logging.getLogger('training')
SYMMETRY_MODES = ('none', 'loss', 'augment')
#: Hold and settling time of the held-out tracking check during training (s).
EVAL_HOLD_S = 6.0


def rsl_config(stage: StageConfig) -> dict:
    """The rsl-rl runner/algorithm dictionary for a stage."""
    p = stage.ppo
    if p.symmetry not in SYMMETRY_MODES:
        raise ValueError(f'ppo.symmetry must be one of {SYMMETRY_MODES}, got {p.symmetry!r}')
    model = {'class_name': 'rsl_rl.models.MLPModel', 'hidden_dims': list(p.hidden_dims),
             'activation': 'elu', 'obs_normalization': True}
    symmetry = None
    if p.symmetry != 'none':
        symmetry = {'data_augmentation_func': mirror_augmentation,
                    'use_data_augmentation': p.symmetry == 'augment',
                    'use_mirror_loss': p.symmetry == 'loss',
                    'mirror_loss_coeff': p.mirror_loss_coeff}
    critic_groups = ['policy', 'privileged'] if p.privileged_critic else ['policy']
    return {
        'num_steps_per_env': p.num_steps_per_env,
        'save_interval': p.save_interval,
        'obs_groups': {'actor': ['policy'], 'critic': critic_groups},
        'multi_gpu': None,
        'algorithm': {
            'symmetry_cfg': symmetry,
            'class_name': 'rsl_rl.algorithms.PPO',
            'num_learning_epochs': p.num_learning_epochs,
            'num_mini_batches': p.num_mini_batches,
            'clip_param': p.clip_param, 'gamma': p.gamma, 'lam': p.lam,
            'value_loss_coef': p.value_loss_coef, 'entropy_coef': p.entropy_coef,
            'learning_rate': p.learning_rate, 'max_grad_norm': p.max_grad_norm,
            'schedule': 'adaptive' if p.desired_kl > 0 else 'fixed',
            'desired_kl': p.desired_kl if p.desired_kl > 0 else 0.01,
        },
        'actor': {**model, 'distribution_cfg': {
            'class_name': 'rsl_rl.modules.GaussianDistribution', 'init_std': p.init_noise_std}},
        'critic': copy.deepcopy(model),
    }


def _format_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '?'
    seconds = int(seconds)
    return f'{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}'


class StageRunner:
    """Trains one stage into ``run_dir/<dir_name or stage.name>``; resumes from its last
    checkpoint."""

    def __init__(self, stage: StageConfig, run_dir: pathlib.Path, seed: int,
                 dir_name: str | None = None) -> None:
        self.stage = stage
        self.dir = run_dir / (dir_name or stage.name)
        self.dir.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(seed)
        torch.set_num_threads(2)
        self.env = HexapodBatchEnv(stage.env, stage.rewards, seed=seed)
        self.vec = RslVecEnv(self.env, cfg=dataclasses.asdict(stage.env),
                             privileged=stage.ppo.privileged_critic)
        self.cfg = rsl_config(stage)
        self.alg: PPO = PPO.construct_algorithm(self.vec.get_observations(), self.vec,
                                                self.cfg, 'cpu')
        self.iteration = 0

    # --- checkpoints --------------------------------------------------------------------
    def checkpoints(self) -> list[pathlib.Path]:
        return sorted(self.dir.glob('model_*.pt'), key=lambda p: int(p.stem.split('_')[1]))

    def save(self, name: str | None = None) -> pathlib.Path:
        path = self.dir / (name or f'model_{self.iteration:05d}.pt')
        state = self.alg.save()
        state.update(iter=self.iteration, global_step=self.env.global_step,
                     level=self.env.level.copy())
        torch.save(state, path)
        return path

    def load(self, path: pathlib.Path, weights_only: bool = False) -> None:
        """Load a checkpoint; ``weights_only`` keeps this stage's counters (init_from)."""
        state = torch.load(path, weights_only=False, map_location='cpu')
        load_cfg = {'actor': True, 'critic': True} if weights_only else None
        self.alg.load(state, load_cfg, strict=True)
        if not weights_only:
            self.iteration = int(state['iter'])
            self.env.global_step = int(state['global_step'])
            self.env.level[:] = state['level']

    # --- training -------------------------------------------------------------------------
    def train(self, progress_every: int = 1) -> dict:
        """Run the remaining iterations of the stage; return its summary."""
        from torch.utils.tensorboard import SummaryWriter

        p = self.stage.ppo
        writer = SummaryWriter(log_dir=str(self.dir / 'tb'))
        history_path = self.dir / 'history.csv'
        obs = self.vec.get_observations()
        self.alg.train_mode()
        ep_return = np.zeros(self.env.num)
        returns: deque[float] = deque(maxlen=200)
        lengths: deque[float] = deque(maxlen=200)
        start_iter = self.iteration
        t_start = time.perf_counter()
        collect_total = 0.0
        physics_start = self.env.physics_s
        summary: dict = {}
        while self.iteration < p.max_iterations:
            t0 = time.perf_counter()
            logs: dict[str, list[float]] = {}
            with torch.inference_mode():
                for _ in range(p.num_steps_per_env):
                    actions = self.alg.act(obs)
                    obs, rew, done, extras = self.vec.step(actions)
                    self.alg.process_env_step(obs, rew, done, extras)
                    ep_return += rew.numpy()
                    finished = done.numpy().astype(bool)
                    returns.extend(ep_return[finished].tolist())
                    lengths.extend(self.env.finished_lengths.tolist())
                    ep_return[finished] = 0.0
                    for key, value in extras['log'].items():
                        logs.setdefault(key.lstrip('/'), []).append(float(value))
                self.alg.compute_returns(obs)
            t1 = time.perf_counter()
            losses = self.alg.update()
            t2 = time.perf_counter()
            self.iteration += 1
            collect_total += t1 - t0
            steps = p.num_steps_per_env * self.env.num
            row = {'iteration': self.iteration,
                   'mean_return': float(np.mean(returns)) if returns else float('nan'),
                   'mean_episode_s': (float(np.mean(lengths)) * self.env.dt
                                      if lengths else float('nan')),
                   'steps_per_s': steps / (t2 - t0), 'collect_steps_per_s': steps / (t1 - t0),
                   'collect_s': t1 - t0, 'learn_s': t2 - t1,
                   **{k: float(np.mean(v)) for k, v in logs.items()},
                   **{f'loss/{k}': float(v) for k, v in losses.items()}}
            if p.eval_interval and (self.iteration % p.eval_interval == 0
                                    or self.iteration == p.max_iterations):
                row.update(self.held_out_tracking())
            for key, value in row.items():
                if key != 'iteration' and math.isfinite(value):
                    writer.add_scalar(key, value, self.iteration)
            self._append_history(history_path, row)
            done_iters = self.iteration - start_iter
            remaining = p.max_iterations - self.iteration
            eta = (time.perf_counter() - t_start) / done_iters * remaining
            if self.iteration % progress_every == 0 or self.iteration == p.max_iterations:
                LOG.info('%s it %d/%d | return %.3f | episode %.1f s | %.0f steps/s | '
                         'decap %.3f | ETA %s', self.dir.name, self.iteration, p.max_iterations,
                         row['mean_return'], row['mean_episode_s'], row['steps_per_s'],
                         self.env.decay, _format_eta(eta))
            if self.iteration % p.save_interval == 0:
                self.save()
            summary = row
        writer.close()
        self.save('final.pt')
        steps = (self.iteration - start_iter) * p.num_steps_per_env * self.env.num
        physics_s = self.env.physics_s - physics_start
        summary = {**summary, 'iterations': self.iteration,
                   'wall_s': time.perf_counter() - t_start,
                   'collect_steps_per_s_mean': steps / collect_total if collect_total
                   else float('nan'),
                   # The ceiling in this very run: the same steps had they cost physics only.
                   'physics_ceiling_steps_per_s': steps / physics_s if physics_s
                   else float('nan')}
        summary['fraction_of_ceiling'] = (summary['collect_steps_per_s_mean']
                                          / summary['physics_ceiling_steps_per_s'])
        (self.dir / 'summary.json').write_text(json.dumps(summary, indent=2, default=float))
        return summary

    def held_out_tracking(self) -> dict[str, float]:
        """Commanded vs achieved velocity of the current actor on the held-out set."""
        started = time.perf_counter()
        result = hold_commands(torch_policy(self.alg.get_policy()), HELD_OUT_COMMANDS,
                               hold_s=EVAL_HOLD_S, base=self.stage.env, seed=7)
        summary = held_out_summary(result)
        LOG.info('%s it %d held-out tracking: vx %.2f vy %.2f wz %.2f of the command, '
                 'yaw drift %.3f rad/s, %.0f%% within tolerance (%.1f s)', self.dir.name,
                 self.iteration, summary['eval/tracking_ratio_vx'],
                 summary['eval/tracking_ratio_vy'], summary['eval/tracking_ratio_wz'],
                 summary['eval/yaw_drift'], 100 * summary['eval/within_tolerance'],
                 time.perf_counter() - started)
        return summary

    @staticmethod
    def _append_history(path: pathlib.Path, row: dict) -> None:
        """Append ``row``; a key the header lacks (the first ``eval/*`` row) rewrites the
        file under the extended header, so every column keeps its name."""
        header: list[str] = []
        if path.exists():
            with path.open() as f:
                header = next(csv.reader(f), [])
        new = [k for k in row if k not in header]
        if new and header:
            with path.open() as f:
                old_rows = list(csv.reader(f))[1:]
            header += new
            with path.open('w', newline='') as f:
                writer = csv.writer(f)
                writer.writerow(header)
                writer.writerows(r + [''] * (len(header) - len(r)) for r in old_rows)
        elif new:
            header = list(row)
            with path.open('w', newline='') as f:
                csv.writer(f).writerow(header)
        with path.open('a', newline='') as f:
            csv.DictWriter(f, fieldnames=header, extrasaction='ignore').writerow(row)
