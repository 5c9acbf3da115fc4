"""Training configuration: frozen dataclasses, one docstring per field.

Every number of a training run lives here; ``make train`` records the whole config in
the run directory and in the shipped policy's sidecar JSON. Stage 1 and stage 2 follow
docs/design.md §6 (paper §4): stage 1 on flat ground with DecAP and the imitation rewards,
stage 2 on rough ground without either, initialised from stage 1.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from hexapod_description.constants import SERVO_STALL_TORQUE


@dataclasses.dataclass(frozen=True)
class CommandConfig:
    """Velocity commands sampled per episode (and resampled during it)."""

    vx_range: tuple[float, float] = (-0.2, 0.2)
    """Forward velocity range (m/s), issue 5."""
    vy_range: tuple[float, float] = (-0.1, 0.1)
    """Lateral velocity range (m/s)."""
    wz_range: tuple[float, float] = (-0.5, 0.5)
    """Yaw-rate range (rad/s)."""
    standing_prob: float = 0.1
    """Probability that a sampled command is exactly zero (standing-still episodes)."""
    resample_s: float = 10.0
    """Commands are resampled this often within an episode (s)."""
    single_axis_prob: float = 0.0
    """Probability that a sampled command moves along one axis only (vx, vy or wz, equally
    likely): an operator's commands are mostly pure forward, pure strafe or pure turn,
    and a command drawn uniformly from the 3-D box almost never is."""
    small_command_prob: float = 0.0
    """Probability that a sampled command is scaled by ``small_command_scale``: small
    commands (0.05 m/s, 0.1 rad/s) are where v6b fell furthest short (half the command),
    and a uniform draw gives few of them."""
    small_command_scale: tuple[float, float] = (0.15, 0.45)
    """Range of the scale applied to a small command (a uniform draw per command)."""
    climb_course_prob: float = 0.0
    """Probability that a robot on a climbing stair tile gets the ascent course's command
    instead of the draw above: forward at ``climb_course_vx``, no strafe, a steering yaw
    rate within ``climb_course_wz``. The course climbs forward at 0.15 m/s, which the
    draw above gives about one stair robot in thirteen (0: no such commands)."""
    climb_course_vx: tuple[float, float] = (0.12, 0.2)
    """Forward speed range of a course command (m/s)."""
    climb_course_wz: tuple[float, float] = (-0.1, 0.1)
    """Yaw-rate range of a course command (rad/s): an operator steering on the course."""


@dataclasses.dataclass(frozen=True)
class RandomizationConfig:
    """Domain randomisation ranges: a multiplicative ``(lo, hi)`` or an additive range."""

    enabled: bool = True
    """Randomise the robots' physics at every reset; False keeps the nominal model
    (evaluation of the nominal robot)."""
    motor_strength: tuple[float, float] = (0.85, 1.15)
    """Scale of the torque each motor delivers for a command (gear and current-loop spread)."""
    joint_friction: tuple[float, float] = (0.5, 1.5)
    """Scale of the joint frictionloss of the model."""
    armature: tuple[float, float] = (0.8, 1.2)
    """Scale of the reflected rotor inertia (armature)."""
    damping: tuple[float, float] = (0.7, 1.3)
    """Scale of the joint damping (back-EMF and gear viscous loss)."""
    contact_friction: tuple[float, float] = (0.5, 1.25)
    """Sliding friction coefficient of the feet (absolute)."""
    contact_softness: tuple[float, float] = (0.01, 0.03)
    """Contact time constant ``solref[0]`` of the feet (s): larger is softer."""
    base_mass_delta: tuple[float, float] = (-0.3, 0.5)
    """Added torso mass (kg): payload, battery variants."""
    com_shift: tuple[float, float] = (-0.02, 0.02)
    """Torso centre-of-mass shift along x and y (m)."""
    obs_noise_level: float = 1.0
    """Multiplier of the observation module's noise magnitudes (0 disables)."""
    push_interval_s: float = 0.0
    """Mean time between random pushes (s); 0 disables pushes."""
    push_velocity: float = 0.2
    """Largest horizontal velocity kick of a push (m/s)."""


