"""Parameters of ``policy_node``: one table for declaration, ``--help`` and validation.

No rclpy here: the node declares each :data:`PARAMETERS` entry with its typed default
and description, reads the values back into a mapping and calls
:meth:`NodeConfig.from_values`, which raises :class:`ConfigError` naming every bad value.
"""

from __future__ import annotations

import array
import dataclasses
import importlib.resources
import math
from typing import Any, Callable, Mapping

import numpy as np

from hexapod_description.constants import NUM_JOINTS, TORQUE_LIMIT
from hexapod_policy.contract import PolicyContract
from hexapod_policy.supervisor import SupervisorConfig
from hexapod_rtmg.params import RtmgParams

LOOP_TRIGGERS = ('timer', 'joint_states')
#: The RTMG defaults the policy is trained with (gait period, command limits).
_RTMG = RtmgParams()


class ConfigError(ValueError):
    """A parameter value is invalid; the message names each one."""


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """A parameter's name, typed default and description (shown by ``--help``)."""

    name: str
    default: Any
    description: str


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('model_path', '',
              'ONNX policy file; empty means the installed hexapod_policy/models/policy.onnx'),
    ParamSpec('control_period', 0.02, 'policy step in s (50 Hz); must match the model'),
    ParamSpec('gait_period', _RTMG.gait_period,
              'gait-clock cycle in s (default: the RTMG default, hexapod_rtmg.params); must '
              'match the model'),
    ParamSpec('action_scale', 1.0, 'N m per unit of policy action; must match the model'),
    ParamSpec('torque_limit', [float(v) for v in TORQUE_LIMIT],
              '18 per-joint torque limits in N m, each at most the joint limit of '
              'hexapod_description.constants.TORQUE_LIMIT; must match the model'),
    ParamSpec('torque_speed_limit', True,
              "pass the policy torque through the servo's torque-speed envelope "
              '(hexapod_description.actuator) before publishing it and feeding it back, as '
              'training does'),
    ParamSpec('autostart', False,
              'go active by itself once joint_states and imu/data are fresh (initial '
              'standby only; leaving safe always needs ~/enable)'),
    ParamSpec('autostart_steady_s', 0.0,
              'autostart only once the inputs have been fresh and the robot upright for '
              'this long (s): lets a graph that is still starting settle first'),
    ParamSpec('stale_periods', 3.0,
              'a joint_states or imu/data older than this many control periods is stale'),
    ParamSpec('cmd_timeout', 0.5, 'a cmd_vel older than this (s) becomes a zero command'),
    ParamSpec('max_cmd_vel', [float(v) for v in _RTMG.cmd_limits],
              'clamp of the command (|vx| m/s, |vy| m/s, |wz| rad/s); default: the RTMG '
              'command limits the policy was trained within'),
    ParamSpec('fall_gravity_z', -0.5,
              'projected gravity z above this is a fall (-1 upright, 0 on its side)'),
    ParamSpec('safe_damping_kd', 0.5, 'damping gain of the safe state, N m s/rad'),
    ParamSpec('safe_damping_time', 1.0, 'seconds of damping in safe before torque off'),
    ParamSpec('loop_trigger', 'timer',
              "'timer': step on a fixed control-period timer; 'joint_states': step when "
              'joint_states arrives (lowest latency), the timer only as a watchdog'),
    ParamSpec('diagnostics_period', 1.0, 'period of the diagnostics message, s'),
    ParamSpec('hardware_diagnostic_prefixes', ['driver_node', 'imu_node'],
              'a diagnostics status at ERROR level whose name starts with one of these '
              'is a hardware error (safe)'),
    ParamSpec('inference_threads', 1, 'onnxruntime intra/inter-op threads'),
)
PARAMETER_NAMES = tuple(p.name for p in PARAMETERS)


def default_model_path() -> str:
    """The model shipped with the package (package data), whether or not it exists."""
    return str(importlib.resources.files('hexapod_policy') / 'models' / 'policy.onnx')


