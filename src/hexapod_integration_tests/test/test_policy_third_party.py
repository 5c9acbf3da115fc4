"""A third party runs the shipped policy from the design document and the ONNX metadata alone.

Nothing here imports the project's observation, runner or actuator code: the observation
(docs/design.md §4), the torque clip and the servo's torque-speed envelope are written
out again from their formulas, with every number read from the file's ``metadata_props``.
The torques must equal what ``policy_node``'s controller computes for the same inputs.
"""

import json
import math
import pathlib

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from hexapod_policy.contract import PolicyContract
from hexapod_policy.controller import PolicyController
from hexapod_policy.runner import PolicyRunner
from workspace_root import REPO_ROOT

MODEL = REPO_ROOT / 'src' / 'hexapod_policy' / 'hexapod_policy' / 'models' / 'policy.onnx'
#: The servo model a file without ``hexapod.servo_model`` was trained with (design §4):
#: the stall torque is the torque limit, the no-load speed 43 rpm.
DEFAULT_NO_LOAD_SPEED = 43.0 * 2.0 * math.pi / 60.0


def _meta(path: pathlib.Path) -> dict:
    return {p.key: json.loads(p.value) for p in onnx.load(str(path)).metadata_props
            if p.key.startswith('hexapod.')}


def _gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """World (0, 0, -1) in the body frame: R(q)^T (0, 0, -1)."""
    w, x, y, z = quat_wxyz / np.linalg.norm(quat_wxyz)
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return rot.T @ np.array([0.0, 0.0, -1.0])


class ThirdPartyPolicy:
    """The policy as docs/design.md §4 describes it, numbers from the metadata."""

    def __init__(self, path: pathlib.Path) -> None:
        m = _meta(path)
        self.scale = np.array(m['hexapod.obs_scale'])
        self.clip = float(m['hexapod.obs_clip'])
        self.default = np.array(m['hexapod.default_joint_pos'])
        self.action_scale = float(m['hexapod.action_scale'])
        self.limit = np.array(m['hexapod.torque_limit'])
        self.dphase = float(m['hexapod.control_period']) / float(m['hexapod.gait_period'])
        servo = m.get('hexapod.servo_model', {'stall_torque': float(self.limit[0]),
                                              'no_load_speed': DEFAULT_NO_LOAD_SPEED,
                                              'torque_speed_envelope': True})
        self.stall = float(servo['stall_torque'])
        self.w0 = float(servo['no_load_speed'])
        self.envelope = bool(servo['torque_speed_envelope'])
        self.session = ort.InferenceSession(str(path), providers=['CPUExecutionProvider'])
        self.phase = 0.0
        self.prev = np.zeros(18)

    def step(self, gyro, quat, cmd, q, qd) -> np.ndarray:
        clock = [math.sin(2 * math.pi * self.phase), math.cos(2 * math.pi * self.phase)]
        obs = np.concatenate([gyro, _gravity(quat), cmd, q - self.default, qd, self.prev, clock])
        obs = np.clip(obs * self.scale, -self.clip, self.clip).astype(np.float32)
        a = self.session.run(['actions'], {'obs': obs[None, :]})[0][0]
        tau = np.clip(self.action_scale * a, -self.limit, self.limit)
        if self.envelope:
            hi = np.clip(self.stall * (1 - qd / self.w0), 0, self.stall)
            lo = np.clip(self.stall * (-1 - qd / self.w0), -self.stall, 0)
            tau = np.clip(tau, lo, hi)
        self.prev = tau
        self.phase = (self.phase + self.dphase) % 1.0
        return tau


@pytest.mark.skipif(not MODEL.exists(), reason='no shipped policy')
def test_the_design_and_the_metadata_reproduce_the_shipped_policys_torques() -> None:
    third = ThirdPartyPolicy(MODEL)
    contract = PolicyContract.build(control_period=1.0 / 50.0)
    runner = PolicyRunner(MODEL, contract)
    ours = PolicyController(runner, contract.control_period, contract.gait_period,
                            np.asarray(contract.torque_limit),
                            stall_torque=third.stall, no_load_speed=third.w0,
                            torque_speed_limit=third.envelope)
    rng = np.random.default_rng(5)
    enveloped = 0
    for _ in range(60):
        quat = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0, 0.1, 4)
        quat /= np.linalg.norm(quat)
        gyro, cmd = rng.normal(0, 0.3, 3), rng.uniform(-1, 1, 3) * [0.2, 0.1, 0.5]
        q = third.default + rng.normal(0, 0.2, 18)
        qd = rng.normal(0, 3.0, 18)
        want = third.step(gyro, quat, cmd, q, qd)
        assert ours.step(gyro[None], quat[None], cmd[None], q[None], qd[None]).value == 'ok'
        np.testing.assert_allclose(ours.tau, want, atol=1e-5)
        enveloped += int(np.any(np.abs(want) < np.abs(np.clip(
            third.action_scale * runner.actions[0], -third.limit, third.limit)) - 1e-6))
    assert enveloped > 0  # the samples reach the envelope, so its formula was compared
