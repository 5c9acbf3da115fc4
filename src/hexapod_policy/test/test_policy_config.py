"""policy_node parameters: defaults, validation naming each bad value, the shipped YAML."""

from __future__ import annotations

import math
import os

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory

from hexapod_description.constants import TORQUE_LIMIT
from hexapod_policy.config import (
    PARAMETERS, ConfigError, NodeConfig, default_model_path)
from hexapod_rtmg.params import RtmgParams


def test_defaults_are_valid_and_consistent():
    config = NodeConfig.from_values({})
    assert config.model_path == default_model_path()
    assert config.model_path.endswith(os.path.join('hexapod_policy', 'models', 'policy.onnx'))
    contract = config.contract()
    assert contract.torque_limit == tuple(TORQUE_LIMIT.tolist())
    assert contract.control_period == config.control_period == 0.02
    assert config.supervisor().stale_after == pytest.approx(0.06)
    rtmg = RtmgParams()
    assert config.gait_period == contract.gait_period == rtmg.gait_period
    assert config.max_cmd_vel == tuple(rtmg.cmd_limits.tolist())


@pytest.mark.parametrize('name, value, message', [
    ('control_period', 0.0, 'control_period must be > 0, got 0.0'),
    ('gait_period', math.inf, 'gait_period must be a finite number, got inf'),
    ('action_scale', 'big', "action_scale must be a finite number, got 'big'"),
    ('autostart', 1, 'autostart must be true or false, got 1'),
    ('stale_periods', 0.5, 'stale_periods must be >= 1, got 0.5'),
    ('fall_gravity_z', 2.0, 'fall_gravity_z must be in [-1, 1], got 2.0'),
    ('safe_damping_kd', -1.0, 'safe_damping_kd must be >= 0, got -1.0'),
    ('loop_trigger', 'often', "loop_trigger must be one of ['timer', 'joint_states']"),
    ('inference_threads', 0, 'inference_threads must be >= 1, got 0'),
    ('inference_threads', 1.0, 'inference_threads must be an integer, got 1.0'),
    ('torque_limit', [3.8] * 17, 'torque_limit must have 18 elements, got 17'),
    ('torque_limit', [5.0] * 18, 'torque_limit exceeds the joint limit at indices [0, 1'),
    ('torque_limit', [1.0] * 17 + [0.0], 'torque_limit [17] must be > 0, got 0.0'),
    ('max_cmd_vel', [0.1, -0.1, 0.1], 'max_cmd_vel [1] must be >= 0, got -0.1'),
    ('hardware_kinds', [1], 'hardware_kinds [0] must be a string, got 1'),
])
def test_each_bad_value_is_named(name, value, message):
    with pytest.raises(ConfigError, match='invalid parameters') as info:
        NodeConfig.from_values({name: value})
    assert message in str(info.value)


def test_all_problems_reported_together_and_unknown_names_refused():
    with pytest.raises(ConfigError) as info:
        NodeConfig.from_values({'control_period': -1.0, 'cmd_timeout': 0.0})
    assert 'control_period' in str(info.value) and 'cmd_timeout' in str(info.value)
    with pytest.raises(ConfigError, match="unknown parameter 'rate'"):
        NodeConfig.from_values({'rate': 50})


def test_a_lower_torque_limit_is_allowed():
    config = NodeConfig.from_values({'torque_limit': [1.0] * 18})
    assert config.contract().torque_limit == (1.0,) * 18


def test_shipped_yaml_holds_valid_values_for_known_parameters():
    path = os.path.join(get_package_share_directory('hexapod_policy'), 'config', 'policy.yaml')
    with open(path, encoding='utf-8') as stream:
        values = yaml.safe_load(stream)['/**']['ros__parameters']
    assert set(values) <= set(PARAMETERS.names)
    # Defaults from the constants and the RTMG, not retyped in the YAML:
    assert set(PARAMETERS.names) - set(values) == {'torque_limit', 'gait_period', 'max_cmd_vel'}
    config = NodeConfig.from_values(values)
    defaults = NodeConfig.from_values({})
    assert config == defaults  # the YAML documents the defaults


def test_help_lists_every_parameter_with_its_default_and_range():
    text = PARAMETERS.help_text()
    assert 'control_period (double, default 0.02; > 0)' in text
    assert "loop_trigger (string, default 'timer'; one of timer, joint_states)" in text
    for spec in PARAMETERS.params:
        assert f'  {spec.name} ({spec.type_name}, default ' in text
