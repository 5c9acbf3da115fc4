"""Diagnostics conventions: names, hardware ids, keys, levels (no ROS graph needed)."""

from __future__ import annotations

import pytest

from hexapod_description.diagnostics import (Level, hardware_id, hardware_kind, make_status,
                                             status_namespace, status_prefix, values_of)
from hexapod_description.safety import SafetyState


def test_status_names_carry_the_namespace_so_robots_stay_apart():
    assert status_prefix('/', 'driver_node') == 'driver_node'
    assert status_prefix('/hexapod', 'left_bus') == 'hexapod/left_bus'
    assert status_namespace('driver_node: bus') == ''
    assert status_namespace('hexapod/left_bus: coxa_lf') == 'hexapod'
    assert status_namespace('a/b/imu: EBIMU-9DOFV5') == 'a/b'


def test_hardware_kind_is_the_word_before_the_colon():
    assert hardware_id('dynamixel', '/dev/ttyUSB0') == 'dynamixel:/dev/ttyUSB0'
    assert hardware_kind('dynamixel:/dev/ttyUSB0#3') == 'dynamixel'
    assert hardware_kind('ebimu:/dev/ttyUSB1') == 'ebimu'
    assert hardware_kind('hexapod') == ''  # no kind: never taken for hardware
    assert hardware_kind('Driver Node:x') == ''
    with pytest.raises(ValueError):
        hardware_id('Dyna mixel', 'x')


def test_make_status_enforces_the_key_style_and_a_hardware_kind():
    status = make_status('hexapod/driver_node', 'bus', Level.ERROR, 'safe: bus errors',
                         {'cycle_time_ms_p99': 1.5, 'fast_sync_read': False},
                         'dynamixel:/dev/ttyUSB0')
    assert status.name == 'hexapod/driver_node: bus'
    assert Level.of(status.level) is Level.ERROR and status.level == b'\x02'
    assert values_of(status) == {'cycle_time_ms_p99': '1.5', 'fast_sync_read': 'false'}
    with pytest.raises(ValueError, match='snake_case'):
        make_status('n', 'c', Level.OK, '', {'command age [s]': 1}, 'hexapod:n')
    with pytest.raises(ValueError, match='kind'):
        make_status('n', 'c', Level.OK, '', {}, 'hexapod')


def test_safety_states_print_as_their_value():
    assert f'{SafetyState.SAFE}' == 'safe' and str(SafetyState.ACTIVE) == 'active'
    assert SafetyState('standby') is SafetyState.STANDBY
