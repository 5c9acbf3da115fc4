"""``ros2 run hexapod_bringup teleop_keyboard``: drive the robot from a terminal.

Keeps the key layout of the standard teleop_twist_keyboard (not on our registries) and
publishes geometry_msgs/Twist on ``cmd_vel`` at ``repeat_rate`` Hz, so the 0.5 s stale
command timeout of the controllers only fires when the teleop itself is gone. On quit
(Ctrl-C in the terminal, SIGINT or SIGTERM) it publishes one zero command and waits, up to
``stop_ack_timeout``, until every subscriber has acknowledged it: exiting right after the
publish can lose the stop in the DDS writer's queue.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import termios
import threading
import time
import tty

import rclpy
from geometry_msgs.msg import Twist
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hexapod_bringup.teleop_keys import HELP, TeleopState

USAGE = f"""usage: teleop_keyboard [--ros-args -p speed:=0.1 -p turn:=0.3 ...]

{HELP}
Parameters: speed, turn (initial m/s, rad/s), max_speed, max_turn, repeat_rate (Hz),
key_timeout (s without a key before stopping; 0 = never), stop_ack_timeout (s to wait on
quit for the zero command's acknowledgement).
"""


class TeleopKeyboard(Node):
    """Publishes the command chosen on the keyboard at a fixed rate."""

    def __init__(self) -> None:
        super().__init__('teleop_keyboard')

        def param(name: str, default: float, text: str) -> float:
            value = self.declare_parameter(
                name, default, ParameterDescriptor(description=text)).value
            if not value >= 0.0:
                raise ValueError(f'parameter {name} must be >= 0, got {value}')
            return float(value)

        speed = param('speed', 0.1, 'initial linear speed (m/s)')
        turn = param('turn', 0.3, 'initial yaw rate (rad/s)')
        self.state = TeleopState(speed=speed, turn=turn,
                                 max_speed=param('max_speed', 0.2, 'linear speed clamp (m/s)'),
                                 max_turn=param('max_turn', 0.5, 'yaw rate clamp (rad/s)'))
        rate = param('repeat_rate', 10.0, 'publication rate of the current command (Hz)')
        self.key_timeout = param('key_timeout', 0.0, 'stop after this long without a key (s)')
        self.stop_ack_timeout = param('stop_ack_timeout', 2.0,
                                      'on quit, wait this long for the zero command to be '
                                      'acknowledged by every subscriber (s)')
        if rate <= 0.0:
            raise ValueError('parameter repeat_rate must be > 0')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Twist, 'cmd_vel', qos)
        self._lock = threading.Lock()
        self._last_key = time.monotonic()
        self.create_timer(1.0 / rate, self._publish)

    def on_key(self, key: str) -> None:
        """Apply a key from the reader thread."""
        with self._lock:
            self._last_key = time.monotonic()
            if self.state.press(key):
                self.get_logger().info(f'currently: speed {self.state.speed:.3f} m/s, '
                                       f'turn {self.state.turn:.3f} rad/s')

    def halt(self) -> bool:
        """Publish a zero command once (on quit), so the robot does not walk on.

        Returns whether every matched subscriber acknowledged it within
        ``stop_ack_timeout`` (reliable QoS keeps it queued until then).
        """
        with self._lock:
            self.state.stop()
        self._publish()
        acked = self.pub.wait_for_all_acked(Duration(seconds=self.stop_ack_timeout))
        if not acked:
            self.get_logger().warning(
                f'the zero command was not acknowledged within {self.stop_ack_timeout:.1f} s')
        return acked

    def _publish(self) -> None:
        with self._lock:
            if self.key_timeout > 0.0 and time.monotonic() - self._last_key > self.key_timeout:
                self.state.stop()
            vx, vy, wz = self.state.command()
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        self.pub.publish(msg)


def _read_keys(node: TeleopKeyboard, stop: threading.Event) -> None:
    """Read single keys from stdin (raw mode when it is a terminal) until Ctrl-C or EOF."""
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd) if os.isatty(fd) else None
    try:
        if old is not None:
            tty.setraw(fd)
        while not stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.1)
            if not ready:
                continue
            data = os.read(fd, 1)
            if not data or data == b'\x03':  # EOF or Ctrl-C
                break
            node.on_key(data.decode('latin-1'))
    finally:
        if old is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
        stop.set()


def main(args: list[str] | None = None) -> int:
    argv = sys.argv[1:] if args is None else args
    if '-h' in argv or '--help' in argv:
        print(USAGE)
        return 0
    # Our own signal handling: rclpy's would shut the context down before the parting stop.
    rclpy.init(args=args, signal_handler_options=rclpy.SignalHandlerOptions.NO)
    node = None
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        node = TeleopKeyboard()
        print(HELP, flush=True)
        reader = threading.Thread(target=_read_keys, args=(node, stop), daemon=True)
        reader.start()
        while rclpy.ok() and not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.1)
        node.halt()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        stop.set()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
