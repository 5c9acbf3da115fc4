"""driver_node's parameter table, in this process: descriptors, start-up refusals,
run-time sets while unconfigured, ``--help`` and the exit status of ``main``.

The nodes here are built but never configured (no port is opened); the lifecycle and the
bus are covered by test_driver_node*.py against the emulator.
"""

from __future__ import annotations

import math
import os
import pathlib
import signal
import subprocess
import sys

import pytest
import rclpy
import yaml
from ament_index_python.packages import get_package_prefix
from dynamixel_sdk import PortHandler
from hexapod_description.params import ParameterError
from rclpy.context import Context
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

import hexapod_driver
from hexapod_driver import driver_node, protocol
from hexapod_driver.bus import SUPPORTED_BAUD_RATES
from hexapod_driver.driver_node import PARAMETERS, DriverNode


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.fixture
def keep_signal_handlers():
    """``main`` installs its own SIGINT/SIGTERM handlers (stop flags): give pytest its own
    back afterwards, so a Ctrl-C still stops the test run."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


def _node(ctx: Context, **overrides) -> DriverNode:
    return DriverNode(context=ctx, use_global_arguments=False,
                      parameter_overrides=[Parameter(n, value=v) for n, v in overrides.items()])


def test_every_parameter_is_described_with_its_range(context: Context) -> None:
    node = _node(context)
    try:
        for param in PARAMETERS.params:
            desc = node.describe_parameter(param.name)
            assert desc.description == param.description and desc.description, param.name
            assert not desc.read_only, f'{param.name}: settable while unconfigured'
            assert desc.additional_constraints.startswith(param.type_name), param.name
            if param.constraints():
                assert param.constraints() in desc.additional_constraints, param.name
            ranges = list(desc.floating_point_range) + list(desc.integer_range)
            if param.low is None and param.high is None:
                assert not ranges, param.name
                continue
            (span,) = ranges
            assert span.from_value == param.low, param.name
            unbounded = math.inf if param.element_type is float else 2 ** 63 - 1
            assert span.to_value == (unbounded if param.high is None else param.high)
    finally:
        node.destroy_node()


def test_the_table_says_what_the_driver_accepts() -> None:
    assert PARAMETERS['control_mode'].choices == ('torque', 'position', 'current_position')
    assert PARAMETERS['baud_rate'].choices == SUPPORTED_BAUD_RATES
    # The limits DriverSettings holds the core to, so ros2 param describe shows them.
    for name, low, high in [('rate_hz', 1.0, 1000.0), ('latency_timer_ms', 0.0, 255.0),
                            ('shutdown_bits', 0, 255), ('bus_watchdog_ms', 0, 2540),
                            ('command_timeout_periods', 1, 100), ('bus_error_window', 1, 1000),
                            ('damping_kd', 0.0, 10.0), ('health_period_s', 0.1, 60.0),
                            ('diagnostics_period_s', 0.1, 10.0)]:
        assert (PARAMETERS[name].low, PARAMETERS[name].high) == (low, high), name
    assert PARAMETERS['latency_timer_ms'].open_low
    assert PARAMETERS.validate({'bus_watchdog_ms': 0})['bus_watchdog_ms'] == 0
    with pytest.raises(ParameterError, match='bus_watchdog_ms must be a multiple of 20'):
        PARAMETERS.validate({'bus_watchdog_ms': 30})
    with pytest.raises(ParameterError, match='port must not be empty'):
        PARAMETERS.validate({'port': ' '})


def test_supported_baud_rates_are_the_servos_that_dynamixel_sdk_opens() -> None:
    sdk = PortHandler('/dev/null')
    assert set(SUPPORTED_BAUD_RATES) <= set(protocol.BAUD_RATE_VALUES.values())
    assert all(sdk.getCFlagBaud(rate) > 0 for rate in SUPPORTED_BAUD_RATES)
    left_out = set(protocol.BAUD_RATE_VALUES.values()) - set(SUPPORTED_BAUD_RATES)
    assert left_out and all(sdk.getCFlagBaud(rate) < 0 for rate in left_out)


#: (parameter, bad value, what the refusal says). Outside the descriptor's range rclpy
#: itself refuses the value ('out of range'); inside it the table or DriverSettings does.
BAD_VALUES = [
    ('rate_hz', 0.5, 'out of range'),
    ('latency_timer_ms', 300.0, 'out of range'),
    ('control_mode', 'velocity', 'control_mode must be one of'),
    ('baud_rate', 4_500_000, 'baud_rate must be one of'),
    ('bus_watchdog_ms', 30, 'bus_watchdog_ms must be a multiple of 20'),
    ('bus_watchdog_ms', 4000, 'out of range'),
    ('shutdown_bits', 2, 'shutdown_bits = 2: must combine the bits'),
    ('command_timeout_periods', 0, 'out of range'),
    ('damping_kd', -0.1, 'out of range'),
    ('diagnostics_period_s', 0.05, 'out of range'),
    ('port', '', 'port must not be empty'),
    ('fast_sync_read', 'yes', 'fast_sync_read must be true or false'),
]


@pytest.mark.parametrize('name, value, says', BAD_VALUES)
def test_a_bad_value_at_start_refuses_the_node(context: Context, name: str, value: object,
                                               says: str) -> None:
    with pytest.raises(ParameterError) as exc:
        _node(context, **{name: value})
    assert name in str(exc.value) and says in str(exc.value)


@pytest.mark.parametrize('name, value, says', BAD_VALUES)
def test_a_bad_set_while_unconfigured_is_refused_with_the_reason(
        context: Context, name: str, value: object, says: str) -> None:
    node = _node(context)
    try:
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert name in result.reason and says in result.reason
        assert node.get_parameter(name).value == PARAMETERS[name].default
    finally:
        node.destroy_node()


def test_an_int_for_a_float_parameter_is_that_float(context: Context) -> None:
    node = _node(context, rate_hz=100, damping_kd=1)
    try:
        assert node.set_parameters([Parameter('health_period_s', value=2)])[0].successful
    finally:
        node.destroy_node()


def test_a_good_set_while_unconfigured_is_taken(context: Context) -> None:
    node = _node(context)
    try:
        for name, value in [('control_mode', 'position'), ('rate_hz', 100.0),
                            ('port', '/dev/u2d2'), ('bus_watchdog_ms', 0),
                            ('autostart', False)]:
            assert node.set_parameters([Parameter(name, value=value)])[0].successful, name
            assert node.get_parameter(name).value == value
    finally:
        node.destroy_node()


def test_configure_reads_the_values_set_since_the_start(context: Context,
                                                        tmp_path: pathlib.Path) -> None:
    node = _node(context, port=str(tmp_path / 'no_adapter'))
    try:
        assert node.set_parameters([Parameter('diagnostics_period_s', value=0.5),
                                    Parameter('port', value=str(tmp_path / 'other'))])[0] \
            .successful
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE  # no adapter
        (bus,) = node._diagnostics()
        assert 'cannot start the bus on' in bus.message and 'other' in bus.message
        assert bus.hardware_id == f'dynamixel:{tmp_path / "other"}'
        assert node._diag_timer.timer_period_ns == 500_000_000
    finally:
        node.destroy_node()


def test_unconfigured_diagnostics_name_the_bus_without_a_port(context: Context) -> None:
    node = DriverNode(context=context, namespace='/robot_a', use_global_arguments=False)
    try:
        (bus,) = node._diagnostics()
        assert bus.name == 'robot_a/driver_node: bus'
        assert bus.hardware_id == 'dynamixel:none'
        assert bus.message == 'unconfigured'
    finally:
        node.destroy_node()


def test_shipped_config_lists_every_parameter_with_its_default() -> None:
    config = pathlib.Path(driver_node.__file__).resolve().parents[4] / 'share' / \
        'hexapod_driver' / 'config' / 'driver.yaml'
    if not config.exists():  # running from the source tree
        config = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'driver.yaml'
    values = yaml.safe_load(config.read_text())['/**']['ros__parameters']
    assert tuple(values) == PARAMETERS.names
    assert values == PARAMETERS.defaults()


def test_help_lists_every_parameter_without_starting_ros(capsys) -> None:
    assert driver_node.main(['driver_node', '--help']) == 0
    assert not rclpy.ok()
    text = capsys.readouterr().out
    assert text.startswith('usage: ros2 run hexapod_driver driver_node')
    for name in PARAMETERS.names:
        assert f'  {name} (' in text
    assert 'exit status: 0' in text


def test_main_returns_2_for_a_bad_parameter_and_for_stray_arguments(
        keep_signal_handlers) -> None:
    assert driver_node.main(['driver_node', '--ros-args', '-p', 'rate_hz:=0.0']) == 2
    assert not rclpy.ok()
    assert driver_node.main(['driver_node', 'stray']) == 2


def test_the_console_entry_point_returns_main_s_status(keep_signal_handlers,
                                                       monkeypatch, capsys) -> None:
    monkeypatch.setattr(sys, 'argv', ['driver_node', '--help'])
    assert hexapod_driver.driver_node_entry() == 0
    monkeypatch.setattr(sys, 'argv', ['driver_node', '--ros-args', '-p', 'shutdown_bits:=-1'])
    assert hexapod_driver.driver_node_entry() == 2


def test_installed_executable_exits_0_for_help_and_2_for_a_bad_value() -> None:
    # Found as ros2 run finds it (the ament index), whichever tree the test imports from.
    exe = pathlib.Path(get_package_prefix('hexapod_driver')) / 'lib' / 'hexapod_driver' / \
        'driver_node'
    done = subprocess.run([sys.executable, str(exe), '--help'], capture_output=True,
                          text=True, timeout=60, env=os.environ.copy())
    assert done.returncode == 0, done.stderr
    assert 'usage: ros2 run hexapod_driver driver_node' in done.stdout
    done = subprocess.run([sys.executable, str(exe), '--ros-args', '-p', 'damping_kd:=-1.0'],
                          capture_output=True, text=True, timeout=60, env=os.environ.copy())
    assert done.returncode == 2, done.stderr
    assert 'refusing to start' in done.stderr and 'damping_kd' in done.stderr
