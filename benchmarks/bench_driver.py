"""Driver software time per cycle against the emulator, and the loop rate it reaches.

The emulator runs as its own process (``dxl_emulator``), so the figures are those of
the driver's process alone: one cycle is a Fast Sync Read of 18 servos (SDK packet
build, pty round trip, parse, unit conversion, safety checks) and a Sync Write of Goal
Current, then a ``joint_states`` message built and published with rclpy.

* ``cycle_cpu_ms``: CPU time of the driver thread per cycle (what the Jetson's core
  spends; excludes waiting for the reply), p50/p99.
* ``cycle_wall_ms``: wall time per cycle on the pty (software + emulator turnaround; no
  wire time, a pty has none), p50/p99.
* ``publish_ms``: building and publishing the JointState, p50/p99.
* ``max_rate_hz``: cycles per second with no sleep; ``rate_at_50hz``: the rate and
  overruns of the node's absolute-schedule loop at 50 Hz.
* ``node_process``: the installed ``driver_node`` as a process (as ``ros2 run`` starts it)
  with a 50 Hz command stream: its CPU use (share of one core) and the ``joint_states``
  rate a listener gets. A busy executor thread starves the I/O thread of the GIL, so
  this is the figure to watch when the node's executor or threads change.
* ``soak``: ``node_process`` for ``HEXAPOD_BENCH_DRIVER_SOAK_S`` seconds (default 60; 0
  skips it; the deadline target is 600) with a busy-loop process at nice 0 beside it and
  the robot's real-time settings (robot.yaml's driver entry, on this machine's last CPU;
  the emulator, standing in for the servos, at SCHED_FIFO 90 as in hil.yaml): the
  longest ``joint_states`` gap, gaps over 40 ms, and the VM's steal meanwhile.
* micro-benchmarks of the protocol layer, and the computed bus-time budget of the
  README for 1-4 Mbit/s (wire bytes x 10 bit / baud, return delay 0).
"""

from __future__ import annotations

import logging
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from benchmarks import processes

LOG = logging.getLogger('bench.driver')
#: robot.yaml's driver_node entry, on this machine's last CPU (the Jetson's CPU 2).
ROBOT_REALTIME = (f'priority=85,cpus={max(os.sched_getaffinity(0))},lock_memory=1,'
                  f'gc=freeze')
N_CYCLES = 600
N_MICRO = 2000


def _pct(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values) * 1000.0
    return {'p50': round(float(np.percentile(arr, 50)), 4),
            'p99': round(float(np.percentile(arr, 99)), 4),
            'mean': round(float(arr.mean()), 4)}


#: The emulator's SCHED_FIFO priority in the soak: above the driver, as hil.yaml's hil_sim.
EMULATOR_PRIORITY = 90