@dataclasses.dataclass(frozen=True)
class TerrainConfig:
    """Which ground the robots train on."""

    kind: str = 'flat'
    """'flat', 'rough' (seeded heightfield) or 'mixed' (rough with a stair fraction)."""
    rough_height: tuple[float, float] = (0.0, 0.06)
    """Peak-to-valley height of the rough terrain (m), from the easiest to the hardest
    curriculum level."""
    stair_rise: tuple[float, float] = (0.0, 0.06)
    """Rise of one stair step (m) on the easiest and the hardest curriculum level, linear
    between (the evaluation course's is 0.036; a top of 0.06 puts most of a late stage's
    robots on 45-60 mm risers)."""
    curriculum_levels: int = 5
    """Number of rough-terrain difficulty levels; robots move up when they walk most of
    their commanded distance and down when they fall."""
    seed: int = 0
    """Seed of the heightfield."""
    columns: int = 4
    """Tiles per difficulty level (columns along x), among which ``stair_share`` and
    ``descent_share`` pick: four give shares in quarters, six in sixths (three climbing,
    one descending and two rough tiles need six)."""
    stair_share: float = 0.5
    """Share of a ``'mixed'`` level's tiles that are stairs, spread evenly over its columns
    (0.5: every other one). Every stair tile is climbed (its robots spawn on the landing at
    the bottom), so this is the share of robots that learn the ascent."""
    descent_share: float = 0.0
    """Share of the stair tiles built the other way up, spread evenly over them: a raised
    landing at the centre, where the robots spawn, with steps down to the tile's edge, so
    their robots learn the descent (0: every stair tile a pyramid climbed outward, as
    before; a pyramid's robots only descend when they turn back)."""
    initial_level_max: int = 0
    """Robots start on a level drawn uniformly from 0 to this (clipped to the highest):
    a stage that starts from another stage's weights on the same terrain starts where that
    curriculum had gone, not on the easiest tiles (v6c's stage 3 started every robot on
    level 0, ended at a mean of 3.0 of 5 where stage 2 ended at 4.8, and stalled on 2 of 20
    stair descents)."""


