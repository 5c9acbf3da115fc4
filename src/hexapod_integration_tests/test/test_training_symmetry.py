"""The left-right mirror of training.symmetry agrees with MuJoCo, the observation and the RTMG."""

import mujoco
import numpy as np
import pytest

from hexapod_description.constants import DEFAULT_JOINT_POS, NUM_JOINTS, NUM_LEGS
from hexapod_description.model import ModelIds, load_model
from hexapod_policy.observation import OBS_DIM, build_observation
from hexapod_rtmg.generator import Rtmg

torch = pytest.importorskip('torch')
tensordict = pytest.importorskip('tensordict')

from training.symmetry import (MIRROR_LEG, PRIVILEGED_DIM, mirror_actions,  # noqa: E402
                               mirror_augmentation, mirror_obs, mirror_privileged)

#: The reflection y -> -y of world and body vectors.
FLIP_Y = np.array([1.0, -1.0, 1.0])


def _mirror_quat(quat: np.ndarray) -> np.ndarray:
    """A body orientation reflected in the world x-z plane (w, x, y, z)."""
    return quat * np.array([1.0, -1.0, 1.0, -1.0])


def _feet_in_body(model, data, ids, q: np.ndarray) -> np.ndarray:
    data.qpos[:] = model.key_qpos[0]
    data.qpos[ids.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    torso = ids.torso_body
    rot = data.xmat[torso].reshape(3, 3)
    return (data.site_xpos[ids.foot_site] - data.xpos[torso]) @ rot


def test_mirrored_joint_angles_put_every_foot_at_its_mirror_image() -> None:
    model = load_model('robot')
    data = mujoco.MjData(model)
    ids = ModelIds.from_model(model)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = DEFAULT_JOINT_POS + rng.uniform(-0.6, 0.6, NUM_JOINTS)
        feet = _feet_in_body(model, data, ids, q)
        mirrored = _feet_in_body(model, data, ids, mirror_actions(q))
        np.testing.assert_allclose(mirrored[MIRROR_LEG], feet * FLIP_Y, atol=1e-9)


def test_the_observation_of_a_mirrored_state_is_the_mirrored_observation() -> None:
    rng = np.random.default_rng(1)
    n = 32
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    gyro = rng.normal(size=(n, 3))
    cmd = rng.uniform(-0.2, 0.2, (n, 3))
    q = DEFAULT_JOINT_POS + rng.uniform(-0.5, 0.5, (n, NUM_JOINTS))
    qd = rng.normal(size=(n, NUM_JOINTS))
    tau = rng.uniform(-3, 3, (n, NUM_JOINTS))
    phase = rng.random(n)
    obs = build_observation(gyro, quat, cmd, q, qd, tau, phase)
    mirrored = build_observation(gyro * [-1, 1, -1], _mirror_quat(quat), cmd * [1, -1, -1],
                                 mirror_actions(q), mirror_actions(qd), mirror_actions(tau),
                                 (phase + 0.5) % 1.0)
    np.testing.assert_allclose(mirrored, mirror_obs(obs), atol=1e-5)
    np.testing.assert_allclose(mirror_obs(mirror_obs(obs)), obs)


def test_the_rtmg_walks_a_mirrored_command_with_mirrored_references() -> None:
    rtmg = Rtmg(num=64)
    rng = np.random.default_rng(2)
    phase = rng.random(64)
    cmd = rng.uniform(-1, 1, (64, 3)) * [0.2, 0.1, 0.5]
    ref = rtmg.evaluate(phase, cmd)
    mirrored = rtmg.evaluate((phase + 0.5) % 1.0, cmd * [1, -1, -1])
    np.testing.assert_allclose(mirrored.q_ref, mirror_actions(ref.q_ref), atol=1e-9)
    np.testing.assert_allclose(mirrored.qd_ref, mirror_actions(ref.qd_ref), atol=1e-9)
    np.testing.assert_allclose(mirrored.foot_pos[:, MIRROR_LEG], ref.foot_pos * FLIP_Y,
                               atol=1e-9)


def test_the_rsl_rl_hook_appends_the_mirror_image_of_every_group() -> None:
    obs = torch.randn(5, OBS_DIM)
    priv = torch.randn(5, PRIVILEGED_DIM)
    actions = torch.randn(5, NUM_JOINTS)
    batch = tensordict.TensorDict({'policy': obs, 'privileged': priv}, batch_size=[5])
    out, act = mirror_augmentation(obs=batch, actions=actions)
    assert out.batch_size[0] == 10 and act.shape == (10, NUM_JOINTS)
    torch.testing.assert_close(out['policy'][:5], obs)
    torch.testing.assert_close(out['policy'][5:], mirror_obs(obs))
    torch.testing.assert_close(out['privileged'][5:], mirror_privileged(priv))
    torch.testing.assert_close(act[5:], mirror_actions(actions))
    assert mirror_augmentation(obs=None, actions=actions)[0] is None
    assert NUM_LEGS == len(MIRROR_LEG)
