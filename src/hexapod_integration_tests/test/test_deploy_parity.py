"""Training and deployment run the same robot: physics, then the whole policy loop.

The sim bridge's :class:`SimCore` (what ``make sim`` and ``make stairs`` drive through
ROS) and the training environment must be one physical system, and
:class:`PolicyController` (what ``policy_node`` runs each step) must turn that system's
readings into the torques training's loop would. Both are checked here without ROS, on
a nominal robot (randomisation ranges collapsed to the model's own values) with noise-free
sensors, so any difference is a modelling or bookkeeping difference, not chance.
"""

import dataclasses

import numpy as np
import pytest

from hexapod_description.constants import NUM_JOINTS, TORQUE_LIMIT
from hexapod_policy.config import default_model_path
from hexapod_policy.controller import PolicyController
from hexapod_policy.runner import PolicyRunner
from hexapod_sim_bridge.sim_core import SimConfig, SimCore

pytest.importorskip('torch')  # training.export (the deployed contract) needs torch

from training.config import (CommandConfig, DecapConfig, EnvConfig,  # noqa: E402
                             RandomizationConfig, RewardConfig)
from training.env import HexapodBatchEnv  # noqa: E402
from training.export import contract_for  # noqa: E402

COMMAND = (0.1, 0.0, 0.0)


def _nominal_env(torque_speed_limit: bool) -> HexapodBatchEnv:
    """One training robot with the bridge's nominal physics, started from the home pose."""
    core = SimCore(SimConfig())
    foot = core.ids.foot_geom[0]
    friction = float(core.model.geom_friction[foot, 0])
    softness = float(core.model.geom_solref[foot, 0])
    rand = RandomizationConfig(
        motor_strength=(1.0, 1.0), joint_friction=(1.0, 1.0), armature=(1.0, 1.0),
        damping=(1.0, 1.0), contact_friction=(friction, friction),
        contact_softness=(softness, softness), base_mass_delta=(0.0, 0.0),
        com_shift=(0.0, 0.0), obs_noise_level=0.0, push_interval_s=0.0)
    commands = CommandConfig(vx_range=(COMMAND[0],) * 2, vy_range=(COMMAND[1],) * 2,
                             wz_range=(COMMAND[2],) * 2, standing_prob=0.0, resample_s=1e3)
    cfg = dataclasses.replace(EnvConfig(), num_envs=1, episode_s=60.0, randomization=rand,
                              commands=commands, decap=DecapConfig(enabled=False),
                              torque_speed_limit=torque_speed_limit)
    env = HexapodBatchEnv(cfg, RewardConfig(weights={}), seed=0)
    env.episode_steps[:] = 0
    env.qpos[0] = core.data.qpos  # the bridge's start: home keyframe, yaw 0
    env.qvel[0] = 0.0
    env.batch.forward(np.arange(1))
    env.rtmg.clock.phase[:] = 0.0  # the controller's gait starts at phase 0
    return env


def _sim_core() -> SimCore:
    """The bridge's physics with exact sensors and no envelope of its own (sim_policy.yaml)."""
    return SimCore(SimConfig(torque_speed_envelope=False, hold_home_until_command=False))


def _torso(core: SimCore) -> np.ndarray:
    truth = core.ground_truth()
    return np.concatenate([truth.position, truth.orientation])


def _env_torso(env: HexapodBatchEnv) -> np.ndarray:
    a = env.ids.root_qpos_adr
    return env.qpos[0, a:a + 7].copy()


def test_the_same_torques_move_the_training_robot_and_the_bridge_robot_alike() -> None:
    env, core = _nominal_env(torque_speed_limit=False), _sim_core()
    np.testing.assert_allclose(_env_torso(env), _torso(core), atol=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(50):  # 1 s of a PD-like push-and-hold torque with noise
        q = core.joint_reading().position
        tau = np.clip(5.0 * (core._home - q) + rng.normal(0.0, 0.8, NUM_JOINTS),
                      -TORQUE_LIMIT, TORQUE_LIMIT)
        env.step(tau[None, :].copy())
        core.apply_effort(tau)
        core.step_control_period()
    np.testing.assert_allclose(_env_torso(env), _torso(core), atol=1e-6)
    np.testing.assert_allclose(env.qpos[0, env.ids.qpos_adr], core.joint_reading().position,
                               atol=1e-6)


@pytest.fixture(scope='module')
def shipped_runs() -> dict[str, np.ndarray]:
    """The shipped policy for 8 s at 0.1 m/s in training's loop and in the controller's."""
    model = default_model_path()
    env = _nominal_env(torque_speed_limit=True)
    runner = PolicyRunner(model, contract_for(env.cfg))
    obs = env._observe().copy()
    env_tau, env_v = [], []
    for _ in range(400):
        runner.obs[0] = obs[0]
        runner.run()
        obs = env.step(runner.actions.astype(np.float64))[0].copy()
        env_tau.append(env.prev_torque[0].copy())
        env_v.append(env.last_lin_body[0, 0])
    core = _sim_core()
    controller = PolicyController(PolicyRunner(model, contract_for(env.cfg)), env.dt,
                                  env.rtmg.params.gait_period, TORQUE_LIMIT)
    cmd = np.array([COMMAND])
    core_tau, core_v = [], []
    for _ in range(400):
        j, imu = core.joint_reading(), core.imu_reading()
        controller.step(imu.angular_velocity[None], imu.orientation[None], cmd,
                        j.position[None], j.velocity[None])
        core.apply_effort(controller.tau)
        core_tau.append(controller.tau.copy())
        core.step_control_period()
        core_v.append(core.ground_truth().linear_velocity_body[0])
    return {'env_tau': np.array(env_tau), 'core_tau': np.array(core_tau),
            'env_v': np.array(env_v), 'core_v': np.array(core_v)}


def test_the_controller_answers_the_bridge_with_the_torques_training_would(
        shipped_runs: dict[str, np.ndarray]) -> None:
    # Step for step at first: the same observation, phase, envelope and feedback.
    np.testing.assert_allclose(shipped_runs['core_tau'][:25], shipped_runs['env_tau'][:25],
                               atol=1e-3)


def test_the_shipped_policy_walks_as_fast_on_the_bridge_physics_as_in_training(
        shipped_runs: dict[str, np.ndarray]) -> None:
    # Contacts make long runs drift apart in detail; the gait's speed must not.
    env_speed = shipped_runs['env_v'][100:].mean()
    core_speed = shipped_runs['core_v'][100:].mean()
    assert env_speed > 0.03, f'the shipped policy does not walk in training ({env_speed})'
    assert abs(core_speed - env_speed) < 0.01, (core_speed, env_speed)
