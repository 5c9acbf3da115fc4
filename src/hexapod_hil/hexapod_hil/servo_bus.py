"""The Dynamixel side of the HIL simulator: emulated servos whose motors are MuJoCo joints.

:class:`PhysicsBus` is the driver package's :class:`~hexapod_driver.emulator.DxlEmulator`
(Protocol 2.0 on a pty, control table, bus watchdog, faults, paced replies) with servos
whose present values come from the physics instead of the emulator's own followers.
:class:`ServoModel` turns what the control table holds into joint torques and the joint
state back into control-table values, with the joint map's IDs, directions and offsets:

* torque: Goal Current (already clipped to Current Limit by the servo) x current unit x
  the torque constant ``k_t`` of the driver's ``units`` table (the linear model the
  policy is trained against), zero while Torque Enable is 0 or in a position mode, then
  the torque-speed envelope of ``hexapod_description.actuator`` at the joint speed of
  this physics step (as the motor does);
* present values: the horn angle and rate of each joint, and the current of the torque
  the motor delivered, rounded to the control table's units.

No rclpy.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from hexapod_description.actuator import torque_speed_limit
from hexapod_description.constants import TORQUE_LIMIT, VELOCITY_LIMIT
from hexapod_driver import protocol as p
from hexapod_driver.emulator import DxlEmulator, EmulatedServo
from hexapod_driver.joint_map import JointMap
from hexapod_driver.units import RPM_TO_RAD_S, ServoModel as UnitsModel

LOG = logging.getLogger('hexapod_hil.servo_bus')


class PhysicsServo(EmulatedServo):
    """An emulated servo whose present values the physics writes (:meth:`set_present`)."""

    def _update_present(self, dt: float) -> None:
        """Nothing to follow: the physics sets the present values every step."""

    def drive(self) -> int:
        """Goal Current (raw) that reaches the motor now: 0 unless torque is on in
        current mode (position modes are not modelled: the motor stays limp)."""
        if not self.torque_on or self.get('operating_mode') != p.OperatingMode.CURRENT:
            return 0
        limit = self.get('current_limit')
        return max(-limit, min(limit, self.get('goal_current')))

    def set_present(self, position: int, velocity: int, current: int) -> None:
        """Write Present Position, Velocity and Current (raw control-table values)."""
        self._set('present_position', position)
        self._set('present_velocity', velocity)
        self._set('present_current', current if self.torque_on else 0)


class PhysicsBus(DxlEmulator):
    """The emulated bus of :class:`PhysicsServo` servos; one exchange per physics step."""

    servo_class = PhysicsServo

    def exchange(self, ids: list[int], position: np.ndarray, velocity: np.ndarray,
                 current: np.ndarray) -> np.ndarray:
        """Write the present values of ``ids`` (raw, in that order) and return the Goal
        Current each motor is driven with, under the bus lock (one consistent cycle)."""
        goals = np.zeros(len(ids), dtype=np.int64)
        with self._lock:
            for k, dxl_id in enumerate(ids):
                servo = self.servos[dxl_id]
                assert isinstance(servo, PhysicsServo)
                servo.set_present(int(position[k]), int(velocity[k]), int(current[k]))
                goals[k] = servo.drive()
        return goals

    def servo_states(self, ids: list[int]) -> dict[str, np.ndarray]:
        """Torque Enable, Goal Current and Bus Watchdog of ``ids`` (for checks and tests)."""
        with self._lock:
            return {name: np.array([self.servos[i].get(name) for i in ids], dtype=np.int64)
                    for name in ('torque_enable', 'goal_current', 'bus_watchdog')}


@dataclasses.dataclass(frozen=True)
class ServoModel:
    """Control table <-> joint quantities for the 18 servos of one joint map."""

    units: UnitsModel
    joints: JointMap
    envelope: bool = True  #: apply the torque-speed envelope per physics step

    @property
    def ids(self) -> list[int]:
        return self.joints.id_list

    def torque(self, goal_current: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Joint torques (N m, JOINT_NAMES order) of raw motor currents at joint speed ``qd``."""
        horn = self.units.current_to_torque(goal_current)
        tau = np.clip(self.joints.joint_rate(horn), -TORQUE_LIMIT, TORQUE_LIMIT)
        if self.envelope:
            tau = torque_speed_limit(tau, qd, TORQUE_LIMIT, VELOCITY_LIMIT)
        return tau

    def present(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Raw Present Position, Velocity and Current of the joint state and torque."""
        u, j = self.units, self.joints
        position = u.rad_to_position(j.horn_position(q))
        velocity = np.rint(j.horn_rate(qd) / (u.velocity_unit_rpm * RPM_TO_RAD_S))
        current = np.rint(j.horn_rate(tau) / u.torque_constant / u.current_unit)
        return position, velocity.astype(np.int64), current.astype(np.int64)
