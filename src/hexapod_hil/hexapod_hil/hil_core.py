"""MuJoCo behind the two wires: the hardware-in-the-loop simulator, without ROS.

:class:`HilSim` owns a :class:`~hexapod_sim_bridge.sim_core.SimCore` stepped one physics
step at a time on the wall clock, a :class:`~hexapod_hil.servo_bus.PhysicsBus` (the
Dynamixel bus on a pty) and an :class:`~hexapod_imu.emulator.EbimuEmulator` (the EBIMU
line on another pty) streaming :class:`SimMotion`, the torso's IMU reading of the latest
step. ``driver_node`` and ``imu_node`` open the two ptys (through stable links) with
their robot configuration; only their ``port`` differs from the robot.

Each physics step (``SimCore`` with a control period of one physics step, so no torque
is held beyond it):

1. the joint state of the previous step goes into the control table as present values,
   and the Goal Current each motor is driven with comes back (one lock, one cycle);
2. :class:`~hexapod_hil.servo_bus.ServoModel` turns the currents into joint torques
   through the torque constant, the torque limit and the torque-speed envelope at this
   step's joint speed; ``SimCore``'s own envelope is off, so it acts once;
3. ``SimCore`` steps; the torso's IMU reading (with the sim bridge's sensor noise and
   bias, the EBIMU's defaults) becomes the state :class:`SimMotion` streams.

The physics runs in real time on its own thread: a step falls due every ``timestep``
wall seconds; a thread that fell behind catches up without waiting, unless it is more
than ``max_lag_s`` behind, when the schedule restarts from now (counted as a resync).
"""

from __future__ import annotations

import dataclasses
import logging
import pathlib
import threading
import time
from typing import Any, Sequence

import numpy as np

from hexapod_description.gaps import GapMeter
from hexapod_description.realtime import GcPauses
from hexapod_driver.emulator import FaultConfig
from hexapod_driver.joint_map import JointMap
from hexapod_driver.units import ServoModel as UnitsModel
from hexapod_hil.servo_bus import PhysicsBus, ServoModel
from hexapod_imu import motion as motion_mod
from hexapod_imu.emulator import EbimuEmulator
from hexapod_sim_bridge.sensors import SensorConfig
from hexapod_sim_bridge.sim_core import (GroundTruth, PhysicsConfig, SimConfig, SimCore,
                                         checked_push, load_scene)

LOG = logging.getLogger('hexapod_hil')


class HilError(RuntimeError):
    """The simulator cannot start with what it was given (scene, links, servo model)."""


class SimMotion:
    """The torso's IMU state of the latest physics step, for the EBIMU emulator.

    :meth:`update` (physics thread) swaps in a new immutable state; :meth:`state`
    (emulator thread) reads whichever is current, whatever ``t`` it is asked for.
    """

    def __init__(self) -> None:
        self._state = motion_mod.euler_state(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def update(self, orientation_wxyz: np.ndarray, gyro: np.ndarray,
               accel: np.ndarray) -> None:
        w, x, y, z = (float(v) for v in orientation_wxyz)
        self._state = motion_mod.MotionState(
            (x, y, z, w), (float(gyro[0]), float(gyro[1]), float(gyro[2])),
            (float(accel[0]), float(accel[1]), float(accel[2])))

    def state(self, t: float) -> motion_mod.MotionState:
        return self._state


@dataclasses.dataclass(frozen=True)
class HilConfig:
    """Everything :class:`HilSim` needs."""

    dxl_link: pathlib.Path  #: symlink to the Dynamixel pty (driver_node's ``port``)
    imu_link: pathlib.Path  #: symlink to the EBIMU pty (imu_node's ``port``)
    scene: str = 'flat'
    rough_height: float = 0.03
    terrain_seed: int = 0
    baud_rate: int = 1_000_000  #: the servos' Baud Rate (replies are paced at it)
    usb_latency_s: float = 0.001  #: the U2D2's latency timer, once per reply
    servo_model: UnitsModel | None = None  #: None: the driver's default (XM430-W350)
    joint_map: JointMap | None = None  #: None: the driver's shipped joint map
    torque_speed_envelope: bool = True
    imu_axis_remap: tuple[str, str, str] = ('x', '-y', '-z')
    sensor_seed: int = 0
    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)
    max_lag_s: float = 0.1
    stall_s: float = 0.02  #: a loop gap or a physics step longer than this is a stall


