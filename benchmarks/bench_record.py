"""What recording costs: the ``record`` node's CPU share and bag size at the graph's rates.

The installed ``record`` executable records its default topics while this process
publishes what the robot graph does at 50 Hz (``joint_states``, ``imu/data``,
``joint_effort_cmd``, ``cmd_vel``, ``sim/odom``; ``/diagnostics`` at 1 Hz) for
HEXAPOD_BENCH_RECORD_S seconds (default 60). Reported: the recorder's CPU time as a share
of one core (from ``/proc/<pid>/stat``), the bag's bytes per minute, and what the
recorder says it wrote and dropped (its last ``/diagnostics`` status) against what was
published. Nothing is asserted; figures go to out/bench/record.json.
"""

from __future__ import annotations

import logging
import os
import pathlib
import subprocess
import tempfile
import time

from benchmarks.processes import cpu_times, steal_share, stop

LOG = logging.getLogger('bench_record')
RATE_HZ = 50.0


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rpartition(')')[2].split()
    return (float(fields[11]) + float(fields[12])) / os.sysconf('SC_CLK_TCK')


def main(out_dir: pathlib.Path) -> dict:
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState

    from hexapod_description.constants import JOINT_NAMES
    from hexapod_description.diagnostics import DIAGNOSTICS_TOPIC, values_of

    duration = float(os.environ.get('HEXAPOD_BENCH_RECORD_S', '60'))
    exe = pathlib.Path(get_package_prefix('hexapod_bringup')) / 'lib' / 'hexapod_bringup' / \
        'record'
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    with tempfile.TemporaryDirectory() as tmp:
        bag = pathlib.Path(tmp) / 'bag'
        proc = subprocess.Popen([str(exe), '--ros-args', '-p', f'output:={bag}'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        rclpy.init()
        node = rclpy.create_node('bench_record_publisher')
        pubs = {
            'joint_states': node.create_publisher(JointState, 'joint_states',
                                                  qos_profile_sensor_data),
            'imu/data': node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data),
            'joint_effort_cmd': node.create_publisher(JointState, 'joint_effort_cmd',
                                                      QoSProfile(depth=1, reliability=(
                                                          ReliabilityPolicy.RELIABLE))),
            'cmd_vel': node.create_publisher(Twist, 'cmd_vel', reliable),
            'sim/odom': node.create_publisher(Odometry, 'sim/odom', reliable),
        }
        diag_pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        status: dict[str, str] = {}

        def on_diag(msg: DiagnosticArray) -> None:
            for s in msg.status:
                if s.name.endswith(': recording'):
                    status.update(values_of(s))

        node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diag, 10)
        joints = JointState(name=list(JOINT_NAMES), position=[0.1] * 18, velocity=[0.0] * 18,
                            effort=[0.2] * 18)
        messages = {'joint_states': joints, 'imu/data': Imu(), 'joint_effort_cmd': JointState(
            name=list(JOINT_NAMES), effort=[0.3] * 18), 'cmd_vel': Twist(),
            'sim/odom': Odometry()}
        try:
            deadline = time.monotonic() + 30.0  # the recorder subscribes (discovery)
            while time.monotonic() < deadline and any(
                    p.get_subscription_count() == 0 for p in pubs.values()):
                rclpy.spin_once(node, timeout_sec=0.05)
            cpu0, steal0, start = _cpu_seconds(proc.pid), cpu_times(), time.monotonic()
            published, tick = 0, time.monotonic()
            while time.monotonic() - start < duration:
                stamp = node.get_clock().now().to_msg()
                for topic, pub in pubs.items():
                    msg = messages[topic]
                    if hasattr(msg, 'header'):
                        msg.header.stamp = stamp
                    pub.publish(msg)
                published += len(pubs)
                if published % int(RATE_HZ * len(pubs)) == 0:
                    diag_pub.publish(DiagnosticArray(status=[DiagnosticStatus(
                        name='bench: load', hardware_id='hexapod:bench',
                        values=[KeyValue(key='n', value=str(published))])]))
                tick += 1.0 / RATE_HZ
                while (wait := tick - time.monotonic()) > 0:
                    rclpy.spin_once(node, timeout_sec=wait)
            elapsed = time.monotonic() - start
            cpu = _cpu_seconds(proc.pid) - cpu0
            steal = steal_share(steal0)
            end = time.monotonic() + 3.0  # the recorder's last 1 Hz status
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.1)
        finally:
            stop(proc)
            node.destroy_node()
            rclpy.try_shutdown()
        size = sum(p.stat().st_size for p in bag.glob('*.mcap'))
    figures = {
        'duration_s': round(elapsed, 1), 'rate_hz': RATE_HZ, 'topics_at_rate': len(pubs),
        'recorder_cpu_share_of_one_core': round(cpu / elapsed, 4),
        'bag_bytes_per_minute': int(size / elapsed * 60.0),
        'published_messages': published,
        'recorder_messages_written': status.get('messages_written'),
        'recorder_messages_dropped': status.get('messages_dropped'),
        'steal_share': round(steal, 4), 'load_average': os.getloadavg()[0],
    }
    LOG.info('recorder: %.1f %% of a core, %.2f MB/min, %s written, %s dropped of %d '
             'published (load %.1f)', 100 * figures['recorder_cpu_share_of_one_core'],
             figures['bag_bytes_per_minute'] / 1e6, figures['recorder_messages_written'],
             figures['recorder_messages_dropped'], published, figures['load_average'])
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    main(pathlib.Path('out/bench'))