def _number(value: Any) -> bool:
    """True for a finite int or float (bool excluded)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _vector(value: Any, length: int) -> np.ndarray | None:
    """``value`` as a finite float vector of ``length``, or None."""
    if not (isinstance(value, (list, tuple, array.array)) and len(value) == length
            and all(_number(x) for x in value)):
        return None
    return np.asarray(value, dtype=np.float64)


#: name -> (test, rule text) for the scalar parameters.
_SCALAR_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    'model_path': (lambda x: isinstance(x, str), 'a path string'),
    'control_period': (lambda x: _number(x) and x > 0.0, 'a number > 0'),
    'gait_period': (lambda x: _number(x) and x > 0.0, 'a number > 0'),
    'action_scale': (lambda x: _number(x) and x > 0.0, 'a number > 0'),
    'autostart': (lambda x: isinstance(x, bool), 'true or false'),
    'torque_speed_limit': (lambda x: isinstance(x, bool), 'true or false'),
    'autostart_steady_s': (lambda x: _number(x) and x >= 0.0, 'a number >= 0'),
    'stale_periods': (lambda x: _number(x) and x >= 1.0, 'a number >= 1'),
    'cmd_timeout': (lambda x: _number(x) and x > 0.0, 'a number > 0'),
    'fall_gravity_z': (lambda x: _number(x) and -1.0 <= x <= 1.0, 'a number in [-1, 1]'),
    'safe_damping_kd': (lambda x: _number(x) and x >= 0.0, 'a number >= 0'),
    'safe_damping_time': (lambda x: _number(x) and x >= 0.0, 'a number >= 0'),
    'loop_trigger': (lambda x: x in LOOP_TRIGGERS, f'one of {LOOP_TRIGGERS}'),
    'diagnostics_period': (lambda x: _number(x) and x > 0.0, 'a number > 0'),
    'inference_threads': (lambda x: isinstance(x, int) and not isinstance(x, bool) and x >= 1,
                          'an integer >= 1'),
}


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
    hardware_diagnostic_prefixes: tuple[str, ...]
    inference_threads: int

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'NodeConfig':
        """Validate ``values`` (name -> value, defaults for missing names)."""
        unknown = set(values) - set(PARAMETER_NAMES)
        if unknown:
            raise ConfigError(f'unknown parameters: {sorted(unknown)}')
        v = {p.name: values.get(p.name, p.default) for p in PARAMETERS}
        problems = [f'{name} must be {rule}, got {v[name]!r}'
                    for name, (test, rule) in _SCALAR_RULES.items() if not test(v[name])]
        limit = _vector(v['torque_limit'], NUM_JOINTS)
        if limit is None or not np.all((limit > 0.0) & (limit <= TORQUE_LIMIT)):
            problems.append(f'torque_limit must be {NUM_JOINTS} numbers in (0, joint limit '
                            f'{TORQUE_LIMIT.tolist()}], got {v["torque_limit"]!r}')
        cmd = _vector(v['max_cmd_vel'], 3)
        if cmd is None or not np.all(cmd >= 0.0):
            problems.append(f'max_cmd_vel must be 3 finite numbers >= 0, got {v["max_cmd_vel"]!r}')
        prefixes = v['hardware_diagnostic_prefixes']
        if not (isinstance(prefixes, (list, tuple)) and all(isinstance(x, str) for x in prefixes)):
            problems.append(f'hardware_diagnostic_prefixes must be a list of strings, '
                            f'got {prefixes!r}')
        if problems or limit is None or cmd is None:  # a None vector has added a problem
            raise ConfigError('invalid parameters: ' + '; '.join(problems))
        return cls(
            model_path=v['model_path'] or default_model_path(),
            control_period=float(v['control_period']), gait_period=float(v['gait_period']),
            action_scale=float(v['action_scale']),
            torque_limit=tuple(float(x) for x in limit),
            torque_speed_limit=bool(v['torque_speed_limit']), autostart=bool(v['autostart']),
            autostart_steady_s=float(v['autostart_steady_s']),
            stale_periods=float(v['stale_periods']), cmd_timeout=float(v['cmd_timeout']),
            max_cmd_vel=(float(cmd[0]), float(cmd[1]), float(cmd[2])),
            fall_gravity_z=float(v['fall_gravity_z']),
            safe_damping_kd=float(v['safe_damping_kd']),
            safe_damping_time=float(v['safe_damping_time']), loop_trigger=v['loop_trigger'],
            diagnostics_period=float(v['diagnostics_period']),
            hardware_diagnostic_prefixes=tuple(v['hardware_diagnostic_prefixes']),
            inference_threads=int(v['inference_threads']))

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


def usage() -> str:
    """``--help`` text listing every parameter with its default."""
    lines = ['usage: ros2 run hexapod_policy policy_node [--ros-args -p NAME:=VALUE ...]',
             '',
             'Runs an ONNX torque policy at the control period: joint_states, imu/data and',
             'cmd_vel in, clipped torques on joint_effort_cmd out, under the safety',
             'supervisor (services ~/enable and ~/stop, std_srvs/Trigger). Refuses to start',
             'when the model violates the policy contract. Parameters:', '']
    for p in PARAMETERS:
        lines.append(f'  {p.name} (default {p.default!r})')
        lines.append(f'      {p.description}')
    return '\n'.join(lines)
