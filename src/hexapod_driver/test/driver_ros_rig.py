"""Test rig: the installed ``driver_node`` as a process, a probe node, the emulator.

The driver runs exactly as ``ros2 run hexapod_driver driver_node`` would (the console
script from the colcon install, with the installed ``driver.yaml``), talking through a
pty to a :class:`~hexapod_driver.emulator.DxlEmulator` in this process; the probe node
reaches it over real DDS. Each rig runs in a namespace of its own (the driver's names
are relative, so a namespace moves all of them): two test sessions that share a ROS
domain, e.g. because both exported the same ``ROS_DOMAIN_ID``, cannot talk to each
other's driver. Diagnostics are the exception: every node publishes on the absolute
``/diagnostics``, so the probe keeps only the statuses named ``<namespace>/driver_node: ``.
"""

from __future__ import annotations

import itertools
import os
import pathlib
import signal
import subprocess
import threading
import time
from typing import Any, Callable

import rclpy
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hexapod_description import diagnostics
from hexapod_description.constants import JOINT_NAMES
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

NODE = 'driver_node'
_RIGS = itertools.count()


def unique_namespace() -> str:
    """A namespace no other rig of any session on this machine uses."""
    return f'/hexapod_driver_test_{os.getpid()}_{next(_RIGS)}'


def write_joint_map(path: pathlib.Path, direction, offset) -> pathlib.Path:
    joints = {name: {'id': k + 1, 'direction': int(direction[k]),
                     'zero_offset': float(offset[k])} for k, name in enumerate(JOINT_NAMES)}
    path.write_text(yaml.safe_dump({'joints': joints}))
    return path


class DriverProcess:
    """``driver_node`` started from the colcon install with parameter overrides."""

    def __init__(self, log_path: pathlib.Path, namespace: str, **params: Any) -> None:
        exe = pathlib.Path(get_package_prefix('hexapod_driver')) / 'lib' / 'hexapod_driver' / NODE
        shipped = pathlib.Path(get_package_share_directory('hexapod_driver')) / 'config'
        argv = [str(exe), '--ros-args', '-r', f'__node:={NODE}', '-r', f'__ns:={namespace}',
                '--params-file', str(shipped / 'driver.yaml')]
        for key, value in params.items():
            argv += ['-p', f'{key}:={value}']
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=dict(os.environ, PYTHONUNBUFFERED='1'))

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait_exit(self, timeout: float = 60.0) -> int:
        """The exit status of a driver that stops by itself (a refused start)."""
        return self.proc.wait(timeout=timeout)

    def log_tail(self, lines: int = 30) -> str:
        self._log.flush()
        return '\n'.join(self.log_path.read_text().splitlines()[-lines:])

    def stop(self) -> int:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class Probe:
    """A node of the test: subscribes, publishes commands at 50 Hz, calls services."""

    def __init__(self, namespace: str, command_topic: str = 'joint_effort_cmd') -> None:
        #: names of this rig's driver statuses start with this: '<ns>/driver_node: '
        self.status_prefix = diagnostics.status_prefix(namespace, NODE) + ': '
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('driver_probe', namespace=namespace,
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.joint_states: list[JointState] = []
        self.received = 0
        self.diagnostics: list[DiagnosticArray] = []
        self.command: tuple[list[str], list[float], list[float]] | None = None
        self.command_field = 'effort' if command_topic == 'joint_effort_cmd' else 'position'
        node = self.node
        node.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, diagnostics.DIAGNOSTICS_TOPIC,
                                 self._on_diag, 10)
        self.publisher = node.create_publisher(
            JointState, command_topic, QoSProfile(depth=1,
                                                  reliability=ReliabilityPolicy.RELIABLE))
        node.create_timer(0.02, self._publish_command)
        self.torque = node.create_client(SetBool, f'{NODE}/torque')
        self.reboot = node.create_client(Trigger, f'{NODE}/reboot')
        self.get_state = node.create_client(GetState, f'{NODE}/get_state')
        self.change_state = node.create_client(ChangeState, f'{NODE}/change_state')
        self.parameters = node.create_client(SetParameters, f'{NODE}/set_parameters')
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    # --- topics -------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        with self.lock:
            self.received += 1
            self.joint_states.append(msg)
            del self.joint_states[:-200]

    def _on_diag(self, msg: DiagnosticArray) -> None:
        ours = [s for s in msg.status if s.name.startswith(self.status_prefix)]
        if not ours:  # another node's array on the shared /diagnostics
            return
        with self.lock:
            self.diagnostics.append(DiagnosticArray(header=msg.header, status=ours))
            del self.diagnostics[:-50]

    def joint_state_count(self) -> int:
        """joint_states messages received so far."""
        with self.lock:
            return self.received

    def last_joint_state(self) -> JointState | None:
        with self.lock:
            return self.joint_states[-1] if self.joint_states else None

    def bus_status(self) -> DiagnosticStatus | None:
        with self.lock:
            if not self.diagnostics:
                return None
            return next(s for s in self.diagnostics[-1].status
                        if s.name == self.status_prefix + 'bus')

    def servo_status(self, joint: str) -> DiagnosticStatus | None:
        with self.lock:
            if not self.diagnostics:
                return None
            return next((s for s in self.diagnostics[-1].status
                         if s.name == self.status_prefix + joint), None)

    def publish(self, names, values, velocities=()) -> None:
        msg = JointState(name=list(names))
        setattr(msg, self.command_field, [float(v) for v in values])
        msg.velocity = [float(v) for v in velocities]
        self.publisher.publish(msg)

    def stream(self, values: list[float] | None, velocities=()) -> None:
        """Publish ``values`` for all joints at 50 Hz (None stops)."""
        with self.lock:
            self.command = None if values is None else (
                list(JOINT_NAMES), list(values), list(velocities))

    def _publish_command(self) -> None:
        with self.lock:
            command = self.command
        if command is not None:
            self.publish(*command)

    # --- services -----------------------------------------------------------------------
    def call(self, client, request, timeout: float = 10.0):
        assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not offered'
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), f'{client.srv_name} did not answer in {timeout} s'
        return future.result()

    def set_torque(self, on: bool) -> SetBool.Response:
        return self.call(self.torque, SetBool.Request(data=on))

    def lifecycle_state(self) -> str:
        return self.call(self.get_state, GetState.Request()).current_state.label

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self.call(self.change_state, request).success

    def set_parameter(self, name: str, value: Any) -> SetParametersResult:
        """``ros2 param set`` on the driver: the result says whether and why not."""
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(self.parameters, request).results[0]


def wait_for(predicate: Callable[[], Any], timeout: float, what: str,
             detail: Callable[[], str] = lambda: '') -> Any:
    """Poll ``predicate`` until it returns a true value; fail with ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{detail()}')
        time.sleep(0.01)


def values_of(status: DiagnosticStatus | None) -> dict[str, str]:
    return {} if status is None else diagnostics.values_of(status)
