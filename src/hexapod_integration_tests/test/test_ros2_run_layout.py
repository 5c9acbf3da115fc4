"""The ``ros2 run <package> <executable>`` layout of the colcon install.

There is no ``ros2`` CLI on our registries, so this resolves executables the way
``ros2 run`` does: the ament index gives the package prefix, and the executable is
``<prefix>/lib/<package>/<executable>``. Every executable the project documents must be
there and start (``--help`` exits 0 with a usage line), and nothing undocumented may be.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import pytest
from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes

from workspace_root import REPO_ROOT

#: Executables documented in docs/design.md §3 and the README (package -> executables).
DOCUMENTED: dict[str, tuple[str, ...]] = {
    'hexapod_sim_bridge': ('sim_bridge',),
    'hexapod_policy': ('policy_node',),
    'hexapod_rtmg': ('rtmg_node',),
    'hexapod_driver': ('driver_node', 'dxl_emulator'),
    'hexapod_imu': ('imu_node', 'imu_emulator'),
    'hexapod_bringup': ('bringup', 'teleop_keyboard', 'run_sim', 'run_stairs', 'record'),
}
PAIRS = [(pkg, exe) for pkg, exes in DOCUMENTED.items() for exe in exes]
WORKSPACE = REPO_ROOT


def _executable(package: str, name: str) -> pathlib.Path:
    return pathlib.Path(get_package_prefix(package)) / 'lib' / package / name


def test_every_package_is_in_the_ament_index() -> None:
    indexed = get_packages_with_prefixes()
    for package in list(DOCUMENTED) + ['hexapod_description']:
        assert package in indexed, f'{package} is not in the ament index (AMENT_PREFIX_PATH)'
        prefix = pathlib.Path(indexed[package]).resolve()
        assert prefix.is_relative_to(WORKSPACE / 'install'), (
            f'{package} resolves to {prefix}, not to this workspace\'s colcon install')


@pytest.mark.parametrize(('package', 'name'), PAIRS, ids=[f'{p}/{e}' for p, e in PAIRS])
def test_executable_resolves_and_starts(package: str, name: str) -> None:
    path = _executable(package, name)
    assert path.is_file(), f'ros2 run {package} {name}: {path} does not exist'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    result = subprocess.run([str(path), '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, (
        f'{package} {name} --help exited {result.returncode}:\n{result.stdout}{result.stderr}')
    assert 'usage' in (result.stdout + result.stderr).lower(), (
        f'{package} {name} --help printed no usage:\n{result.stdout}{result.stderr}')


@pytest.mark.parametrize('package', list(DOCUMENTED))
def test_no_undocumented_executables(package: str) -> None:
    lib = pathlib.Path(get_package_prefix(package)) / 'lib' / package
    installed = {p.name for p in lib.iterdir() if p.is_file()}
    assert installed == set(DOCUMENTED[package]), (
        f'{package}: installed {sorted(installed)}, documented {sorted(DOCUMENTED[package])}')


#: The nodes a graph runs (started with no arguments they come up: sim, installed policy),
#: with a shared library that only their node module's imports load.
GRAPH_NODES = [('hexapod_sim_bridge', 'sim_bridge', 'mujoco'),
               ('hexapod_policy', 'policy_node', 'onnxruntime'),
               ('hexapod_rtmg', 'rtmg_node', '_rclpy_pybind11')]


def _mapped(pid: int, library: str) -> bool:
    try:
        return library in pathlib.Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return False


@pytest.mark.parametrize(('package', 'name', 'library'), GRAPH_NODES)
@pytest.mark.parametrize('when', ['importing', 'running'])
def test_a_stop_during_start_up_is_a_clean_exit(package: str, name: str, library: str,
                                                when: str) -> None:
    """bringup stops a graph with SIGINT, maybe while a node still imports MuJoCo or
    onnxruntime (seconds on a loaded machine): that node must tear down and exit 0, not
    die of the signal (-2: Python re-raises an uncaught KeyboardInterrupt as SIGINT).

    The guarantee starts at the entry point (``ros_spin.deferred_main``): before it the
    interpreter and the console-script wrapper run, which no code of ours can cover. So the
    signal goes out once the node module's imports have begun (its library is mapped),
    or 3 s later."""
    proc = subprocess.Popen([str(_executable(package, name))], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        while not _mapped(proc.pid, library) and proc.poll() is None:
            assert time.monotonic() < deadline, f'{name} never loaded {library}'
            time.sleep(0.005)
        if when == 'running':
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                pass
        assert proc.poll() is None, f'{name} exited by itself: {proc.stderr.read()[-2000:]}'
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, f'{name} exit {proc.returncode}: {err[-2000:]}'
    assert 'Traceback' not in err, err[-2000:]
