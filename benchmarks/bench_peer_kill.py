"""How long a SIGKILLed peer can freeze ``policy_node`` (issue 12: no frozen publisher).

Fast DDS delivers to a process on the same host through its shared-memory port; a peer
killed while it holds that port's mutex has left ``policy_node``'s ``publish`` waiting on
it for 1-3.6 s (seen in 7 % of kills), with the last torque command held meanwhile. This
benchmark runs the real-time ``sim_policy`` graph and kills a subscriber of the policy's
topics ``HEXAPOD_BENCH_KILLS`` (default 50) times, each at a random moment of its
receiving; a probe records the arrival of every ``joint_effort_cmd`` and reports the
longest gap around each kill (the policy's stall, or this probe's own scheduling: an upper
bound). Once with Fast DDS's default synchronous publication, once with
``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS`` (what ``ros_spin`` sets for every node: the
delivery moves to Fast DDS's own thread and the node's loop never waits on a peer's port).

Nothing is asserted; figures go to out/bench/peer_kill.json.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import pathlib
import random
import signal
import subprocess
import sys
import time

import numpy as np

from benchmarks.processes import cpu_times, steal_share

LOG = logging.getLogger('bench_peer_kill')
#: A stall longer than this (s) in the 50 Hz command stream is counted.
STALL_S = 0.1
#: The peer: subscribes to what the policy publishes, says when it has received some.
PEER = '''
import sys, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('doomed_peer')
count = [0]
def got(_m):
    count[0] += 1
    if count[0] == 10:
        print('ready', flush=True)
node.create_subscription(JointState, 'joint_effort_cmd', got,
                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
node.create_subscription(DiagnosticArray, '/diagnostics', lambda _m: None, 10)
rclpy.spin(node)
'''


def run_condition(kills: int, publication_mode: str | None, seed: int) -> dict:
    """The sim graph, one peer killed ``kills`` times; the command stream's longest gaps."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from hexapod_bringup.graph import GraphRunner, load_graph

    base = load_graph('sim_policy')
    env = {k: v for k, v in base.env.items() if k != 'RMW_FASTRTPS_PUBLICATION_MODE'}
    # The nodes' own default (ros_spin) yields to the environment: 'SYNCHRONOUS' is
    # Fast DDS's default, set explicitly for the before figure.
    env['RMW_FASTRTPS_PUBLICATION_MODE'] = publication_mode or 'SYNCHRONOUS'
    log_dir = pathlib.Path('out/bench/peer_kill_logs') / (publication_mode or 'synchronous')
    runner = GraphRunner(dataclasses.replace(base, env=env), log_dir=log_dir)
    rclpy.init()
    probe = rclpy.create_node('bench_peer_kill_probe')
    arrivals: list[float] = []
    probe.create_subscription(JointState, 'joint_effort_cmd',
                              lambda _m: arrivals.append(time.monotonic()),
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    rng = random.Random(seed)
    peer_env = {**os.environ, **env}
    windows: list[tuple[float, float]] = []

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    cpu0 = cpu_times()
    failure = None
    try:
        runner.start()
        deadline = time.monotonic() + 120.0
        while len(arrivals) < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(kills):
            peer = subprocess.Popen([sys.executable, '-c', PEER], env=peer_env,
                                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                    text=True)
            os.set_blocking(peer.stdout.fileno(), False)
            ready_by = time.monotonic() + 60.0
            while 'ready' not in (peer.stdout.readline() or '') and time.monotonic() < ready_by:
                spin_for(0.02)
            spin_for(rng.uniform(0.0, 0.3))
            killed_at = time.monotonic()
            peer.send_signal(signal.SIGKILL)
            peer.wait()
            spin_for(1.5)
            windows.append((killed_at - 0.1, killed_at + 1.5))
            failure = runner.poll()
            if failure is not None:
                break
    finally:
        runner.stop()
        probe.destroy_node()
        rclpy.try_shutdown()
    stamps = np.array(arrivals)
    longest = []
    for start, end in windows:
        inside = stamps[(stamps >= start) & (stamps <= end)]
        edges = np.concatenate(([start], inside, [end]))
        longest.append(float(np.diff(edges).max()))
    longest_ms = np.array(longest) * 1e3
    return {
        'publication_mode': env['RMW_FASTRTPS_PUBLICATION_MODE'],
        'kills': len(windows), 'graph_failure': failure,
        'longest_gap_ms_max': round(float(longest_ms.max()), 1) if longest else None,
        'longest_gap_ms_p50': round(float(np.median(longest_ms)), 1) if longest else None,
        f'kills_with_a_gap_over_{int(STALL_S * 1e3)}ms':
            int((longest_ms > STALL_S * 1e3).sum()),
        'longest_gaps_ms_sorted': [round(v, 1) for v in sorted(longest_ms, reverse=True)[:10]],
        'steal_share': steal_share(cpu0),
    }


def main(out_dir: pathlib.Path) -> dict:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    kills = int(os.environ.get('HEXAPOD_BENCH_KILLS', '50'))
    figures = {'synchronous': run_condition(kills, None, seed=1),
               'asynchronous': run_condition(kills, 'ASYNCHRONOUS', seed=1),
               'config': {'stall_s': STALL_S, 'cpus': os.cpu_count(),
                          'load_average_at_start': os.getloadavg()}}
    for name in ('synchronous', 'asynchronous'):
        f = figures[name]
        LOG.info('%-12s %d kills: longest command gap %s ms (median %s), %d over %d ms',
                 name, f['kills'], f['longest_gap_ms_max'], f['longest_gap_ms_p50'],
                 f[f'kills_with_a_gap_over_{int(STALL_S * 1e3)}ms'], int(STALL_S * 1e3))
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    result = main(pathlib.Path('out/bench'))
    pathlib.Path('out/bench').mkdir(parents=True, exist_ok=True)
    pathlib.Path('out/bench/peer_kill.json').write_text(json.dumps(result, indent=2))
