"""The batched MuJoCo environment: N hexapods in one ``mujoco.batch.Batch``.

Everything per step is vectorised over the robots: the RTMG references, the DecAP prior,
observations (built by ``hexapod_policy.observation``, the module ``policy_node`` uses),
rewards, terminations, resets and domain randomisation. No Python loop runs over robots.

Torques: the policy's ``tau = clip(action_scale * a, -tau_max, tau_max)`` (optionally
through the servo's torque-speed curve) is held over the control period, as the real
driver holds a goal current. The DecAP prior ``d (Kp (q_ref - q) + Kd (qd_ref - qd))``,
``d = gamma^(t/k)``, runs at physics rate inside MuJoCo: each actuator is an affine
``general`` actuator whose ``ctrl`` carries ``tau + d (Kp q_ref + Kd qd_ref)`` and whose
bias is ``-d Kp q - d Kd qd``; its force range clips the sum to the torque limit.
"""

from __future__ import annotations

import logging
import math
import time

import mujoco
import mujoco.batch
import numpy as np

from hexapod_description.constants import (DEFAULT_JOINT_POS, LEG_NAMES, NUM_JOINTS, NUM_LEGS,
                                           SERVO_NO_LOAD_SPEED)
from hexapod_description.frames import heading_to_world
from hexapod_description.model import ModelIds, home_qpos, torque_speed_limit
from hexapod_policy.observation import (DEFAULT_SPEC, OBS_DIM, ObservationSpec, add_noise,
                                        build_observation, quat_rotate_inverse,
                                        quat_to_projected_gravity)
from hexapod_rtmg.generator import Rtmg
from hexapod_rtmg.params import RtmgParams
from training.config import EnvConfig, RewardConfig
from training.rewards import RewardState, check_weights, compute_rewards
from training.terrain import build_terrain

LOG = logging.getLogger('training.env')


def decap_decay(global_step: int | float, gamma: float, k: float) -> float:
    """``gamma^(t/k)``: the weight of the DecAP prior after ``t`` policy steps."""
    return float(gamma ** (global_step / k))


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """Quaternion (N, 4) of a pure yaw (N,) (w, x, y, z)."""
    out = np.zeros((yaw.shape[0], 4))
    out[:, 0] = np.cos(yaw / 2)
    out[:, 3] = np.sin(yaw / 2)
    return out


