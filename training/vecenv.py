"""rsl-rl ``VecEnv`` adapter over :class:`training.env.HexapodBatchEnv` (numpy <-> torch)."""

from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hexapod_policy.observation import ACTION_DIM
from training.env import HexapodBatchEnv


class RslVecEnv(VecEnv):
    """Presents the numpy batch environment to rsl-rl's PPO on the CPU.

    The actor sees the 65-dim policy observation (group ``policy``), the deployed
    policy's only input. With ``privileged`` the critic also gets group ``privileged``
    (``HexapodBatchEnv.privileged``), an asymmetric critic that costs the robot nothing.
    """

    def __init__(self, env: HexapodBatchEnv, cfg: object | None = None,
                 privileged: bool = False) -> None:
        self.env = env
        self.with_privileged = privileged
        self.num_envs = env.num
        self.num_actions = ACTION_DIM
        self.max_episode_length = env.max_episode_steps
        self.device = 'cpu'
        self.cfg = cfg if cfg is not None else {}
        self.episode_length_buf = torch.from_numpy(env.episode_steps)

    def _obs(self, obs: np.ndarray) -> TensorDict:
        groups = {'policy': torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).clone()}
        if self.with_privileged:
            groups['privileged'] = torch.from_numpy(self.env.privileged())
        return TensorDict(groups, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        return self._obs(self.env._observe())

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        obs, rew, done, extras = self.env.step(actions.detach().cpu().numpy())
        self.episode_length_buf = torch.from_numpy(self.env.episode_steps)
        extras = {'time_outs': torch.from_numpy(extras['time_outs']),
                  'log': {f'/{k}': v for k, v in extras['log'].items()}}
        return (self._obs(obs), torch.from_numpy(rew.astype(np.float32)),
                torch.from_numpy(done.astype(np.int64)), extras)