@dataclasses.dataclass(frozen=True)
class DecapConfig:
    """The decaying PD torque prior ``gamma^(t/k) * (Kp (q_ref - q) + Kd (qd_ref - qd))``."""

    enabled: bool = True
    """Add the prior (stage 1) or not (stage 2)."""
    kp: float = 50.0
    """Proportional gain (N m / rad), paper §3.5."""
    kd: float = 0.5
    """Derivative gain (N m s / rad), paper §3.5."""
    gamma: float = 0.99
    """Decay base per ``k`` policy steps."""
    k: float = 100.0
    """Decay time scale in policy steps; t is the global policy-step count."""


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The batched MuJoCo environment."""

    num_envs: int = 256
    """Robots stepped together in one mujoco.batch.Batch."""
    num_threads: int = 2
    """Threads of the batch (the machine's two cores)."""
    control_dt: float = 0.02
    """Policy period (s): 50 Hz as on the robot."""
    episode_s: float = 20.0
    """Episode length before a time-out (s)."""
    action_scale: float = 1.0
    """Torque per unit of policy output (N m): ``tau = clip(scale * a, -tau_max, tau_max)``."""
    torque_limit: float = SERVO_STALL_TORQUE
    """Torque clip of every joint (N m), XM430-W350 at 11.1 V."""
    torque_speed_limit: bool = True
    """Apply the servo's linear torque-speed curve to the commanded torque."""
    action_latency_s: tuple[float, float] = (0.0, 0.0)
    """Time from the observation to the torque it produces (s), drawn per robot at each
    reset from this range, rounded to physics steps, at most one control period: the
    robot's driver writes a command in the bus cycle after the state it answers was read
    (``hexapod_hil``'s ``state_to_goal_ms``), where the lockstep sim bridge and (0, 0)
    apply it at once."""
    min_height: float = 0.06
    """Termination: torso centre below this height above the ground (m)."""
    min_up_z: float = 0.5
    """Termination: body z axis dotted with world z below this (about 60 degrees tilt)."""
    terminate_on_torso_contact: bool = True
    """Termination: the torso touches the ground."""
    commands: CommandConfig = CommandConfig()
    """Command sampling."""
    randomization: RandomizationConfig = RandomizationConfig()
    """Domain randomisation."""
    terrain: TerrainConfig = TerrainConfig()
    """Terrain."""
    decap: DecapConfig = DecapConfig()
    """DecAP torque prior."""


#: Paper Table 5 (stage 1); the weights and signs of every term in one place.
STAGE1_REWARDS: Mapping[str, float] = {
    'lin_vel_tracking': 1.0,
    'ang_vel_tracking': 1.0,
    'orientation_imitation': 1.5,
    'height_imitation': 1.5,
    'position_imitation': 1.5,
    'base_orientation': -2.5,
    'collision': -1.0,
    'action_smoothing': -0.1,
    'action_smoothing_2nd': -0.05,
    'vertical_velocity': -5.0,
    'base_angular_velocity': -0.05,
    'torque': -0.01,
    'joint_motion': -2.0e-7,
    'foot_slip': -0.4,
    # Policy v6 (not in the paper): narrow tracking kernels beside the paper's wide ones,
    # so the last 0.02-0.04 m/s and 0.05 rad/s of a command still pay (training/README.md).
    'lin_vel_tracking_fine': 1.0,
    'ang_vel_tracking_fine': 0.5,
}
#: Paper Table 6 (stage 2): stage 1 without the three imitation terms, and one deviation:
#: the linear-velocity tracking weight doubled. Without imitation nothing else pulls the
#: gait to the commanded speed, and the first shipped policy (weight 1.0) walked at 0.84
#: of the command (lateral at a quarter of it); see training/README.md.
STAGE2_REWARDS: Mapping[str, float] = {
    **{k: v for k, v in STAGE1_REWARDS.items() if not k.endswith('_imitation')},
    'lin_vel_tracking': 2.0, 'foot_clearance': -10.0,
    'lin_vel_tracking_fine': 1.5, 'ang_vel_tracking_fine': 0.75}
#: Stage 2's linear-velocity kernel width (stage 1: 0.02), a deviation: exp(-e^2 / 0.02)
#: scores a 0.04 m/s shortfall 0.92, and the v3 policy walked 0.1 m/s commands at 0.06;
#: 0.008 scores it 0.82 (training/README.md).
STAGE2_LIN_VEL_SIGMA = 0.008
#: Stage 3 (policy v6c, a fine-tune of stage 2 on small and single-axis commands): the
#: narrow kernels weigh twice stage 2's, so the last centimetres per second and the yaw
#: drift under pure translation (a zero yaw command) pay more than the wide kernels.
#: (v6h raised ``base_angular_velocity`` to -1.0 here: 11 % calmer on flat ground, but 2
#: randomised robots fell in the sweep and it tracked worse; v6j's -0.3 recovered every
#: push but stalled on both stair courses and fell 4 times in 20 on rough ground;
#: v6h's -1.0 with seed 2 (v6l) fell nowhere on flat or rough ground but stalled on 17 of
#: 20 descents; v6m put -0.3 into stage 2 itself, with 20 % small commands: it descended
#: 2 of 20: the rate penalty seems to keep the robot from pitching down a step;
#: training/README.md.)
#: (v6v: ``foot_landing`` -2.0 against the touchdown jolt stalled both stair courses and
#: fell; off.) Policy v6w: the torso-rate penalty only while the ground ahead rises
#: (``climb_angular_velocity``), so the descent keeps the pitch it needs. (v7a: the fine
#: speed kernel again while the ground ahead along the command rises,
#: ``climb_lin_vel_tracking`` 3.0: climbed no faster, 9/10 with a fall; off. v7b: the
#: climbing rate penalty four times v6w's, whose -1.0 weighs -0.008 per s against ~5 per s
#: of the tracking terms: calmer and slower, 2 stalls in 10 ascents; back to -1.0. v7h:
#: -4.0 again, with the course's command practised on the climbing tiles: as calm as the
#: baseline at 0.137 m/s. v7i: -10.0. v7l: -14.0, with v7k's course practice: one stall in
#: ten ascents and a yaw drift of 0.054; back to -10.0.)
#: Policy v7r: ``yaw_drift`` 1.5, the gait-averaged yaw-rate error: v7p's randomised robots
#: walked straight commands turning by 0.015-0.03 rad/s each (the nominal robot 0.01), a
#: drift its instantaneous kernels score 0.9 and more. (The randomised mean's straight line
#: 0.0152 -> 0.0120 rad/s, the ascent 22.5 -> 19.9 % below the baseline.) v7s: 3.0 (the
#: randomised mean's straight line 0.0081, the ascent 27.2 % below the baseline).
STAGE3_REWARDS: Mapping[str, float] = {
    **STAGE2_REWARDS, 'lin_vel_tracking_fine': 3.0, 'ang_vel_tracking_fine': 1.5,
    'foot_landing': 0.0, 'climb_angular_velocity': -10.0, 'climb_lin_vel_tracking': 0.0,
    'yaw_drift': 3.0}


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Reward weights and kernel widths (docs/design.md §6)."""

    weights: Mapping[str, float] = dataclasses.field(
        default_factory=lambda: dict(STAGE1_REWARDS))
    """Weight of each named term; a term with weight 0 is not computed."""
    lin_vel_sigma: float = 0.02
    """``exp(-|v_xy - v_cmd|^2 / sigma)`` (m^2/s^2)."""
    ang_vel_sigma: float = 0.04
    """``exp(-(w_z - w_cmd)^2 / sigma)``."""
    lin_vel_fine_sigma: float = 0.001
    """Width of ``lin_vel_tracking_fine`` (m^2/s^2): a 0.01 m/s error scores 0.90, 0.04 m/s
    0.20, where the wide kernel scores both above 0.8."""
    ang_vel_fine_sigma: float = 0.005
    """Width of ``ang_vel_tracking_fine`` (rad^2/s^2): 0.03 rad/s scores 0.84, 0.1 rad/s 0.14."""
    yaw_drift_sigma: float = 0.0004
    """Width of ``yaw_drift`` (rad^2/s^2): a gait-averaged yaw-rate error of 0.01 rad/s
    scores 0.78, 0.02 rad/s 0.37."""
    yaw_drift_tau: float = 1.0
    """Time constant (s) of the low-pass filter ``yaw_drift`` reads: about two tripod gait
    cycles, so the gait's own yaw swing averages out and a drift does not."""
    orientation_sigma: float = 0.1
    """``exp(-|(roll, pitch) - imit|^2 / sigma)`` (rad^2)."""
    height_sigma: float = 0.025
    """``exp(-(z - z_imit)^2 / sigma)``; with z in m this is a wide kernel, as in the paper."""
    position_sigma: float = 0.025
    """``exp(-sum |p_foot - p_imit|^2 / sigma)`` over the six feet (body frame, m^2)."""
    clearance_target: float = 0.05
    """Height (m) under which a moving foot is penalised by ``foot_clearance``."""
    landing_height: float = 0.02
    """Height (m) under which a sinking foot is penalised by ``foot_landing`` (the last
    centimetres before touchdown)."""
    climb_rise: float = 0.01
    """Rise (m) of the ground ``climb_lookahead`` ahead of the torso over which the robot
    counts as climbing (``climb_angular_velocity``, along its travel) or as commanded up
    a riser (``climb_lin_vel_tracking``, along the command); a stair riser is 12-60 mm."""
    climb_lookahead: float = 0.12
    """How far ahead of the torso ``ground_rise`` (along its horizontal velocity) and
    ``command_rise`` (along the command) look (m): about the front feet's reach."""
    scale_by_dt: bool = True
    """Multiply every term by the control period, as legged_gym and Playground do, so
    returns do not depend on the control rate."""


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """rsl-rl PPO and runner settings."""

    learning_rate: float = 1e-3
    """Adam learning rate (stage 1 1e-3, stage 2 1e-4, paper Table 4)."""
    max_iterations: int = 2000
    """PPO updates of the stage."""
    num_steps_per_env: int = 24
    """Rollout length per robot per update."""
    num_learning_epochs: int = 4
    """Passes over each rollout."""
    num_mini_batches: int = 4
    """Mini-batches per pass."""
    gamma: float = 0.99
    """Discount."""
    lam: float = 0.95
    """GAE lambda."""
    clip_param: float = 0.2
    """PPO ratio clip."""
    entropy_coef: float = 0.005
    """Entropy bonus."""
    value_loss_coef: float = 1.0
    """Critic loss weight."""
    max_grad_norm: float = 1.0
    """Gradient clip."""
    desired_kl: float = 0.01
    """Target KL of the adaptive learning-rate schedule (None-like 0 = fixed lr)."""
    init_noise_std: float = 0.5
    """Initial action standard deviation (in policy units, i.e. N m / action_scale)."""
    hidden_dims: tuple[int, ...] = (512, 256, 128)
    """Actor and critic MLP hidden layers, ELU (paper §4.1)."""
    save_interval: int = 50
    """Checkpoint every this many updates (resumable)."""
    symmetry: str = 'none'
    """Left-right symmetry through rsl-rl's extension (``training.symmetry``): 'none',
    'loss' (mirror loss on the actor) or 'augment' (every mini-batch doubled by its
    mirror image, for actor and critic)."""
    mirror_loss_coeff: float = 1.0
    """Weight of the mirror loss when ``symmetry`` is 'loss'."""
    privileged_critic: bool = False
    """The critic also sees the true state the robot cannot measure (body velocity, torso
    height, foot contacts and clearances, friction, payload); the actor never does."""
    eval_interval: int = 50
    """Every this many updates the runner measures command tracking on a fixed held-out
    set of nominal robots (``training.tracking``) and logs ``eval/*``; 0 disables."""


@dataclasses.dataclass(frozen=True)
class CalibrationConfig:
    """The command map fitted after the last stage (``training.calibrate``)."""

    enabled: bool = False
    """Fit the map and export the shipped policy with it in front of the network."""
    vx_levels: tuple[float, ...] = (0.03, 0.07, 0.12, 0.17, 0.2)
    """Forward speeds (m/s) held while fitting, both signs; they are the map's knots. Apart
    from the sweep's grid (0.05 ... 0.2), which judges the result."""
    vy_levels: tuple[float, ...] = (0.025, 0.05, 0.07, 0.09, 0.1)
    """Lateral speeds (m/s) held while fitting, both signs."""
    wz_levels: tuple[float, ...] = (0.07, 0.15, 0.25, 0.35, 0.45, 0.5)
    """Yaw rates (rad/s) held while fitting, both signs."""
    iterations: int = 4
    """Fixed-point iterations (each holds every fitting command once)."""
    step: float = 0.8
    """Share of the measured error each iteration moves a knot by."""
    robots: int = 4
    """Randomised robots per command (training ranges, observation noise), beside the
    nominal robot; the achieved velocity is the mean of nominal and randomised."""
    hold_s: float = 8.0
    """How long each command is held; achieved = mean over whole gait cycles from 2 s."""
    moving_with: tuple[float, float, float] = (0.12, 0.06, 0.3)
    """The other axes' commands (every sign) when an axis is fitted beside another one
    moving or beside both (m/s, m/s, rad/s): apart from the sweep's combined commands."""
    blend: tuple[float, float, float] = (0.06, 0.03, 0.15)
    """|command| of an axis at which the others count as "beside a moving axis" (the
    map blends from their alone map to their map beside that axis, or beside both, up
    to it)."""
    limits: tuple[float, float, float] = (0.2, 0.1, 0.5)
    """Largest command (vx, vy, wz) the map may give the network: at most the last stage's
    training range, so the network is never asked for what it has not learnt (v6f's first
    map, capped at 0.25 / 0.14 / 0.65 over a network trained to 0.1 m/s lateral, asked for
    0.14 m/s to the left and 2 of 10 randomised robots fell strafing there). Headroom
    comes from training the network wider than the operator's range (the calibrated
    file's ``hexapod.command_limit`` is the largest fitting level, see
    ``training.calibrate.fitted_range``)."""
    seed: int = 7
    """Seed of the fitting robots (the sweep uses 2026)."""
    nominal_weight: float = 0.5
    """Share of the nominal robot in the achieved velocity the map is fitted to; the rest is
    the randomised robots' mean (the sweep judges both: the nominal robot walks 2-8 %
    faster forward on combined commands than the randomised population)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.nominal_weight <= 1.0:
            raise ValueError(f'CalibrationConfig.nominal_weight must be within [0, 1], got '
                             f'{self.nominal_weight}')


@dataclasses.dataclass(frozen=True)
class StageConfig:
    """One stage of the curriculum."""

    name: str
    """'stage1' or 'stage2'; the run sub-directory."""
    env: EnvConfig
    """Environment of the stage."""
    rewards: RewardConfig
    """Rewards of the stage."""
    ppo: PPOConfig
    """Learner of the stage."""
    init_from: str | None = None
    """Name of the stage whose final weights initialise this one."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """A whole ``make train`` run."""

    stages: tuple[StageConfig, ...]
    """Stages, run in order."""
    seed: int = 1
    """Seed of numpy, torch and the environment."""
    run_dir: str = 'runs/train'
    """Where checkpoints, TensorBoard logs, plots and the exported ONNX go."""
    calibration: CalibrationConfig = dataclasses.field(default_factory=CalibrationConfig)
    """The command map fitted to the last stage's policy (the shipped file carries it)."""
    soup_seeds: tuple[int, ...] = ()
    """Further seeds of the last stage: each trains it again from the same starting weights
    (into ``<run>/<stage>_seed<N>``, seeded as ``--seed N`` would), and the network the map
    is fitted to is the mean of their weights and the main seed's (``training.soup``, in
    ``<run>/soup``). Empty: the main seed's network alone. One fine-tune's stair figures
    depend on its seed as much as on its config; the mean of two measures the config."""


def default_config(smoke: bool = False) -> TrainConfig:
    """The shipped two-stage curriculum; ``smoke`` shrinks it to a seconds-long run."""
    # DecAP k = 50 instead of the paper's 100 (a deviation, see training/README.md): with
    # k = 100 the prior still weighs 0.008 after 2000 x 24 steps, and the first shipped
    # stage-1 policy leaned on it (its speed ratio fell from 0.71 to 0.30 without it).
    # k = 50 leaves the last ~600 updates of stage 1 prior-free (weight < 1e-3).
    # Policy v6 (attempt b): stage 1 keeps v5's dynamics (DecAP k = 50, 2000 updates, 4
    # epochs): attempt a (k = 28, 900 updates, 2 epochs with mirror augmentation) stood
    # still once the prior faded (training/README.md). 40 % of the commands move along one
    # axis only (an operator's commands).
    stage1_env = dataclasses.replace(
        EnvConfig(), decap=DecapConfig(k=50.0),
        commands=dataclasses.replace(CommandConfig(), single_axis_prob=0.4))
    # Policy v6: six curriculum levels, so the stairs tiles have the 36 mm rise of the
    # ascent course (0, 12, ..., 60 mm).
    stage2_env = dataclasses.replace(
        stage1_env, decap=DecapConfig(enabled=False),
        terrain=TerrainConfig(kind='mixed', curriculum_levels=6),
        randomization=dataclasses.replace(RandomizationConfig(), push_interval_s=8.0))
    # Policy v6: a privileged critic in both stages; left-right mirror augmentation in
    # stage 2, where the walking gait is final (it doubles every mini-batch).
    stage1_ppo = PPOConfig(privileged_critic=True)
    stage2_ppo = dataclasses.replace(stage1_ppo, learning_rate=1e-4, max_iterations=1000,
                                     symmetry='augment')
    # Policy v6c: stage 3 fine-tunes stage 2's policy where v6b fell short (small and
    # single-axis commands, yaw drift), at half stage 2's learning rate.
    # Policy v6f: its robots start spread over levels 0-3 (0-36 mm rises; the curriculum
    # takes them higher): v6c started all on level 0 and stalled on 2 of 20 descents (the
    # 60 mm course), v6e spread over all six and stalled on 4 of 13 ascents (36 mm).
    # (v6i added a 0-25 ms action latency here, for the robot graph's ~25 ms: less
    # overshoot at 20 ms, but no stair ascent at all; training/README.md.)
    # Policy v6r: lateral commands up to 0.14 m/s, so the 0.1 m/s grid point lies inside
    # what the calibration map may ask for; v6t: three stair tiles in four (v6r's half
    # climbed at 0.118 m/s, shakier than the baseline); v6x: one of those three built the
    # other way up (``descent_share``: v6w's descent stalled 3 of 10 on slippery feet): it
    # descended 10/10 and climbed 7/10 (v6y, every tile stairs with three up and one down,
    # lost the bumps and regained neither course). v6z: six columns per level, so v6w's
    # three climbing tiles, v6x's descending one and two rough tiles fit together: both
    # courses 10/10, but the ascent shook 15 % more than the baseline at its speed, where
    # v6w's shook 8 % less (``training.stairs_frontier``). v7d: v6w's stage 3 (three
    # climbing tiles in four, no descent tile) over a second seed: is its calm the recipe's?
    # v7e: v6w's stage 3 with stair rises 0-45 mm (9 mm a level: level 4 is the course's
    # 36 mm) instead of 0-60 mm: it stalled at the course's risers (1/10) and fell on flat
    # ground. v7f: the other way, 0-75 mm (15 mm a level): 7/10, slower and shakier; back
    # to 0-60 mm. v7g: half the robots on climbing tiles get the ascent course's command
    # (``climb_course_prob``: forward 0.12-0.2 m/s, a steering yaw rate), where the
    # uniform draw gave one in thirteen: more practice of the course's climb, faster?
    # (It climbed 10/10 at 0.141 m/s, the first policy at the target's speed, and shook
    # 30 % more than the baseline.) v7h: v7g with the climbing rate penalty four times
    # v6w's (``climb_angular_velocity`` -4.0, as v7b): calm bought with some of that speed?
    # (10/10 at 0.137 m/s, as calm as the baseline: 24 % calmer than v7g for 3 % of its
    # speed.) v7i: -10.0, further along that trade (10/10 at 0.133 m/s, 17 % calmer than
    # the baseline). v7j: v7i over seed 2 (how far apart two seeds of this config are).
    # v7k: v7i with three in four climbing-tile robots on the course's command: the speed
    # the -10.0 penalty cost, bought back with more practice? (10/10 at 0.136 m/s, 19 %
    # calmer than the baseline; one descent stalled on the slipperiest feet.) v7l: v7k
    # with the climbing rate penalty at -14.0 (9/10, 23 % calmer than the baseline at its
    # speed, one stall, yaw drift 0.054: past the trade's sweet spot). v7m: v7k with every
    # climbing-tile robot on the course's command (``climb_course_prob`` 1.0). (10/10 at
    # 0.148 m/s, 21.3 % calmer than the baseline: the ascent target; descent 10/10.) v7n:
    # v7m over seed 2.
    stage3_env = dataclasses.replace(
        stage2_env, commands=dataclasses.replace(
            stage2_env.commands, single_axis_prob=0.6, small_command_prob=0.35,
            vy_range=(-0.14, 0.14), climb_course_prob=1.0),
        terrain=dataclasses.replace(stage2_env.terrain, initial_level_max=3,
                                    stair_share=0.75, descent_share=0.0))
    # v7o: v7m with pushes of up to 0.6 m/s instead of 0.2, stopped after its first seed:
    # that network survived 15 of 20 lateral 4 m/s pushes where v7m's survived 18 (and the
    # soup of v7m and v7n 19, as v5). v7p: v7m's config again, its soup with v7n's seed
    # (``soup_seeds``) and the v7o calibration below.
    # (v7c: 600 updates instead of 300, v6z continued: see training/README.md.)
    stage3_ppo = dataclasses.replace(stage2_ppo, learning_rate=5e-5, max_iterations=300)
    if smoke:
        stage1_env = dataclasses.replace(stage1_env, num_envs=8, episode_s=2.0)
        stage2_env = dataclasses.replace(stage2_env, num_envs=8, episode_s=2.0)
        stage1_ppo = dataclasses.replace(stage1_ppo, max_iterations=2, num_steps_per_env=8,
                                         hidden_dims=(32, 32), save_interval=1,
                                         eval_interval=2)
        stage2_ppo = dataclasses.replace(stage2_ppo, max_iterations=2, num_steps_per_env=8,
                                         hidden_dims=(32, 32), save_interval=1,
                                         eval_interval=2)
        stage3_env = dataclasses.replace(stage3_env, num_envs=8, episode_s=2.0)
        stage3_ppo = dataclasses.replace(stage2_ppo, learning_rate=5e-5)
    # Policy v6f: the command map of training.calibrate in front of the last stage's
    # network (every v6 policy walks small commands with a steady shortfall).
    # v7o: eight fitting robots instead of four and a fifth iteration (the sweep's
    # randomised mean over 10 robots missed the straight line and the mirror where the fit's
    # four-robot mean had not), and a lateral knot at 0.035 m/s (the soup of v7m and v7n
    # strafed 0.04 m/s at 0.0337 left, 0.0361 right: a dead zone between 0.025 and 0.05).
    # (v7q: twelve fitting robots weighing 0.65 against the nominal robot's 0.35 moved the
    # nominal robot's yaw drift past the target, 0.0095 -> 0.0128, for 0.0152 -> 0.0128 on
    # the randomised mean: training/README.md.) v7s + 16-robot map: sixteen fitting robots at
    # the nominal weight 0.5; on robots neither the fit nor the sweep drew, v7s's population
    # turned 0.019 rad/s walking backward behind the 8-robot map and 0.009 behind this one.
    calibration = CalibrationConfig(enabled=True, limits=(0.2, 0.14, 0.5), robots=16,
                                    iterations=5,
                                    vy_levels=(0.025, 0.035, 0.05, 0.07, 0.09, 0.1))
    if smoke:
        calibration = dataclasses.replace(calibration, vx_levels=(0.1,), vy_levels=(0.05,),
                                          wz_levels=(0.3,), iterations=1, robots=1,
                                          hold_s=3.0)
    # Policy v7o: the mean of v7m's and v7n's networks (seeds 1 and 2 of one stage 3) was
    # calmer on the ascent and tracked better than either (training/README.md).
    return TrainConfig(calibration=calibration, soup_seeds=(2,), stages=(
        StageConfig('stage1', stage1_env, RewardConfig(weights=dict(STAGE1_REWARDS)),
                    stage1_ppo),
        StageConfig('stage2', stage2_env, RewardConfig(weights=dict(STAGE2_REWARDS),
                                                       lin_vel_sigma=STAGE2_LIN_VEL_SIGMA),
                    stage2_ppo, init_from='stage1'),
        StageConfig('stage3', stage3_env, RewardConfig(weights=dict(STAGE3_REWARDS),
                                                       lin_vel_sigma=STAGE2_LIN_VEL_SIGMA,
                                                       clearance_target=0.065),
                    stage3_ppo, init_from='stage2'),
    ), run_dir='runs/smoke' if smoke else 'runs/train')