@dataclasses.dataclass
class HilStats:
    """Counters of the physics thread (read from any thread)."""

    steps: int = 0
    resyncs: int = 0  #: times the thread fell more than max_lag_s behind
    max_lag_s: float = 0.0  #: largest lag behind the wall-clock schedule
    watchdog_expiries: int = 0  #: servos whose Bus Watchdog expired (read by status())


class HilSim:
    """MuJoCo, the emulated Dynamixel bus and the emulated EBIMU, coupled in real time."""

    def __init__(self, config: HilConfig) -> None:
        from hexapod_driver.joint_map import default_joint_map_path, load_joint_map
        from hexapod_driver.units import BUILTIN_MODELS

        self.config = config
        units = config.servo_model or BUILTIN_MODELS['XM430-W350']
        joints = config.joint_map or load_joint_map(default_joint_map_path())
        self.servos = ServoModel(units, joints, config.torque_speed_envelope)
        # Torque off from the start (the robot sags onto its belly), one physics step a
        # period, no envelope of its own (the servo model applies it), no joint noise
        # (the control table's units are the resolution), the EBIMU's IMU noise.
        model = load_scene(config.scene, config.rough_height, config.terrain_seed)
        self.core = SimCore(SimConfig(
            scene=config.scene, rough_height=config.rough_height,
            terrain_seed=config.terrain_seed, control_period=float(model.opt.timestep),
            hold_home_until_command=False, torque_speed_envelope=False,
            sensors=SensorConfig(seed=config.sensor_seed, joint_position_resolution=0.0,
                                 joint_velocity_noise=0.0, joint_velocity_resolution=0.0,
                                 joint_effort_noise=0.0, joint_effort_resolution=0.0),
            physics=config.physics), model=model)
        self.timestep = self.core.config.control_period
        self.bus = PhysicsBus(self.servos.ids, units, baud=config.baud_rate, pace=True,
                              usb_latency_s=config.usb_latency_s, link=config.dxl_link)
        self.motion = SimMotion()
        # No history: it is the emulator's test oracle, which nothing here reads; its
        # default 20000 lines (about 9 MB) filled over the first 200 s of a run and were
        # the 12 MB of resident-memory growth the 10-minute soak measured.
        self.imu = EbimuEmulator(self.motion, config.imu_axis_remap, seed=config.sensor_seed,
                                 link=config.imu_link, history_length=0)
        self.stats = HilStats()
        #: the collector's pauses in the simulator's process, where the process installs
        #: one (``hil_process``): a pause holds the GIL, so every wire thread waits it out
        self.gc_pauses: GcPauses | None = None
        #: where real time was lost: the physics loop's gaps and its slow steps (the
        #: emulators keep their own, ``bus.loop_gaps`` and ``imu.late_lines``)
        self.loop_gaps = GapMeter(config.stall_s)
        self.slow_steps = GapMeter(config.stall_s)
        self._truth = self.core.ground_truth()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._push_lock = threading.Lock()
        self._push = np.zeros(3)  #: torso kicks (m/s) that the next physics step applies
        self._sync()

    # --- lifecycle ----------------------------------------------------------------------
    def start(self) -> None:
        """Open both ptys (their links appear) and start the physics thread."""
        for link in (self.config.dxl_link, self.config.imu_link):
            link.parent.mkdir(parents=True, exist_ok=True)
        self.bus.start()
        self.imu.start()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name='hil-physics', daemon=True)
        self._thread.start()
        LOG.info('Dynamixel bus on %s (%s), EBIMU on %s (%s), physics every %.1f ms',
                 self.config.dxl_link, self.bus.slave_path, self.config.imu_link,
                 self.imu.path, self.timestep * 1e3)

    def stop(self) -> None:
        """Stop the physics, then unplug both emulators (their links go)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._thread = None
        self.imu.stop()
        self.bus.stop()

    # --- the loop -----------------------------------------------------------------------
    def _run(self) -> None:
        due = time.monotonic()
        self.loop_gaps.restart()
        while not self._stop.is_set():
            now = time.monotonic()
            self.loop_gaps.tick(now)
            if now < due:
                self._stop.wait(due - now)
                continue
            lag = now - due
            self.stats.max_lag_s = max(self.stats.max_lag_s, lag)
            if lag > self.config.max_lag_s:
                self.stats.resyncs += 1
                due = now
            self.step()
            self.slow_steps.observe(end := time.monotonic(), end - now)
            due += self.timestep

    def _sync(self) -> tuple[np.ndarray, np.ndarray]:
        """Present values of the current state into the table; the motors' currents and
        the joint speeds out."""
        joints = self.core.joint_reading()
        raw = self.servos.present(joints.position, joints.velocity, joints.effort)
        return self.bus.exchange(self.servos.ids, *raw), joints.velocity

    def step(self) -> None:
        """One physics step under the servos' present commands (see the module docstring)."""
        goals, qd = self._sync()
        with self._push_lock:
            push, self._push = self._push, np.zeros(3)
        if push.any():
            self.core.apply_push(push)
        self.core.apply_effort(self.servos.torque(goals, qd))
        self.core.step_control_period()
        imu = self.core.imu_reading()
        self.motion.update(imu.orientation, imu.angular_velocity, imu.linear_acceleration)
        self._truth = self.core.ground_truth()
        self.stats.steps += 1

    # --- read-out and faults (any thread) -----------------------------------------------
    @property
    def sim_time(self) -> float:
        return self.core.time

    def ground_truth(self) -> GroundTruth:
        """Torso pose and twist after the latest physics step."""
        return self._truth

    def servo_states(self) -> dict[str, np.ndarray]:
        """Torque Enable, Goal Current and Bus Watchdog per joint (JOINT_NAMES order)."""
        return self.bus.servo_states(self.servos.ids)

    def push(self, delta_v: Sequence[float]) -> None:
        """Kick the torso by ``delta_v`` (m/s, world frame) at the next physics step, as
        the sim bridge's ``sim/push`` does (the physics thread owns the MuJoCo data)."""
        kick = checked_push(delta_v)
        with self._push_lock:
            self._push = self._push + kick

    def stall_meters(self) -> dict[str, GapMeter]:
        """Where real time was lost, by thread (the README's "Stalls")."""
        return {'physics_loop': self.loop_gaps, 'physics_step': self.slow_steps,
                'bus_loop': self.bus.loop_gaps, 'imu_line': self.imu.late_lines}

    def status(self) -> dict[str, Any]:
        """What the diagnostics report, read at once: counters, the servos' control
        table, the bus's cycle as the wire sees it, the stalls (and those not yet
        reported, as (name, Gap) pairs) and the torso height."""
        servos = self.servo_states()
        ids = np.array(self.servos.ids)
        meters = self.stall_meters()
        expiries = []
        while self.bus.watchdog_expiries:  # the emulator appends, only this reads
            expiries.append(self.bus.watchdog_expiries.popleft())
        self.stats.watchdog_expiries += len(expiries)
        return {
            'sim_time_s': self.sim_time, 'physics_steps': self.stats.steps,
            'resyncs': self.stats.resyncs, 'max_lag_s': self.stats.max_lag_s,
            'torque_enabled_ids': ids[servos['torque_enable'] == 1].tolist(),
            'goal_current_max_abs': int(np.abs(servos['goal_current']).max()),
            'watchdog_expired_ids': ids[servos['bus_watchdog'] == -1].tolist(),
            #: torque on and a goal current: what still drives a motor
            'energised_ids': ids[(servos['torque_enable'] == 1)
                                 & (servos['goal_current'] != 0)].tolist(),
            'missing_ids': sorted(self.bus.faults.missing_ids),
            'imu_plugged': self.imu.plugged, 'imu_lines_sent': self.imu.lines_sent,
            'bus_replies_sent': self.bus.stats.replies_sent,
            'bus_cycles': self.bus.bus_cycles(),
            'torso_height_m': float(self._truth.position[2]),
            'stalls': {name: (m.count, m.max_s) for name, m in meters.items()},
            'new_stalls': [(name, gap) for name, m in meters.items() for gap in m.unread()],
            'watchdog_expiries': self.stats.watchdog_expiries,
            #: (monotonic time, ID, silence s) of the expiries since the last status
            'new_watchdog_expiries': expiries,
            #: collections: (count, longest s) per generation; pauses over 5 ms since the
            #: last status as (monotonic end, length s, generation)
            'gc': ({f'gen{g}': (n, m) for g, (n, m) in
                    enumerate(zip(self.gc_pauses.counts, self.gc_pauses.max_s))}
                   if self.gc_pauses else {}),
            'new_gc_pauses': self.gc_pauses.unread_long() if self.gc_pauses else [],
        }

    def set_missing_ids(self, ids: Sequence[int]) -> FaultConfig:
        """Servos that stop answering (and obeying), as a cut cable after them would."""
        return self.bus.set_faults(missing_ids=frozenset(int(i) for i in ids))

    def set_imu_plugged(self, plugged: bool) -> None:
        """Plug the EBIMU's USB cable in or pull it (its link comes and goes)."""
        if plugged:
            self.imu.replug()
        else:
            self.imu.unplug()
