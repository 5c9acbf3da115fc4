"""Helpers of the hexapod_imu tests: the installed node as a process, a ROS listener, waits.

The node under test is the installed executable (``lib/hexapod_imu/imu_node``), started as
its own process exactly as ``ros2 run`` would; the test process listens over DDS. Every
wait has a limit so a broken build fails instead of hanging, and no test asserts a time.
"""

from __future__ import annotations

import itertools
import math
import os
import pathlib
import subprocess
import threading
import time
from typing import Callable

import numpy as np
import pytest

from hexapod_description.diagnostics import values_of
from hexapod_imu.parser import AxisRemap, RemapError

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def wait_for(predicate: Callable[[], bool], timeout: float, what: str,
             period: float = 0.02) -> None:
    """Poll ``predicate`` until true; fail the test naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(period)
    pytest.fail(f'timed out after {timeout} s waiting for {what}')


def installed(executable: str) -> pathlib.Path:
    """Path of an installed executable of this package (what ``ros2 run`` starts)."""
    from ament_index_python.packages import get_package_prefix
    path = pathlib.Path(get_package_prefix('hexapod_imu')) / 'lib' / 'hexapod_imu' / executable
    assert path.is_file(), f'{path} missing: run make build'
    return path


def installed_config() -> pathlib.Path:
    from ament_index_python.packages import get_package_share_directory
    return pathlib.Path(get_package_share_directory('hexapod_imu')) / 'config' / 'imu.yaml'


def quat_angle(a, b) -> float:
    """Angle (rad) of the rotation between unit quaternions ``a`` and ``b`` (x, y, z, w)."""
    dot = abs(sum(x * y for x, y in zip(a, b)))
    return 2.0 * math.acos(min(1.0, dot))


def best_match(history, orientation):
    """The (t, state) in ``history`` whose orientation is closest to ``orientation``."""
    return min(history, key=lambda item: quat_angle(item[1].orientation, orientation))


class NodeProcess:
    """The installed imu_node in a process of its own, with its output kept in a file."""

    def __init__(self, tmp_path: pathlib.Path, params: dict[str, str],
                 params_file: pathlib.Path | None = None) -> None:
        cmd = [str(installed('imu_node')), '--ros-args']
        if params_file is not None:
            cmd += ['--params-file', str(params_file)]
        for key, value in params.items():
            cmd += ['-p', f'{key}:={value}']
        self.log_path = tmp_path / 'imu_node.log'
        self._log = self.log_path.open('wb')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def stop(self) -> int:
        if self.alive():
            self.proc.send_signal(2)  # SIGINT, as Ctrl-C in ros2 run
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class Listener:
    """Subscriptions to imu/data and /diagnostics, spun on a thread of the test process.

    /diagnostics is shared by every node on the domain: only statuses named
    ``<prefix>: ...`` (the node under test, in the root namespace) are kept.
    """

    def __init__(self, prefix: str = 'imu_node') -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('imu_test_listener', context=self.context)
        self.lock = threading.Lock()
        self.imu: list = []
        self.diagnostics: list = []
        self._status_start = f'{prefix}: '
        self.node.create_subscription(Imu, 'imu/data', self._on_imu, qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def _on_imu(self, msg) -> None:
        with self.lock:
            self.imu.append((time.monotonic(), msg))

    def _on_diag(self, msg) -> None:
        with self.lock:
            self.diagnostics.extend((time.monotonic(), s) for s in msg.status
                                    if s.name.startswith(self._status_start))

    def imu_since(self, t: float) -> list:
        with self.lock:
            return [m for (at, m) in self.imu if at >= t]

    def diag_since(self, t: float) -> list:
        with self.lock:
            return [s for (at, s) in self.diagnostics if at >= t]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=5)


def diag_values(status) -> dict[str, str]:
    return values_of(status)


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def all_rotation_remaps() -> list[tuple[str, str, str]]:
    remaps = []
    for perm in itertools.permutations('xyz'):
        for signs in itertools.product('+-', repeat=3):
            spec = tuple(('-' if s == '-' else '') + a for s, a in zip(signs, perm))
            try:
                AxisRemap(spec)
            except RemapError:
                continue
            remaps.append(spec)
    return remaps
