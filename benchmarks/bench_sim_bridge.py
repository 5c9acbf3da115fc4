"""Sim bridge speed: real-time factor of SimCore alone and of the node in lockstep over DDS.

* ``core``: SimCore stepping control periods in a loop (effort and position commands, one
  command per period as a controller would send), no ROS.
* ``lockstep``: the installed ``sim_bridge`` executable in its own process, in lockstep
  mode, and a client node here that answers every ``joint_states`` with a
  ``joint_effort_cmd`` as fast as the bridge publishes; the figure is sim time advanced
  per wall second, plus the command -> next ``joint_states`` round trip.

Run: ``python benchmarks/run_all.py sim_bridge`` inside the activated env. Figures go to
``out/bench/sim_bridge.json``. Nothing here is asserted.
"""

from __future__ import annotations

import logging
import os
import pathlib
import subprocess
import time

import numpy as np

from benchmarks import processes

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '14')

LOG = logging.getLogger('bench.sim_bridge')
CORE_PERIODS = 2000
LOCKSTEP_WALL_S = 10.0


def _bench_core() -> dict:
    from hexapod_description.constants import DEFAULT_JOINT_POS, NUM_JOINTS
    from hexapod_sim_bridge.sim_core import SimConfig, SimCore

    core = SimCore(SimConfig())
    figures = {}
    rng = np.random.default_rng(0)
    for kind in ('effort', 'position'):
        core.reset()
        start = time.perf_counter()
        for _ in range(CORE_PERIODS):
            if kind == 'effort':
                core.apply_effort(0.2 * rng.standard_normal(NUM_JOINTS))
            else:
                core.apply_position(DEFAULT_JOINT_POS + 0.05 * rng.standard_normal(NUM_JOINTS))
            core.step_control_period()
            core.joint_reading()
            core.imu_reading()
            core.ground_truth()
        wall = time.perf_counter() - start
        figures[f'core_{kind}_period_us'] = round(wall / CORE_PERIODS * 1e6, 1)
        figures[f'core_{kind}_rtf'] = round(CORE_PERIODS * core.config.control_period / wall, 2)
    return figures


def _bench_lockstep() -> dict:
    import rclpy
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from hexapod_description.constants import JOINT_NAMES, NUM_JOINTS

    pkg = 'hexapod_sim_bridge'
    exe = pathlib.Path(get_package_prefix(pkg)) / 'lib' / pkg / 'sim_bridge'
    config = pathlib.Path(get_package_share_directory(pkg)) / 'config' / 'sim_bridge.yaml'
    proc = subprocess.Popen([str(exe), '--ros-args', '--params-file', str(config),
                             '-p', 'mode:=lockstep', '-p', 'lockstep_timeout:=0.1'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_sim_bridge_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    pub = node.create_publisher(JointState, 'joint_effort_cmd',
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    command = JointState(name=list(JOINT_NAMES), effort=[0.0] * NUM_JOINTS)
    state = {'stamps': [], 'sent_at': None, 'rtt': [], 'diag': None}

    def on_joint_states(msg: JointState) -> None:
        now = time.perf_counter()
        state['stamps'].append((now, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9))
        if state['sent_at'] is not None:
            state['rtt'].append(now - state['sent_at'])
        state['sent_at'] = time.perf_counter()
        pub.publish(command)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('sim_bridge'):
                state['diag'] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(JointState, 'joint_states', on_joint_states,
                             qos_profile_sensor_data)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    try:
        deadline = time.perf_counter() + 60.0  # start-up and discovery
        while ((len(state['stamps']) < 50 or state['diag'] is None)
               and time.perf_counter() < deadline):
            executor.spin_once(timeout_sec=0.05)
        if len(state['stamps']) < 50 or state['diag'] is None:
            raise RuntimeError('sim_bridge did not answer in lockstep within 60 s')
        first = len(state['stamps'])
        rtt_first = len(state['rtt'])
        timeouts0 = int(state['diag']['lockstep_timeouts'])
        end = time.perf_counter() + LOCKSTEP_WALL_S
        while time.perf_counter() < end:
            executor.spin_once(timeout_sec=0.05)
        (w0, s0), (w1, s1) = state['stamps'][first - 1], state['stamps'][-1]
        rtt = np.array(state['rtt'][rtt_first:]) * 1e3
        state['diag'] = None
        while state['diag'] is None and time.perf_counter() < end + 5.0:
            executor.spin_once(timeout_sec=0.05)
        timeouts = int((state['diag'] or {}).get('lockstep_timeouts', -1))
        return {
            'lockstep_rtf': round((s1 - s0) / (w1 - w0), 2),
            'lockstep_steps_per_s': round((len(state['stamps']) - first) / (w1 - w0), 1),
            'lockstep_rtt_ms_p50': round(float(np.percentile(rtt, 50)), 3),
            'lockstep_rtt_ms_p99': round(float(np.percentile(rtt, 99)), 3),
            # timeouts during the window (diagnostics are 1 Hz, so +- one second's worth)
            'lockstep_timeouts': timeouts - timeouts0 if timeouts >= 0 else -1,
        }
    finally:
        processes.stop(proc, timeout_s=20.0)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(out_dir: pathlib.Path) -> dict:
    """Measure, log a short table, return the figures."""
    figures = {'control_period_s': 0.02, 'cpu_count': os.cpu_count()}
    figures.update(_bench_core())
    figures.update(_bench_lockstep())
    LOG.info('%-28s %12s', 'figure', 'value')
    for key, value in figures.items():
        LOG.info('%-28s %12s', key, value)
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    main(pathlib.Path('out/bench'))
