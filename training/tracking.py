"""Command tracking as an operator sees it: commanded against achieved velocity, per axis.

A set of constant commands is held on robots stepped together in MuJoCo (the training
environment, no ROS); "achieved" is the body-frame velocity averaged over whole gait
cycles from ``settle_s`` after the command was set to the end of the hold (issue 10).
The same code serves the cheap held-out check that runs during training (``eval/*`` in
TensorBoard) and the full sweep of ``make eval`` (:mod:`training.evaluate`).

The policy is any batch function ``obs (N, 65) float32 -> actions (N, 18)``: the torch
actor during training, the ONNX file through ``PolicyRunner`` for a shipped policy.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from training.config import DecapConfig, EnvConfig, RewardConfig, TerrainConfig
from training.env import HexapodBatchEnv

PolicyFn = Callable[[np.ndarray], np.ndarray]

#: Tolerance floor of each axis: ``max(10 % of |command|, floor)`` (issue 10).
TOLERANCE_FLOOR = np.array([0.01, 0.01, 0.03])
TOLERANCE_FRACTION = 0.10

#: The held-out set logged during training: each axis alone, both signs, and two mixes.
HELD_OUT_COMMANDS = np.array([
    [0.05, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [-0.1, 0.0, 0.0],
    [0.0, 0.06, 0.0], [0.0, -0.06, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, -0.3],
    [0.1, 0.05, 0.0], [0.1, 0.0, 0.3],
])


@dataclasses.dataclass
class TrackingResult:
    """Per-robot outcome of holding one command."""

    commands: np.ndarray  #: (M, 3) commanded vx, vy, wz
    achieved: np.ndarray  #: (M, 3) body-frame velocity averaged over whole gait cycles
    fell: np.ndarray  #: (M,) bool, the robot fell (terminated) during the hold
    stalled: np.ndarray  #: (M,) bool, planar speed under ``stall_fraction`` of the command
    #: for ``stall_s`` without a break (translation commands only)
    torso_osc: np.ndarray  #: (M,) 2-norm of the RMS roll and pitch rates after settling

    def tolerance(self) -> np.ndarray:
        """(M, 3) allowed |achieved - commanded| per axis."""
        return np.maximum(TOLERANCE_FRACTION * np.abs(self.commands), TOLERANCE_FLOOR)

    def within(self) -> np.ndarray:
        """(M, 3) bool, each axis within its tolerance."""
        return np.abs(self.achieved - self.commands) <= self.tolerance()


def eval_config(num: int, hold_s: float, *, terrain: str = 'flat', rough_height: float = 0.05,
                terrain_seed: int = 0, randomized: bool = False, noise: bool = False,
                base: EnvConfig | None = None) -> EnvConfig:
    """An environment that holds one command per robot: no DecAP, no pushes."""
    base = base or EnvConfig()
    rand = dataclasses.replace(base.randomization, enabled=randomized, push_interval_s=0.0,
                               obs_noise_level=base.randomization.obs_noise_level if noise
                               else 0.0)
    return dataclasses.replace(
        base, num_envs=num, episode_s=hold_s + 1.0, decap=DecapConfig(enabled=False),
        randomization=rand if randomized else dataclasses.replace(rand, enabled=False),
        commands=dataclasses.replace(base.commands, resample_s=hold_s + 2.0),
        terrain=TerrainConfig(kind='flat' if terrain == 'flat' else 'rough',
                              rough_height=(rough_height, rough_height), curriculum_levels=1,
                              seed=terrain_seed))


def _stalled(speed: np.ndarray, target: np.ndarray, fraction: float, steps: int) -> np.ndarray:
    """(M,) True where ``speed`` (T, M) stays below ``fraction * target`` for ``steps``."""
    slow = speed < fraction * target[None, :]
    run = np.zeros(slow.shape[1], dtype=np.int64)
    longest = np.zeros_like(run)
    for row in slow:
        run = np.where(row, run + 1, 0)
        np.maximum(longest, run, out=longest)
    return (longest >= steps) & (target > 1e-6)


def hold_commands(policy: PolicyFn, commands: np.ndarray, *, hold_s: float = 10.0,
                  settle_s: float = 2.0, terrain: str = 'flat', rough_height: float = 0.05,
                  terrain_seed: int = 0, randomized: bool = False, noise: bool = False,
                  seed: int = 0, stall_fraction: float = 0.2, stall_s: float = 2.0,
                  base: EnvConfig | None = None, same_robots: int = 0) -> TrackingResult:
    """Hold ``commands`` (M, 3), one robot each, for ``hold_s``; measure the tracking.
    With ``randomized`` and ``same_robots`` = R the rows are R robots per command (R
    consecutive rows) and every command is held by the same R robots
    (``HexapodBatchEnv.share_physics``); with 0 each row draws a robot of its own."""
    commands = np.asarray(commands, dtype=np.float64).reshape(-1, 3)
    cfg = eval_config(len(commands), hold_s, terrain=terrain, rough_height=rough_height,
                      terrain_seed=terrain_seed, randomized=randomized, noise=noise, base=base)
    env = HexapodBatchEnv(cfg, RewardConfig(weights={}), seed=seed)
    if randomized and same_robots:
        env.share_physics(same_robots)
    env.episode_steps[:] = 0
    env.command[:] = commands
    env.cmd_steps[:] = 0
    steps = int(round(hold_s / env.dt))
    cycle = max(1, int(round(env.rtmg.params.gait_period / env.dt)))
    start = int(round(settle_s / env.dt))
    start += (steps - start) % cycle  # whole gait cycles up to the end of the hold
    vel = np.zeros((steps, env.num, 5))
    fell = np.zeros(env.num, dtype=bool)
    obs = env._observe().copy()
    for t in range(steps):
        obs, _, done, extras = env.step(policy(obs))
        obs = obs.copy()
        vel[t, :, :2] = env.last_lin_body[:, :2]
        vel[t, :, 2] = env.last_ang_body[:, 2]
        vel[t, :, 3:] = env.last_ang_body[:, :2]
        fell |= done & ~extras['time_outs']
        env.command[:] = commands  # a fallen robot is reset with a new command: undo it
    window = vel[start:]
    achieved = window[:, :, :3].mean(axis=0)
    kernel = np.ones(cycle) / cycle
    planar = np.linalg.norm(window[:, :, :2], axis=2)
    smooth = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode='valid'), 0, planar)
    stalled = _stalled(smooth, np.linalg.norm(commands[:, :2], axis=1), stall_fraction,
                       int(round(stall_s / env.dt)))
    osc = np.hypot(*np.sqrt(np.mean(window[:, :, 3:] ** 2, axis=0)).T)
    return TrackingResult(commands, achieved, fell, stalled, osc)


def ratio(achieved: np.ndarray, commands: np.ndarray, axis: int) -> float:
    """Mean achieved/commanded along ``axis`` over the commands that move on it."""
    moving = np.abs(commands[:, axis]) > 1e-9
    if not moving.any():
        return float('nan')
    return float(np.mean(achieved[moving, axis] / commands[moving, axis]))


def pure_translation(commands: np.ndarray) -> np.ndarray:
    """(M,) bool: commands that ask for no turn and some translation."""
    return (np.abs(commands[:, 2]) < 1e-9) & (np.linalg.norm(commands[:, :2], axis=1) > 1e-9)


def held_out_summary(result: TrackingResult) -> dict[str, float]:
    """The ``eval/*`` scalars logged during training."""
    c, a = result.commands, result.achieved
    translation = pure_translation(c)
    return {
        'eval/tracking_ratio_vx': ratio(a, c, 0),
        'eval/tracking_ratio_vy': ratio(a, c, 1),
        'eval/tracking_ratio_wz': ratio(a, c, 2),
        'eval/yaw_drift': float(np.max(np.abs(a[translation, 2]))) if translation.any()
        else float('nan'),
        'eval/within_tolerance': float(np.mean(result.within().all(axis=1))),
        'eval/fall_rate': float(np.mean(result.fell)),
    }


def torch_policy(actor) -> PolicyFn:
    """A batch policy function over an rsl-rl actor (normaliser + MLP, mean action)."""
    import torch

    module = actor.as_onnx(verbose=False).to('cpu').eval()

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return module(torch.from_numpy(np.ascontiguousarray(obs, np.float32))).numpy()
    return act


def onnx_policy(path, contract) -> PolicyFn:
    """A batch policy function over an ONNX file, row by row through ``PolicyRunner``
    (the node's own runner: same clipping, same contract check)."""
    from hexapod_policy.runner import PolicyRunner

    runner = PolicyRunner(path, contract)

    def act(obs: np.ndarray) -> np.ndarray:
        out = np.empty((obs.shape[0], runner.actions.shape[1]))
        for i, row in enumerate(obs):
            runner.obs[0] = row
            runner.run()
            out[i] = runner.actions[0]
        return out
    return act
