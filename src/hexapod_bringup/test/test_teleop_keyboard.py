"""teleop_keyboard on a pseudo-terminal: keys in, Twist on cmd_vel out, zero on quit."""

import contextlib
import os
import pathlib
import pty
import signal
import subprocess
import time
from collections.abc import Callable, Iterator

import pytest
import rclpy
from ament_index_python.packages import get_package_prefix
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy

Command = tuple[float, float, float]


@contextlib.contextmanager
def teleop() -> Iterator[tuple[subprocess.Popen, int, list[Command], Callable[..., bool]]]:
    """The teleop on a pty, a probe listening to ``cmd_vel``, and a bounded spin helper."""
    exe = pathlib.Path(get_package_prefix('hexapod_bringup')) / 'lib' / 'hexapod_bringup' / \
        'teleop_keyboard'
    master, slave = pty.openpty()
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'speed:=0.12', '-p', 'turn:=0.4'],
                            stdin=slave, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(slave)
    rclpy.init()
    node = rclpy.create_node('teleop_probe')
    got: list[Command] = []
    node.create_subscription(Twist, 'cmd_vel', lambda m: got.append(
        (m.linear.x, m.linear.y, m.angular.z)),
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))

    def spin_until(pred: Callable[[], bool], limit: float = 15.0) -> bool:
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline and not pred():
            rclpy.spin_once(node, timeout_sec=0.05)
        return pred()

    try:
        assert spin_until(lambda: len(got) > 0), 'teleop never published'
        yield proc, master, got, spin_until
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
        node.destroy_node()
        rclpy.try_shutdown()


def test_keys_become_twists_and_ctrl_c_publishes_a_stop() -> None:
    with teleop() as (proc, master, got, spin_until):
        os.write(master, b'i')
        assert spin_until(lambda: got[-1] == (0.12, 0.0, 0.0)), got[-5:]
        os.write(master, b'J')
        assert spin_until(lambda: got[-1] == (0.0, 0.12, 0.0)), got[-5:]
        os.write(master, b'l')
        assert spin_until(lambda: abs(got[-1][2] + 0.4) < 1e-9), got[-5:]
        os.write(master, b'\x03')  # Ctrl-C in raw mode
        assert proc.wait(timeout=15) == 0
        # The teleop waited for our acknowledgement before exiting: the stop is here.
        assert spin_until(lambda: got[-1] == (0.0, 0.0, 0.0), 1.0), got[-5:]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_walking_publishes_a_stop_before_exiting(sig: signal.Signals) -> None:
    with teleop() as (proc, master, got, spin_until):
        os.write(master, b'i')
        assert spin_until(lambda: got[-1] == (0.12, 0.0, 0.0)), got[-5:]
        proc.send_signal(sig)
        assert proc.wait(timeout=15) == 0
        assert spin_until(lambda: got[-1] == (0.0, 0.0, 0.0), 1.0), got[-5:]