def _fifo(priority: int) -> None:
    """preexec_fn: SCHED_FIFO for the child (every thread it makes inherits it), where
    permitted; the soak reports what it got."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError:
        pass


def _start_emulator(workdir: pathlib.Path, priority: int = 0) -> tuple[subprocess.Popen, str]:
    path_file = workdir / 'dxl.path'
    proc = subprocess.Popen([sys.executable, '-m', 'hexapod_driver.emulator',
                             '--path-file', str(path_file), '--log-level', 'WARNING'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                            preexec_fn=(lambda: _fifo(priority)) if priority else None)
    deadline = time.monotonic() + 30
    while not path_file.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError('dxl_emulator did not start')
        time.sleep(0.05)
    return proc, path_file.read_text().strip()


def bus_budget() -> dict[str, dict[str, float]]:
    """Wire time of one cycle for 18 servos (README "Bus-time budget")."""
    from hexapod_driver import protocol as p
    n, data = 18, p.STATE_BLOCK_LENGTH
    fast_tx = 14 + n  # header 7 + inst + addr 2 + len 2 + ids + crc 2
    fast_rx = 7 + 1 + n * (data + 4)  # header 7 + inst + n x (err id data crc)
    sync_rx = n * (11 + data)  # one status packet per servo
    write = 14 + n * 3  # sync write of Goal Current (2 bytes) + ID per servo
    out = {}
    for baud in (1_000_000, 2_000_000, 3_000_000, 4_000_000):
        ms = 10_000.0 / baud  # ms per byte: 10 bits (8N1)
        out[f'{baud // 1_000_000}M'] = {
            'fast_cycle_ms': round((fast_tx + fast_rx + write) * ms, 3),
            'sync_cycle_ms': round((fast_tx + sync_rx + write) * ms, 3),
            'bytes_fast': fast_tx + fast_rx + write, 'bytes_sync': fast_tx + sync_rx + write}
    return out


def micro() -> dict[str, dict[str, float]]:
    """Per-call time of the pure protocol functions the emulator and driver use."""
    from hexapod_driver import protocol as p
    blocks = [(i, 0, bytes(range(10))) for i in range(1, 19)]
    status = p.build_fast_sync_status(blocks)
    write = bytes([102, 0, 2, 0]) + b''.join(bytes((i, 0x10, 0x00)) for i in range(1, 19))
    ids = list(range(1, 19))
    timings: dict[str, list[float]] = {'build_fast_sync_status': [], 'parse_packet': [],
                                       'parse_fast_sync_payload': [],
                                       'build_sync_write': []}
    for _ in range(N_MICRO):
        t0 = time.perf_counter()
        p.build_fast_sync_status(blocks)
        t1 = time.perf_counter()
        p.parse_packet(status)
        t2 = time.perf_counter()
        p.parse_fast_sync_payload(status[8:], ids, 10)
        t3 = time.perf_counter()
        p.build_instruction(p.BROADCAST_ID, p.Instruction.SYNC_WRITE, write)
        t4 = time.perf_counter()
        for key, dt in zip(timings, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            timings[key].append(dt)
    return {k: _pct(v) for k, v in timings.items()}


def _process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (Linux /proc)."""
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def node_process(workdir: pathlib.Path, window_s: float = 8.0, realtime: str = '',
                 load: bool = False) -> dict[str, float]:
    """CPU share and joint_states rate of the installed driver_node under a command stream;
    with ``realtime`` (a ``HEXAPOD_REALTIME`` text) the driver runs with those settings and
    the emulator at :data:`EMULATOR_PRIORITY`; ``load`` adds a busy loop at nice 0."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from hexapod_description.constants import JOINT_NAMES
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    emulator, port = _start_emulator(workdir, EMULATOR_PRIORITY if realtime else 0)
    exe = pathlib.Path(get_package_prefix('hexapod_driver')) / 'lib' / 'hexapod_driver'
    namespace = f'/bench_driver_{os.getpid()}'
    env = {**os.environ, 'HEXAPOD_REALTIME': realtime} if realtime else None
    driver = subprocess.Popen([str(exe / 'driver_node'), '--ros-args', '-r', f'__ns:={namespace}',
                               '-p', f'port:={port}', '-p', 'latency_timer_ms:=8.0'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=env)
    busy = subprocess.Popen([sys.executable, '-c', 'while True: pass']) if load else None
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_driver_probe', namespace=namespace, context=context)
    stamps: list[float] = []  # arrival at this listener
    sampled: list[float] = []  # the header stamps: when the driver read the servos

    def on_state(msg: JointState) -> None:
        stamps.append(time.monotonic())
        sampled.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)

    node.create_subscription(JointState, 'joint_states', on_state, qos_profile_sensor_data)
    pub = node.create_publisher(JointState, 'joint_effort_cmd',
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    command = JointState(name=list(JOINT_NAMES), effort=[0.1] * 18)
    node.create_timer(0.02, lambda: pub.publish(command))
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while len(stamps) < 100 and time.monotonic() < deadline:  # started, streaming
            executor.spin_once(timeout_sec=0.05)
        if len(stamps) < 100:
            raise RuntimeError('driver_node published no joint_states')
        cpu0, t0, n0 = _process_cpu_s(driver.pid), time.monotonic(), len(stamps)
        steal0 = processes.cpu_times()
        while time.monotonic() - t0 < window_s:
            executor.spin_once(timeout_sec=0.05)
        cpu1, t1 = _process_cpu_s(driver.pid), time.monotonic()
        gaps = np.diff(np.asarray(stamps[n0:]))
        figures = {'cpu_share_of_one_core': round((cpu1 - cpu0) / (t1 - t0), 3),
                   'joint_states_hz': round((len(stamps) - n0) / (t1 - t0), 2),
                   'joint_states_max_gap_ms': round(float(gaps.max()) * 1000.0, 1)
                   if gaps.size else None}
        if realtime or load:
            figures.update({
                'seconds': round(t1 - t0, 1), 'realtime': realtime or 'off', 'busy_loop': load,
                'emulator_policy': _policy_name(emulator.pid),
                'steal_share': processes.steal_share(steal0),
                'joint_states_gap_p99_ms': round(float(np.percentile(gaps, 99)) * 1000.0, 2)
                if gaps.size else None,
                'gaps_over_40ms': int(np.sum(gaps > 0.04)),
                # the driver's own cadence, without this listener's scheduling
                'sample_max_gap_ms': round(float(np.diff(sampled[n0:]).max()) * 1000.0, 1)
                if gaps.size else None})
        return figures
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        if busy is not None:
            busy.kill()
            busy.wait()
        for proc in (driver, emulator):
            processes.stop(proc)


def _policy_name(pid: int) -> str:
    try:
        return {os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_OTHER: 'SCHED_OTHER'}.get(
            os.sched_getscheduler(pid), 'other')
    except OSError:
        return 'unknown'


def main(out_dir: pathlib.Path) -> dict:
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from hexapod_description.constants import JOINT_NAMES

    from hexapod_driver.bus import DxlBus
    from hexapod_driver.driver_core import DriverCore, DriverSettings
    from hexapod_driver.joint_map import default_joint_map_path, load_joint_map
    from hexapod_driver.units import get_model

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    figures: dict = {'bus_budget': bus_budget(), 'micro_ms': micro()}
    with tempfile.TemporaryDirectory(prefix='bench_driver_') as tmp:
        emulator, port = _start_emulator(pathlib.Path(tmp))
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node('bench_driver', context=context)
        try:
            model = get_model('XM430-W350')
            joints = load_joint_map(default_joint_map_path())
            core = DriverCore(DxlBus(port, joints.id_list, model, latency_timer_ms=8.0),
                              joints, model, DriverSettings(command_timeout_periods=100))
            core.connect()
            core.arm()
            publisher = node.create_publisher(JointState, 'joint_states',
                                              qos_profile_sensor_data)
            command = [0.1] * 18

            def one_cycle() -> tuple[float, float, float]:
                core.set_command(JOINT_NAMES, effort=command)
                c0, w0 = time.thread_time(), time.perf_counter()
                reading = core.cycle().reading
                w1 = time.perf_counter()
                c1 = time.thread_time()
                if reading is not None:
                    msg = JointState(name=list(JOINT_NAMES), position=reading.position.tolist(),
                                     velocity=reading.velocity.tolist(),
                                     effort=reading.effort.tolist())
                    msg.header.stamp = node.get_clock().now().to_msg()
                    publisher.publish(msg)
                w2 = time.perf_counter()
                return c1 - c0, w1 - w0, w2 - w1

            for _ in range(50):  # warm-up (health poll, caches)
                one_cycle()
            cpu, wall, pub = zip(*(one_cycle() for _ in range(N_CYCLES)))
            figures['cycle_cpu_ms'] = _pct(list(cpu))
            figures['cycle_wall_ms'] = _pct(list(wall))
            figures['publish_ms'] = _pct(list(pub))
            start, n = time.perf_counter(), 0
            while time.perf_counter() - start < 3.0:
                one_cycle()
                n += 1
            figures['max_rate_hz'] = round(n / (time.perf_counter() - start), 1)
            period, deadline, overruns = 0.02, time.monotonic(), 0
            starts = []
            while len(starts) < 150:  # 3 s at 50 Hz, the node's schedule
                starts.append(time.monotonic())
                one_cycle()
                deadline += period
                now = time.monotonic()
                if deadline < now:
                    overruns += 1
                    deadline = now
                time.sleep(max(0.0, deadline - now))
            figures['rate_at_50hz'] = {
                'hz': round((len(starts) - 1) / (starts[-1] - starts[0]), 2),
                'overruns': overruns}
            figures['failed_cycles'] = core.failed_cycles
            figures['fast_sync_reads'] = core.bus.stats.fast_reads
            core.disconnect()
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)
            emulator.terminate()
            emulator.wait(timeout=10)
        figures['node_process'] = node_process(pathlib.Path(tmp))
        soak_s = float(os.environ.get('HEXAPOD_BENCH_DRIVER_SOAK_S', '60'))
        if soak_s > 0:
            figures['soak'] = node_process(pathlib.Path(tmp), soak_s, realtime=ROBOT_REALTIME,
                                           load=True)
            LOG.info('soak %.0f s, busy core, real-time: joint_states max gap %s ms, %d over '
                     '40 ms (steal %.1f %%)', figures['soak']['seconds'],
                     figures['soak']['joint_states_max_gap_ms'],
                     figures['soak']['gaps_over_40ms'], 100 * figures['soak']['steal_share'])
    LOG.info('%-28s %10s %10s', 'driver (18 servos, pty)', 'p50 ms', 'p99 ms')
    for key in ('cycle_cpu_ms', 'cycle_wall_ms', 'publish_ms'):
        LOG.info('%-28s %10.3f %10.3f', key, figures[key]['p50'], figures[key]['p99'])
    for key, value in figures['micro_ms'].items():
        LOG.info('%-28s %10.4f %10.4f', key, value['p50'], value['p99'])
    LOG.info('max loop rate %.0f Hz; at 50 Hz: %.2f Hz, %d overruns', figures['max_rate_hz'],
             figures['rate_at_50hz']['hz'], figures['rate_at_50hz']['overruns'])
    LOG.info('driver_node process: %.0f %% of a core, joint_states %.1f Hz (max gap %s ms)',
             100.0 * figures['node_process']['cpu_share_of_one_core'],
             figures['node_process']['joint_states_hz'],
             figures['node_process']['joint_states_max_gap_ms'])
    for baud, row in figures['bus_budget'].items():
        LOG.info('bus budget %s: fast %.3f ms, sync %.3f ms', baud, row['fast_cycle_ms'],
                 row['sync_cycle_ms'])
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    main(pathlib.Path('out/bench'))
