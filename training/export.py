"""Export a trained actor to the ONNX contract of docs/design.md §4 and check it.

The file holds the empirical observation normaliser, the MLP and the deterministic
(mean) action, input ``obs`` [1, 65] float32, output ``actions`` [1, 18], and the contract
metadata that ``policy_node`` validates at start-up, plus free-form training facts.
"""

from __future__ import annotations

import json
import pathlib
from typing import TYPE_CHECKING, Mapping

import numpy as np
import onnx
import onnxruntime as ort
import torch

from hexapod_description.constants import SERVO_NO_LOAD_SPEED, TORQUE_LIMIT
from hexapod_policy.contract import PolicyContract, TrainedFor, write_metadata
from hexapod_policy.observation import OBS_DIM
from hexapod_rtmg.params import RtmgParams
from training.config import EnvConfig

if TYPE_CHECKING:
    from rsl_rl.models import MLPModel

#: Largest allowed |torch - onnxruntime| difference of the exported actions (issue 5).
EXPORT_TOLERANCE = 1e-5


def contract_for(env: EnvConfig, rtmg: RtmgParams | None = None) -> PolicyContract:
    """The contract a policy trained with ``env`` satisfies."""
    gait = (rtmg or RtmgParams()).gait_period
    limit = np.minimum(TORQUE_LIMIT, env.torque_limit)
    return PolicyContract.build(action_scale=env.action_scale, torque_limit=limit,
                                control_period=env.control_dt, gait_period=gait)


def trained_for(env: EnvConfig) -> TrainedFor:
    """The command range and servo model a policy trained with ``env`` expects."""
    c = env.commands
    vx, vy, wz = (float(max(abs(lo), abs(hi)))
                  for lo, hi in (c.vx_range, c.vy_range, c.wz_range))
    return TrainedFor(command_limit=(vx, vy, wz),
                      stall_torque=float(env.torque_limit), no_load_speed=SERVO_NO_LOAD_SPEED,
                      torque_speed_envelope=bool(env.torque_speed_limit))


def export_actor(actor: MLPModel, path: pathlib.Path, contract: PolicyContract,
                 extra: Mapping[str, object] | None = None,
                 limits: TrainedFor | None = None) -> pathlib.Path:
    """Write ``actor`` (an rsl-rl MLPModel) to ``path`` with the contract metadata
    (and, with ``limits``, the command range and servo model it was trained for)."""
    module = actor.as_onnx(verbose=False).to('cpu').eval()
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(module, (torch.zeros(1, OBS_DIM),), str(path), export_params=True,
                      opset_version=18, input_names=['obs'], output_names=['actions'],
                      dynamo=False)
    proto = onnx.load(str(path))
    write_metadata(proto, contract,
                   {f'training.{k}': json.dumps(v) for k, v in (extra or {}).items()},
                   trained_for=limits)
    onnx.checker.check_model(proto)
    onnx.save(proto, str(path))
    return path


def max_export_error(actor: MLPModel, path: pathlib.Path, samples: int = 256,
                     seed: int = 0) -> float:
    """Max |torch - onnxruntime| over random observations (deterministic actions)."""
    module = actor.as_onnx(verbose=False).to('cpu').eval()
    rng = np.random.default_rng(seed)
    obs = rng.normal(0.0, 1.0, (samples, OBS_DIM)).astype(np.float32)
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=['CPUExecutionProvider'])
    worst = 0.0
    with torch.inference_mode():
        for row in obs:
            x = row[None, :]
            want = module(torch.from_numpy(x)).numpy()
            got = session.run(['actions'], {'obs': x})[0]
            worst = max(worst, float(np.max(np.abs(want - got))))
    return worst
