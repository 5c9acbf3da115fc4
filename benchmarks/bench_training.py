"""Where a training rollout step goes: physics, environment, policy network, storage.

Builds stage 1 of the shipped curriculum (256 robots on 2 threads) and times, per policy
step of all robots, (1) ``HexapodBatchEnv.step`` with fixed actions (physics plus the
vectorised RTMG, rewards and observations) and the ``mujoco.batch`` stepping inside it
(the physics-only ceiling ``make train`` reports, measured the same way), and (2) the
whole rsl-rl collection step (``alg.act`` + adapter + env + ``process_env_step``), with
``alg.act`` timed on its own, for torch on 1 and on 2 threads. Figures depend on what
else runs on the machine; the load average is recorded with them.
"""

from __future__ import annotations

import logging
import os
import pathlib
import tempfile
import time

import numpy as np
import torch

from training.config import default_config
from training.runner import StageRunner

LOG = logging.getLogger('bench.training')
STEPS = 48  # two rollouts of 24 steps per measurement


def _env_only(runner: StageRunner) -> tuple[float, float]:
    """Seconds per env.step with zero torques, and of it inside mujoco.batch."""
    env = runner.env
    action = np.zeros((env.num, 18))
    physics0, start = env.physics_s, time.perf_counter()
    for _ in range(STEPS):
        env.step(action)
    return (time.perf_counter() - start) / STEPS, (env.physics_s - physics0) / STEPS


def _collection(runner: StageRunner) -> tuple[float, float]:
    """Seconds per collection step and of it in ``alg.act``, as the runner's loop does."""
    alg, vec = runner.alg, runner.vec
    obs = vec.get_observations()
    alg.train_mode()
    act_s = 0.0
    start = time.perf_counter()
    with torch.inference_mode():
        for k in range(STEPS):
            t0 = time.perf_counter()
            actions = alg.act(obs)
            act_s += time.perf_counter() - t0
            obs, rew, done, extras = vec.step(actions)
            alg.process_env_step(obs, rew, done, extras)
            if (k + 1) % runner.stage.ppo.num_steps_per_env == 0:
                alg.compute_returns(obs)
                alg.storage.clear()
    return (time.perf_counter() - start) / STEPS, act_s / STEPS


def main(out_dir: pathlib.Path) -> dict:
    stage = default_config().stages[0]
    runner = StageRunner(stage, pathlib.Path(tempfile.mkdtemp(prefix='bench_training_')), 1)
    n = runner.env.num
    env_s, physics_s = _env_only(runner)
    ceiling = n / physics_s
    figures: dict = {
        'num_envs': n, 'load_average_1min': os.getloadavg()[0],
        'physics_ms': 1e3 * physics_s, 'physics_ceiling_steps_per_s': ceiling,
        'env_step_ms': 1e3 * env_s, 'env_steps_per_s': n / env_s,
        'env_fraction_of_ceiling': n / env_s / ceiling,
    }
    for threads in (1, 2):
        torch.set_num_threads(threads)
        step_s, act_s = _collection(runner)
        figures[f'torch{threads}'] = {
            'collect_step_ms': 1e3 * step_s, 'act_ms': 1e3 * act_s,
            'collect_steps_per_s': n / step_s, 'fraction_of_ceiling': n / step_s / ceiling}
    torch.set_num_threads(2)
    LOG.info('ceiling %.0f steps/s; env alone %.1f ms/step (%.0f%%)', ceiling,
             figures['env_step_ms'], 100 * figures['env_fraction_of_ceiling'])
    for threads in (1, 2):
        f = figures[f'torch{threads}']
        LOG.info('torch %d thread(s): collect %.1f ms/step, act %.1f ms, %.0f steps/s = %.0f%% '
                 'of the ceiling', threads, f['collect_step_ms'], f['act_ms'],
                 f['collect_steps_per_s'], 100 * f['fraction_of_ceiling'])
    return figures
