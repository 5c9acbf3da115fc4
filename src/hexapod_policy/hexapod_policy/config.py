"""Parameters of ``policy_node``: one table for declaration, ``--help`` and validation.

No rclpy here: the node declares :data:`PARAMETERS` (a
:class:`~hexapod_description.params.ParamTable`) and builds :class:`NodeConfig` from the
validated values with :meth:`NodeConfig.from_values`, which raises :class:`ConfigError`
naming every bad value.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
from typing import Any, Mapping


from hexapod_description.constants import NUM_JOINTS, TORQUE_LIMIT
from hexapod_description.diagnostics import KIND_DYNAMIXEL, KIND_EBIMU
from hexapod_description.params import Param, ParameterError, ParamTable
from hexapod_policy.contract import PolicyContract
from hexapod_policy.supervisor import SupervisorConfig
from hexapod_rtmg.params import RtmgParams

LOOP_TRIGGERS = ('timer', 'joint_states')
#: The RTMG defaults the policy is trained with (gait period, command limits).
_RTMG = RtmgParams()


class ConfigError(ParameterError):
    """A parameter value is invalid; the message names each one."""


def _within_joint_limits(limit: list[float]) -> list[float]:
    """Each torque limit at most the joint's (hexapod_description.constants)."""
    over = [k for k, (value, cap) in enumerate(zip(limit, TORQUE_LIMIT)) if value > cap]
    if over:
        raise ValueError(f'exceeds the joint limit at indices {over} '
                         f'(limits {TORQUE_LIMIT.tolist()})')
    return limit


PARAMETERS = ParamTable(
    node='policy_node', package='hexapod_policy', executable='policy_node',
    summary='Runs an ONNX torque policy at the control period: joint_states, imu/data and\n'
            'cmd_vel in, clipped torques on joint_effort_cmd out, under the safety\n'
            'supervisor (services ~/enable and ~/stop, std_srvs/Trigger). Refuses to start\n'
            'when the model violates the policy contract.',
    params=(
        Param('model_path', '',
              'ONNX policy file; empty means the installed hexapod_policy/models/policy.onnx'),
        Param('control_period', 0.02, 'policy step in s (50 Hz); must match the model',
              low=0.0, open_low=True),
        Param('gait_period', _RTMG.gait_period,
              'gait-clock cycle in s (default: the RTMG default, hexapod_rtmg.params); must '
              'match the model', low=0.0, open_low=True),
        Param('action_scale', 1.0, 'N m per unit of policy action; must match the model',
              low=0.0, open_low=True),
        Param('torque_limit', [float(v) for v in TORQUE_LIMIT],
              '18 per-joint torque limits in N m, each at most the joint limit of '
              'hexapod_description.constants.TORQUE_LIMIT; must match the model',
              low=0.0, open_low=True, length=NUM_JOINTS, check=_within_joint_limits,
              rule='each at most the joint limit'),
        Param('torque_speed_limit', True,
              "pass the policy torque through the servo's torque-speed envelope "
              '(hexapod_description.actuator) before publishing it and feeding it back, as '
              'training does'),
        Param('autostart', False,
              'go active by itself once joint_states and imu/data are fresh (initial '
              'standby only; leaving safe always needs ~/enable)'),
        Param('autostart_steady_s', 0.0,
              'autostart only once the inputs have been fresh and the robot upright for '
              'this long (s): lets a graph that is still starting settle first', low=0.0),
        Param('stale_periods', 3.0,
              'a joint_states or imu/data older than this many control periods is stale',
              low=1.0),
        Param('cmd_timeout', 0.5, 'a cmd_vel older than this (s) becomes a zero command',
              low=0.0, open_low=True),
        Param('max_cmd_vel', [float(v) for v in _RTMG.cmd_limits],
              'clamp of the command (|vx| m/s, |vy| m/s, |wz| rad/s); default: the RTMG '
              'command limits the policy was trained within', low=0.0, length=3),
        Param('fall_gravity_z', -0.5,
              'projected gravity z above this is a fall (-1 upright, 0 on its side)',
              low=-1.0, high=1.0),
        Param('safe_damping_kd', 0.5, 'damping gain of the safe state, N m s/rad', low=0.0),
        Param('safe_damping_time', 1.0, 'seconds of damping in safe before torque off',
              low=0.0),
        Param('loop_trigger', 'timer',
              "'timer': step on a fixed control-period timer; 'joint_states': step when "
              'joint_states arrives (lowest latency), the timer only as a watchdog',
              choices=LOOP_TRIGGERS),
        Param('diagnostics_period', 1.0, 'period of the diagnostics message, s', low=0.0,
              open_low=True),
        Param('hardware_kinds', [KIND_DYNAMIXEL, KIND_EBIMU],
              'an ERROR status on /diagnostics from this robot (same namespace) whose '
              'hardware_id kind (the part before ":") is one of these is a hardware error '
              '(safe), whatever the name of the node that sent it'),
        Param('inference_threads', 1, 'onnxruntime intra/inter-op threads', low=1),
    ))


def default_model_path() -> str:
    """The model shipped with the package (package data), whether or not it exists."""
    return str(importlib.resources.files('hexapod_policy') / 'models' / 'policy.onnx')


@dataclasses.dataclass(frozen=True)
class NodeConfig:
    """Validated parameters of ``policy_node``."""

    model_path: str
    control_period: float
    gait_period: float
    action_scale: float
    torque_limit: tuple[float, ...]
    torque_speed_limit: bool
    autostart: bool
    autostart_steady_s: float
    stale_periods: float
    cmd_timeout: float
    max_cmd_vel: tuple[float, float, float]
    fall_gravity_z: float
    safe_damping_kd: float
    safe_damping_time: float
    loop_trigger: str
    diagnostics_period: float
    hardware_kinds: tuple[str, ...]
    inference_threads: int

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'NodeConfig':
        """Validate ``values`` (name -> value, defaults for missing names)."""
        try:
            v = PARAMETERS.validate(values)
        except ParameterError as exc:
            raise ConfigError(f'invalid parameters: {exc}') from None
        return cls(
            model_path=v['model_path'] or default_model_path(),
            control_period=v['control_period'], gait_period=v['gait_period'],
            action_scale=v['action_scale'], torque_limit=tuple(v['torque_limit']),
            torque_speed_limit=v['torque_speed_limit'], autostart=v['autostart'],
            autostart_steady_s=v['autostart_steady_s'], stale_periods=v['stale_periods'],
            cmd_timeout=v['cmd_timeout'], max_cmd_vel=tuple(v['max_cmd_vel']),
            fall_gravity_z=v['fall_gravity_z'], safe_damping_kd=v['safe_damping_kd'],
            safe_damping_time=v['safe_damping_time'], loop_trigger=v['loop_trigger'],
            diagnostics_period=v['diagnostics_period'],
            hardware_kinds=tuple(v['hardware_kinds']),
            inference_threads=v['inference_threads'])

    def contract(self) -> PolicyContract:
        """The contract a model must satisfy to run under this configuration."""
        return PolicyContract.build(action_scale=self.action_scale,
                                    torque_limit=self.torque_limit,
                                    control_period=self.control_period,
                                    gait_period=self.gait_period)

    def supervisor(self) -> SupervisorConfig:
        """The supervisor thresholds of this configuration."""
        return SupervisorConfig(
            control_period=self.control_period, stale_periods=self.stale_periods,
            cmd_timeout=self.cmd_timeout, fall_gravity_z=self.fall_gravity_z,
            safe_damping_time=self.safe_damping_time, autostart=self.autostart,
            autostart_steady_s=self.autostart_steady_s)
