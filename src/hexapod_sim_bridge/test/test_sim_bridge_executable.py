"""The installed ``sim_bridge`` executable: --help, the shipped YAML, a real process on DDS."""

import math
import os
import pathlib
import signal
import subprocess

import pytest
import rclpy
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from hexapod_description.constants import JOINT_NAMES
from hexapod_description.params import flatten
from hexapod_sim_bridge.sim_bridge_node import PARAMETERS, main

PACKAGE = 'hexapod_sim_bridge'
EXECUTABLE = pathlib.Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / 'sim_bridge'
CONFIG = pathlib.Path(get_package_share_directory(PACKAGE)) / 'config' / 'sim_bridge.yaml'


def test_help_prints_usage_and_exits_zero_without_ros(capsys):
    assert main(['sim_bridge', '--help']) == 0
    assert not rclpy.ok()
    out = capsys.readouterr().out
    assert out.startswith('usage: ros2 run hexapod_sim_bridge sim_bridge')
    assert 'joint_effort_cmd' in out and '2 refused to start' in out
    for name in PARAMETERS.names:
        assert f'  {name} (' in out
    assert "  mode (string, default 'realtime'; one of realtime, lockstep)" in out


def test_installed_executable_handles_help():
    result = subprocess.run([str(EXECUTABLE), '--help'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0
    assert 'lockstep' in result.stdout


def test_unexpected_arguments_are_refused_with_exit_2():
    result = subprocess.run([str(EXECUTABLE), '--verbose'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert 'unexpected arguments' in result.stdout + result.stderr


def test_shipped_yaml_holds_exactly_the_declared_defaults():
    params = flatten(yaml.safe_load(CONFIG.read_text())['/**']['ros__parameters'])
    declared = PARAMETERS.defaults()
    assert tuple(params) == PARAMETERS.names  # same names, same order
    for name, default in declared.items():
        assert type(params[name]) is type(default), name
        if isinstance(default, float):
            assert math.isclose(params[name], default, rel_tol=1e-12), name
        else:
            assert params[name] == default, name
    assert PARAMETERS.validate(params) == PARAMETERS.validate(declared)


def _start(*ros_args: str, params_file: bool = True) -> subprocess.Popen:
    files = ['--params-file', str(CONFIG)] if params_file else []
    return subprocess.Popen([str(EXECUTABLE), '--ros-args', *files, *ros_args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ))


def _finish(proc: subprocess.Popen, interrupt: bool) -> str:
    """Stop the process (SIGINT, then SIGKILL as a last resort); return its output."""
    if interrupt:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def test_process_with_shipped_yaml_publishes_and_stops_cleanly(ros):
    proc = _start('-p', 'mode:=lockstep', '-p', 'lockstep_timeout:=0.02')
    try:
        ros.spin_until(lambda: len(ros.received['joint_states']) >= 3
                       and ros.received['/clock'] and ros.received['imu/data'])
        assert list(ros.received['joint_states'][-1].name) == list(JOINT_NAMES)
        assert ros.received['imu/data'][-1].header.frame_id == 'imu_link'
    finally:
        out = _finish(proc, interrupt=True)
    assert proc.returncode == 0, out
    assert "scene 'flat', mode lockstep" in out


# rcl keeps a params-file value when a later -p gives the same name another type, so
# the type error is shown without the file.
@pytest.mark.parametrize('value, params_file, expected', [
    ('mode:=fast', True, "mode must be one of ['realtime', 'lockstep'], got 'fast'"),
    ('sensors.gyro_noise:=-1.0', True, 'sensors.gyro_noise: Invalid parameter value (-1.0)'),
    ('kp:=fifty', False, "kp must be a finite number, got 'fifty'"),
    ('control_period:=0.012', True, 'not a whole multiple of the physics timestep'),
    ('scene:=moon', True, "scene 'moon' is neither one of"),
])
def test_process_with_a_bad_parameter_refuses_with_exit_2(value, params_file, expected):
    proc = _start('-p', value, params_file=params_file)
    out = _finish(proc, interrupt=False)
    assert proc.returncode == 2, out
    assert 'refusing to start: ' in out
    assert expected in out