class HexapodBatchEnv:
    """N robots, a 50 Hz policy step, MuJoCo at the model's timestep.

    Args:
        config: environment settings.
        rewards: reward weights.
        seed: seeds the command sampler, randomisation, noise and resets.
        obs_spec: observation scales and noise (the policy_node's spec by default).
    """

    def __init__(self, config: EnvConfig, rewards: RewardConfig, seed: int = 0,
                 obs_spec: ObservationSpec = DEFAULT_SPEC,
                 rtmg_params: RtmgParams | None = None) -> None:
        check_weights(rewards)
        self.cfg = config
        self.reward_cfg = rewards
        self.obs_spec = obs_spec
        self.rng = np.random.default_rng(seed)
        self.num = n = config.num_envs
        self.terrain = build_terrain(config.terrain)
        model = self.terrain.model
        self.ids = ids = ModelIds.from_model(model)
        self.substeps = int(round(config.control_dt / model.opt.timestep))
        if not math.isclose(self.substeps * model.opt.timestep, config.control_dt):
            raise ValueError(f'control_dt {config.control_dt} is not a multiple of the '
                             f'physics timestep {model.opt.timestep}')
        self._configure_actuators(model)
        self.model = model
        self.batch = mujoco.batch.Batch(model, n, config.num_threads)
        self.home = home_qpos(model)
        self._home_key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, 'home')
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind('qpos'), b.bind('qvel'), b.bind('ctrl')
        self.sensordata = b.bind('sensordata')
        self.site_xpos = b.bind('site_xpos')
        self.cfrc_ext = b.bind('cfrc_ext')
        self._bias = b.expand('actuator_biasprm')
        self._gear = b.expand('actuator_gear')
        self._nominal = {name: getattr(model, name).copy() for name in (
            'dof_frictionloss', 'dof_armature', 'dof_damping', 'geom_friction',
            'geom_solref', 'body_mass', 'body_ipos')}
        self._dr = {name: b.expand(name) for name in self._nominal}
        #: foot sites sit at the sphere centres: clearance is measured from the bottom
        self._foot_radius = model.geom_size[self.ids.foot_geom, 0]
        self._touch_adr = np.array([model.sensor_adr[mujoco.mj_name2id(
            model, mujoco.mjtObj.mjOBJ_SENSOR, f'{leg}_foot_touch')]
            for leg in LEG_NAMES])
        leg_link_bodies = np.unique(model.geom_bodyid[ids.leg_link_geoms])
        tibias = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f'{leg}_tibia')
                  for leg in LEG_NAMES]
        #: coxa and femur bodies: the tibia body also carries the foot, so it is excluded
        self._link_bodies = np.setdiff1d(leg_link_bodies, tibias)
        self.rtmg = Rtmg(rtmg_params or RtmgParams(), n)
        self.dt = config.control_dt
        self.max_episode_steps = int(round(config.episode_s / self.dt))
        self.global_step = 0
        #: Wall seconds spent inside ``mujoco.batch`` stepping: the physics-only ceiling of
        #: a run is its step count over this (same model, N, threads and robot states).
        self.physics_s = 0.0
        self.episode_steps = np.zeros(n, dtype=np.int64)
        self.command = np.zeros((n, 3))
        self.cmd_steps = np.zeros(n, dtype=np.int64)
        #: w_z - w_cmd low-pass filtered (``RewardState.yaw_error_filtered``), 0 at each command
        self.yaw_error_lp = np.zeros(n)
        self.action = np.zeros((n, NUM_JOINTS))
        self.last_action = np.zeros((n, NUM_JOINTS))
        self.last_last_action = np.zeros((n, NUM_JOINTS))
        self.prev_torque = np.zeros((n, NUM_JOINTS))
        self.last_qvel = np.zeros((n, NUM_JOINTS))
        self.last_foot_world = np.zeros((n, NUM_LEGS, 3))
        self.strength = np.ones((n, NUM_JOINTS))
        self.level = np.zeros(n, dtype=np.int64)
        top = min(config.terrain.initial_level_max, self.terrain.levels - 1)
        if top > 0:  # drawn only then: earlier stages keep their random streams
            self.level[:] = self.rng.integers(0, top + 1, n)
        self.column = np.zeros(n, dtype=np.int64)
        self.start_xy = np.zeros((n, 2))
        self.walked_cmd = np.zeros(n)
        self.push_countdown = np.full(n, np.inf)
        self.obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        self.finished_lengths = np.zeros(0, dtype=np.int64)
        self.episode_sums: dict[str, np.ndarray] = {k: np.zeros(n) for k in rewards.weights}
        #: physics steps each robot's new torque waits (EnvConfig.action_latency_s)
        self.latency_steps = np.zeros(n, dtype=np.int64)
        self.reset(np.arange(n))
        # Spread the first time-outs over an episode so updates see finished episodes
        # every iteration rather than all robots ending together (rsl-rl's random init).
        self.episode_steps[:] = self.rng.integers(0, self.max_episode_steps, n)

    # --- set-up -----------------------------------------------------------------------
    def _configure_actuators(self, model: mujoco.MjModel) -> None:
        """Turn the motors into affine PD-capable actuators clipped in force, not ctrl."""
        act = self.ids.actuator
        model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_gainprm[act, 0] = 1.0
        model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_biasprm[act, :3] = 0.0
        model.actuator_ctrllimited[act] = 0
        model.actuator_forcelimited[act] = 1
        model.actuator_forcerange[act] = [-self.cfg.torque_limit, self.cfg.torque_limit]

    # --- properties rsl_rl and the runner read --------------------------------------------
    @property
    def decay(self) -> float:
        """Current DecAP weight (0 when the prior is disabled)."""
        d = self.cfg.decap
        return decap_decay(self.global_step, d.gamma, d.k) if d.enabled else 0.0

    # --- state read-out -------------------------------------------------------------------
    def _joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.qpos[:, self.ids.qpos_adr], self.qvel[:, self.ids.dof_adr]

    def _root(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a, v = self.ids.root_qpos_adr, self.ids.root_dof_adr
        pos = self.qpos[:, a:a + 3]
        quat = self.qpos[:, a + 3:a + 7]
        lin_world = self.qvel[:, v:v + 3]
        ang_body = self.qvel[:, v + 3:v + 6]
        return pos, quat, lin_world, ang_body

    def _observe(self) -> np.ndarray:
        q, qd = self._joint_state()
        sd = self.sensordata
        gyro = sd[:, self.ids.imu_gyro_adr:self.ids.imu_gyro_adr + 3]
        quat = sd[:, self.ids.imu_quat_adr:self.ids.imu_quat_adr + 4]
        build_observation(gyro, quat, self.command, q, qd, self.prev_torque,
                          self.rtmg.phase, spec=self.obs_spec, out=self.obs)
        level = self.cfg.randomization.obs_noise_level
        if level > 0.0:
            add_noise(self.obs, self.rng, level=level, spec=self.obs_spec, out=self.obs)
        return self.obs

    def privileged(self) -> np.ndarray:
        """The critic's privileged state (N, PRIVILEGED_DIM), ``training.symmetry`` order:
        body velocity, torso height, foot contacts and clearances, foot friction, payload."""
        pos, quat, lin_world, _ = self._root()
        feet = self.site_xpos[:, self.ids.foot_site]
        ground = self.terrain.ground_height(feet[:, :, :2].reshape(-1, 2)).reshape(-1, NUM_LEGS)
        torso = self.ids.torso_body
        return np.concatenate([
            quat_rotate_inverse(quat, lin_world) * 2.0,
            (pos[:, 2:3] - self.terrain.ground_height(pos[:, :2])[:, None]) * 10.0,
            (self.sensordata[:, self._touch_adr] > 1e-3).astype(np.float64),
            np.clip((feet[:, :, 2] - ground - self._foot_radius) * 10.0, -1.0, 1.0),
            self._dr['geom_friction'][:, self.ids.foot_geom[0], :1],
            (self._dr['body_mass'][:, torso] - self._nominal['body_mass'][torso])[:, None],
        ], axis=1).astype(np.float32)

    # --- commands and randomisation ---------------------------------------------------------
    def _sample_commands(self, idx: np.ndarray) -> None:
        c = self.cfg.commands
        k = idx.size
        cmd = np.stack([self.rng.uniform(*c.vx_range, k), self.rng.uniform(*c.vy_range, k),
                        self.rng.uniform(*c.wz_range, k)], axis=1)
        single = np.flatnonzero(self.rng.random(k) < c.single_axis_prob)
        keep = self.rng.integers(0, 3, single.size)
        cmd[single] *= np.eye(3)[keep]
        small = np.flatnonzero(self.rng.random(k) < c.small_command_prob)
        cmd[small] *= self.rng.uniform(*c.small_command_scale, (small.size, 1))
        cmd[self.rng.random(k) < c.standing_prob] = 0.0
        if c.climb_course_prob > 0.0:  # drawn only then: older configs keep their streams
            course = (self.terrain.climbing[self.column[idx]]
                      & (self.rng.random(k) < c.climb_course_prob))
            m = int(course.sum())
            cmd[course] = np.stack([self.rng.uniform(*c.climb_course_vx, m), np.zeros(m),
                                    self.rng.uniform(*c.climb_course_wz, m)], axis=1)
        self.command[idx] = cmd
        self.cmd_steps[idx] = 0
        self.yaw_error_lp[idx] = 0.0

    def _randomize(self, idx: np.ndarray) -> None:
        r = self.cfg.randomization
        k = idx.size
        if not r.enabled:
            self._restore_nominal(idx)
            return
        u = self.rng.uniform
        act = self.ids.actuator
        self.strength[idx] = u(*r.motor_strength, (k, NUM_JOINTS))
        self._gear[idx[:, None], act[None, :], 0] = self.strength[idx]
        dofs = self.ids.dof_adr
        for name, scale in (('dof_frictionloss', r.joint_friction),
                            ('dof_armature', r.armature), ('dof_damping', r.damping)):
            nominal = self._nominal[name][dofs]
            self._dr[name][idx[:, None], dofs[None, :]] = nominal * u(*scale, (k, NUM_JOINTS))
        feet = self.ids.foot_geom
        self._dr['geom_friction'][idx[:, None], feet[None, :], 0] = u(
            *r.contact_friction, (k, 1))
        self._dr['geom_solref'][idx[:, None], feet[None, :], 0] = u(
            *r.contact_softness, (k, 1))
        torso = self.ids.torso_body
        self._dr['body_mass'][idx, torso] = (self._nominal['body_mass'][torso]
                                             + u(*r.base_mass_delta, k))
        ipos = self._nominal['body_ipos'][torso]
        self._dr['body_ipos'][idx, torso, :2] = ipos[:2] + u(*r.com_shift, (k, 2))
        self.batch.set_const(idx)

    def share_physics(self, robots: int) -> None:
        """Give robot ``i`` the randomised physics of robot ``i % robots``: rows that hold
        ``robots`` consecutive robots per command then hold the same robots for every
        command (an evaluation's left and right strafe on the same ten robots, not on ten
        each: their difference is the policy's, not the draw's). Lasts until a reset."""
        source = np.arange(self.num) % robots
        self.strength[:] = self.strength[source]
        self._gear[:] = self._gear[source]
        for field in self._dr.values():
            field[:] = field[source]
        self.batch.set_const(np.arange(self.num))

    def _restore_nominal(self, idx: np.ndarray) -> None:
        """Give robots ``idx`` the model's own physics (no randomisation)."""
        self.strength[idx] = 1.0
        self._gear[idx[:, None], self.ids.actuator[None, :], 0] = 1.0
        for name, nominal in self._nominal.items():
            self._dr[name][idx] = nominal
        self.batch.set_const(idx)

    # --- reset ------------------------------------------------------------------------------
    def _update_curriculum(self, idx: np.ndarray, fell: np.ndarray) -> None:
        if self.terrain.levels <= 1:
            return
        walked = np.linalg.norm(self._root()[0][idx, :2] - self.start_xy[idx], axis=1)
        promote = (walked > 0.5 * self.walked_cmd[idx]) & (self.walked_cmd[idx] > 0.5) & ~fell
        self.level[idx] = np.clip(self.level[idx] + promote - fell, 0, self.terrain.levels - 1)

    def reset(self, idx: np.ndarray, fell: np.ndarray | None = None) -> None:
        """Reset robots ``idx`` to the home pose at a random yaw, new command and physics."""
        if idx.size == 0:
            return
        if fell is not None:
            self._update_curriculum(idx, fell)
        k = idx.size
        self._randomize(idx)
        self.batch.reset(idx, keyframe=self._home_key, stage=mujoco.mjtStage.mjSTAGE_NONE)
        a = self.ids.root_qpos_adr
        self.column[idx] = self.rng.integers(0, self.terrain.columns, k)
        xy = self.terrain.tile_center(self.level[idx], self.column[idx])
        xy += self.rng.uniform(-0.3, 0.3, (k, 2)) if self.terrain.levels > 1 else 0.0
        self.qpos[idx, a:a + 2] = xy
        self.qpos[idx, a + 2] = (self.home[a + 2] + 0.005  # a descent tile's landing is raised
                                 + self.terrain.landing_height(self.level[idx], self.column[idx]))
        self.qpos[idx, a + 3:a + 7] = _yaw_quat(self.rng.uniform(-np.pi, np.pi, k))
        self.qpos[idx[:, None], self.ids.qpos_adr[None, :]] = (
            DEFAULT_JOINT_POS + self.rng.uniform(-0.05, 0.05, (k, NUM_JOINTS)))
        self.batch.forward(idx)
        self.start_xy[idx] = xy
        self.walked_cmd[idx] = 0.0
        self._sample_commands(idx)
        mask = np.zeros(self.num, dtype=bool)
        mask[idx] = True
        self.rtmg.reset(mask, phase=0.0)
        self.rtmg.clock.phase[idx] = self.rng.random(k)
        for buf in (self.action, self.last_action, self.last_last_action, self.prev_torque,
                    self.last_qvel):
            buf[idx] = 0.0
        self.last_foot_world[idx] = self.site_xpos[idx][:, self.ids.foot_site]
        self.episode_steps[idx] = 0
        interval = self.cfg.randomization.push_interval_s
        self.push_countdown[idx] = (self.rng.exponential(interval / self.dt, k)
                                    if interval > 0 else np.inf)
        low, high = self.cfg.action_latency_s
        if high > 0.0:  # drawn only then: configs without latency keep their streams
            self.latency_steps[idx] = np.clip(np.rint(
                self.rng.uniform(low, high, k) / self.model.opt.timestep), 0, self.substeps)

    # --- step -------------------------------------------------------------------------------
    def _apply_pushes(self) -> None:
        self.push_countdown -= 1
        due = np.flatnonzero(self.push_countdown <= 0)
        if due.size == 0:
            return
        v = self.ids.root_dof_adr
        kick = self.rng.uniform(-1, 1, (due.size, 2)) * self.cfg.randomization.push_velocity
        self.qvel[due, v:v + 2] += kick
        self.push_countdown[due] = self.rng.exponential(
            self.cfg.randomization.push_interval_s / self.dt, due.size)

    def _step_physics(self, ctrl: np.ndarray) -> None:
        """One control period of physics. A robot with a latency keeps the previous
        period's controls for its first ``latency_steps`` physics steps, as a robot whose
        driver writes a command some time after the state it answers was read."""
        act, delay, done = self.ids.actuator, self.latency_steps, 0
        vel = mujoco.mjtStage.mjSTAGE_VEL
        if delay.any():
            for m in np.unique(delay):
                if m > done:
                    self.batch.step(nstep=int(m - done), stage=vel)
                    done = int(m)
                rows = np.flatnonzero(delay == m)
                self.ctrl[np.ix_(rows, act)] = ctrl[rows]
        else:
            self.ctrl[:, act] = ctrl
        if self.substeps > done:
            self.batch.step(nstep=self.substeps - done, stage=vel)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Apply actions (N, 18); return observations, rewards, dones and extras."""
        cfg = self.cfg
        action = np.asarray(action, dtype=np.float64)
        np.clip(action, -100.0, 100.0, out=action)
        self.last_last_action[:] = self.last_action
        self.last_action[:] = self.action
        self.action[:] = action
        q, qd = self._joint_state()
        tau = np.clip(cfg.action_scale * action, -cfg.torque_limit, cfg.torque_limit)
        if cfg.torque_speed_limit:
            tau = torque_speed_limit(tau, qd, cfg.torque_limit, SERVO_NO_LOAD_SPEED)
        self.prev_torque[:] = tau
        ref = self.rtmg.step(self.command, self.dt)
        d = self.decay
        ctrl = tau
        if d > 1e-6:
            dc = cfg.decap
            ctrl = tau + d * (dc.kp * ref.q_ref + dc.kd * ref.qd_ref)
        act = self.ids.actuator
        self._bias[:, act, 1] = -d * cfg.decap.kp if d > 1e-6 else 0.0
        self._bias[:, act, 2] = -d * cfg.decap.kd if d > 1e-6 else 0.0
        self._apply_pushes()
        started = time.perf_counter()
        try:
            self._step_physics(ctrl)
            failed = np.zeros(self.num, dtype=bool)
        except mujoco.batch.SimulationError as exc:  # unstable sims: terminate them
            failed = np.zeros(self.num, dtype=bool)
            failed[exc.ids] = True
            LOG.warning('%s', exc)
        self.physics_s += time.perf_counter() - started
        self.global_step += 1
        self.episode_steps += 1
        self.cmd_steps += 1
        rewards, terms, terminated = self._evaluate(ref, tau)
        terminated |= failed | ~np.isfinite(rewards)
        rewards = np.where(np.isfinite(rewards), rewards, 0.0)
        time_out = self.episode_steps >= self.max_episode_steps
        done = terminated | time_out
        for name, value in terms.items():
            self.episode_sums[name] += value
        self.finished_lengths = self.episode_steps[done]
        extras = {'time_outs': time_out & ~terminated, 'log': self._log(done, terminated)}
        resample = np.flatnonzero((self.cmd_steps * self.dt >= cfg.commands.resample_s) & ~done)
        self._sample_commands(resample)
        self.reset(np.flatnonzero(done), fell=terminated[done])
        return self._observe(), rewards, done, extras

    def _evaluate(self, ref, tau: np.ndarray) -> tuple[np.ndarray, dict, np.ndarray]:
        cfg = self.cfg
        pos, quat, lin_world, ang_body = self._root()
        q, qd = self._joint_state()
        gravity = quat_to_projected_gravity(quat)
        lin_body = quat_rotate_inverse(quat, lin_world)
        under = self.terrain.ground_height(pos[:, :2])
        height = pos[:, 2] - under
        feet_world = self.site_xpos[:, self.ids.foot_site]
        foot_body = quat_rotate_inverse(quat[:, None, :], feet_world - pos[:, None, :])
        foot_vel = (feet_world - self.last_foot_world) / self.dt
        self.last_foot_world[:] = feet_world
        contact = self.sensordata[:, self._touch_adr] > 1e-3
        ground = self.terrain.ground_height(feet_world[:, :, :2].reshape(-1, 2))
        clearance = feet_world[:, :, 2] - ground.reshape(-1, 6) - self._foot_radius
        link_force = np.abs(self.cfrc_ext[:, self._link_bodies, 3:]).sum(axis=(1, 2))
        torso_force = np.abs(self.cfrc_ext[:, self.ids.torso_body, 3:]).sum(axis=1)
        applied = tau * self.strength  # the DecAP prior is a training aid, not penalised
        qacc = (qd - self.last_qvel) / self.dt
        self.last_qvel[:] = qd
        self.walked_cmd += np.linalg.norm(self.command[:, :2], axis=1) * self.dt
        alpha = min(1.0, self.dt / self.reward_cfg.yaw_drift_tau)
        self.yaw_error_lp += alpha * (ang_body[:, 2] - self.command[:, 2] - self.yaw_error_lp)
        state = RewardState(
            lin_vel=lin_body, ang_vel=ang_body, gravity=gravity, height=height,
            command=self.command, foot_pos=foot_body, foot_vel_world=foot_vel,
            foot_contact=contact, foot_clearance=clearance, leg_collision=link_force > 1e-3,
            action=self.action, last_action=self.last_action,
            last_last_action=self.last_last_action,
            torque=applied, qvel=qd, qacc=qacc, ref_foot_pos=ref.foot_pos,
            ref_height=ref.base_height, ref_gravity=ref.base_gravity,
            ground_rise=self._ground_rise(pos, lin_world[:, :2], under),
            command_rise=self._ground_rise(pos, heading_to_world(quat, self.command[:, :2]),
                                           under),
            yaw_error_filtered=self.yaw_error_lp)
        total, terms = compute_rewards(state, self.reward_cfg, self.dt)
        up_z = -gravity[:, 2]
        terminated = (height < cfg.min_height) | (up_z < cfg.min_up_z)
        if cfg.terminate_on_torso_contact:
            terminated |= torso_force > 1e-3
        self.last_lin_body, self.last_ang_body = lin_body, ang_body
        return total, terms, terminated

    def _ground_rise(self, pos: np.ndarray, velocity: np.ndarray,
                     under: np.ndarray) -> np.ndarray:
        """Ground ``climb_lookahead`` ahead along a horizontal world ``velocity`` (N, 2)
        minus under the torso (N,); 0 where that velocity is under 2 cm/s (a robot that
        stands, a command to stand)."""
        speed = np.linalg.norm(velocity, axis=1)
        ahead = velocity / np.maximum(speed, 1e-6)[:, None] * self.reward_cfg.climb_lookahead
        rise = self.terrain.ground_height(pos[:, :2] + ahead) - under
        return np.where(speed > 0.02, rise, 0.0)

    def _log(self, done: np.ndarray, terminated: np.ndarray) -> dict:
        """Per-term episode means of the robots that finished, for ``reward/<name>``."""
        log: dict[str, float] = {}
        if done.any():
            seconds = np.maximum(self.episode_steps[done], 1) * self.dt
            for name, sums in self.episode_sums.items():
                log[f'reward/{name}'] = float(np.mean(sums[done] / seconds))
                sums[done] = 0.0
            log['episode/fall_rate'] = float(terminated[done].mean())
            log['episode/terrain_level'] = float(self.level.mean())
        log['train/decap_decay'] = self.decay
        return log
