"""One policy step from the latest sensor state to a torque command, without ROS.

``policy_node`` is a thin layer over :class:`PolicyController`; so are the tests and the
no-ROS deployment checks that run the shipped ONNX on the sim bridge's physics: the
parity tests (``tests/test_deploy_parity.py``) and the no-ROS reference run of
``make sim`` (``hexapod_bringup.reference``). What must match training step for step
lives here and only here:

* the gait clock starts at phase 0 on the first step and advances one control period per
  step (a late step does not make it skip ahead of the body it describes);
* the observation is built in the runner's preallocated buffer by
  :mod:`hexapod_policy.observation`, the module training uses;
* the torque goes through the servo's torque-speed envelope at the measured joint speed
  (``torque_speed_limit``), as training applies it, and that torque is what the next
  observation reports as the previous command (slice 45:63), unless the caller sends
  something else (damping, zeros) and says so with :meth:`PolicyController.sent`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hexapod_description.actuator import torque_speed_limit
from hexapod_description.constants import NUM_JOINTS, SERVO_NO_LOAD_SPEED
from hexapod_policy.observation import build_observation
from hexapod_policy.runner import InferenceStatus, PolicyRunner
from hexapod_rtmg.gait import GaitClock


class PolicyController:
    """Gait clock, observation, inference and envelope of one robot.

    Args:
        runner: the loaded, contract-checked policy.
        control_period: seconds per step (the gait advances this much per step).
        gait_period: gait cycle of the RTMG the policy was trained with (s).
        torque_limit: per-joint torque clip (N m), scalar or (18,).
        torque_speed_limit: apply the servo's torque-speed envelope to the torque.
        stall_torque: the envelope's torque at rest (N m); None: ``torque_limit``.
        no_load_speed: the envelope's zero-torque speed (rad/s).
    """

    def __init__(self, runner: PolicyRunner, control_period: float, gait_period: float,
                 torque_limit: float | Sequence[float] | np.ndarray,
                 torque_speed_limit: bool = True,
                 stall_torque: float | Sequence[float] | np.ndarray | None = None,
                 no_load_speed: float = SERVO_NO_LOAD_SPEED) -> None:
        self.runner = runner
        self.control_period = float(control_period)
        self.gait = GaitClock(gait_period, 1)
        self.torque_limit = np.asarray(torque_limit, dtype=np.float64)
        self.torque_speed_limit = torque_speed_limit
        self.stall_torque = (self.torque_limit if stall_torque is None
                             else np.asarray(stall_torque, dtype=np.float64))
        self.no_load_speed = float(no_load_speed)
        self.prev_tau = np.zeros((1, NUM_JOINTS))  #: what the last step sent (N m)
        self._running = False

    @property
    def tau(self) -> np.ndarray:
        """The torque of the last successful :meth:`step` (N m, JOINT_NAMES order)."""
        return self.runner.tau

    def restart(self) -> None:
        """The next step starts a new gait cycle (after standby or safe)."""
        self._running = False

    def sent(self, tau: np.ndarray) -> None:
        """Record the torque actually sent this step (fed back by the next observation)."""
        self.prev_tau[0] = tau

    def step(self, gyro: np.ndarray, quat: np.ndarray, command: np.ndarray, q: np.ndarray,
             qd: np.ndarray) -> InferenceStatus:
        """Run one policy step on ``(1, n)`` rows of the inputs; on OK :attr:`tau` holds the
        torque to send, already recorded as the previous command."""
        if self._running:
            self.gait.advance(self.control_period)
        else:
            self.gait.reset()
            self._running = True
        build_observation(gyro, quat, command, q, qd, self.prev_tau, self.gait.phase,
                          out=self.runner.obs)
        status = self.runner.run()
        if status is InferenceStatus.OK:
            if self.torque_speed_limit:
                self.runner.tau[:] = torque_speed_limit(self.runner.tau, qd[0],
                                                        self.stall_torque, self.no_load_speed)
            self.prev_tau[0] = self.runner.tau
        return status
