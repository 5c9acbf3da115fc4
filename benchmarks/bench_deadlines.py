"""Where the real-time sim graph's deadline misses come from, and what the real-time option does.

The ``sim_policy`` graph runs in real time (``bringup``'s GraphRunner, the installed nodes)
with a busy-loop process at nice 0 beside it, once with normal scheduling and once with the
real-time settings of ``robot.yaml`` (``HEXAPOD_REALTIME``: SCHED_FIFO, frozen GC) for both
nodes. A probe records the receive time of every ``joint_states`` (the bridge's output,
what the policy steps on) and ``joint_effort_cmd`` (the policy's answer). A sampler thread
reads each node's ``/proc/<pid>/schedstat`` (time on CPU, time waiting in the run queue)
every 5 ms, so each gap in a stream can be attributed: **starved** when the process that
should have published spent most of the gap waiting for a CPU (the kernel gave the core to
someone else), **busy** when it was on the CPU most of the gap (its own work: physics
catch-up, a garbage collection, a callback), **idle** otherwise (it slept: a timer or a
DDS delivery that came late). Also reported: the share of CPU time the hypervisor stole.

Duration: HEXAPOD_BENCH_DEADLINE_S (default 60) seconds per condition. Nothing is asserted;
figures go to out/bench/deadlines.json.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import subprocess
import sys
import threading
import time

import numpy as np

from benchmarks.processes import cpu_times, steal_share

LOG = logging.getLogger('bench_deadlines')
#: A gap in a 50 Hz stream longer than this (s) is reported and attributed.
GAP_S = 0.04
#: Sampling period of the schedstat reader (s).
SAMPLE_S = 0.005
#: The robot's policy settings (robot.yaml), for both nodes of the sim graph here.
REALTIME = 'priority=80,gc=freeze,lock_memory=1'


def _schedstat(pid: int) -> tuple[float, float] | None:
    """(s on CPU, s waiting in the run queue) of every thread of ``pid`` (None: gone)."""
    on_cpu = waiting = 0.0
    try:
        for tid in os.listdir(f'/proc/{pid}/task'):
            with open(f'/proc/{pid}/task/{tid}/schedstat') as f:
                run, wait, _ = f.read().split()
            on_cpu += int(run) * 1e-9
            waiting += int(wait) * 1e-9
    except (FileNotFoundError, ProcessLookupError, ValueError):
        return None
    return on_cpu, waiting


def _thread_schedstat(pid: int, tid: int) -> tuple[float, float] | None:
    """(s on CPU, s waiting in the run queue) of one thread (None: gone)."""
    try:
        with open(f'/proc/{pid}/task/{tid}/schedstat') as f:
            run, wait, _ = f.read().split()
    except (OSError, ValueError):
        return None
    return int(run) * 1e-9, int(wait) * 1e-9


class Sampler(threading.Thread):
    """Samples (time, on-CPU s, run-queue s) of each named process every SAMPLE_S, and of
    each named thread (``threads``: name -> (pid, tid))."""

    def __init__(self, pids: dict[str, int],
                 threads: dict[str, tuple[int, int]] | None = None) -> None:
        super().__init__(daemon=True)
        self.pids = pids
        self.threads = dict(threads or {})
        self.samples: dict[str, list[tuple[float, float, float]]] = {
            n: [] for n in [*pids, *self.threads]}
        self.running = True

    def run(self) -> None:
        while self.running:
            now = time.monotonic()
            for name, pid in self.pids.items():
                stat = _schedstat(pid)
                if stat is not None:
                    self.samples[name].append((now, *stat))
            for name, (pid, tid) in self.threads.items():
                stat = _thread_schedstat(pid, tid)
                if stat is not None:
                    self.samples[name].append((now, *stat))
            time.sleep(SAMPLE_S)

    def during(self, name: str, start: float, end: float) -> tuple[float, float]:
        """(on-CPU s, run-queue s) of ``name`` between two monotonic times."""
        rows = np.array(self.samples[name])
        if rows.size == 0:
            return 0.0, 0.0
        before = rows[rows[:, 0] <= start]
        after = rows[rows[:, 0] >= end]
        first = before[-1] if len(before) else rows[0]
        last = after[0] if len(after) else rows[-1]
        return float(last[1] - first[1]), float(last[2] - first[2])


def _gaps(arrivals: list[float], sampler: Sampler, source: str) -> dict:
    """Gaps of one stream over GAP_S, each attributed from ``source``'s schedstat."""
    t = np.array(arrivals)
    periods = np.diff(t)
    kinds = {'starved': 0, 'busy': 0, 'idle': 0}
    worst = []
    for k in np.flatnonzero(periods > GAP_S):
        start, end = t[k], t[k + 1]
        on_cpu, waiting = sampler.during(source, start, end)
        gap = end - start
        kind = 'starved' if waiting > 0.5 * gap else 'busy' if on_cpu > 0.5 * gap else 'idle'
        kinds[kind] += 1
        worst.append({'gap_ms': round(gap * 1e3, 1), 'kind': kind,
                      'on_cpu_ms': round(on_cpu * 1e3, 1),
                      'run_queue_ms': round(waiting * 1e3, 1)})
    worst.sort(key=lambda g: -g['gap_ms'])
    return {'messages': int(t.size), 'period_p50_ms': round(float(np.median(periods)) * 1e3, 2),
            'period_p99_ms': round(float(np.percentile(periods, 99)) * 1e3, 2),
            'period_max_ms': round(float(periods.max()) * 1e3, 1),
            f'gaps_over_{int(GAP_S * 1e3)}ms': int(np.sum(periods > GAP_S)),
            'gap_kinds': kinds, 'worst': worst[:5]}


def run_condition(seconds: float, realtime: str, load: bool) -> dict:
    """One real-time sim graph run; figures of both streams and of the nodes' CPU use."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from hexapod_bringup.graph import GraphRunner, load_graph, parse_graph

    base = load_graph('sim_policy')
    spec = {'name': base.name, 'env': dict(base.env), 'nodes': [
        {'name': n.name, 'package': n.package, 'executable': n.executable,
         'params': list(n.params), 'overrides': dict(n.overrides), 'realtime': realtime}
        for n in base.nodes]}
    busy = subprocess.Popen([sys.executable, '-c', 'while True: pass']) if load else None
    with_log = pathlib.Path('out/bench/deadlines_logs') / (realtime and 'realtime' or 'normal')
    runner = GraphRunner(parse_graph(spec), log_dir=with_log)
    rclpy.init()
    probe = rclpy.create_node('bench_deadlines_probe')
    arrivals: dict[str, list[float]] = {'joint_states': [], 'joint_effort_cmd': []}
    # joint_states by its header stamp (the bridge's publication time, wall clock here): a
    # gap is the bridge's, not this probe's scheduling. The policy's commands carry the
    # sample's stamp, so they are timed at arrival (what a downstream node sees), and the
    # policy's own account comes from its diagnostics.
    offset = time.monotonic() - time.time()
    probe.create_subscription(
        JointState, 'joint_states',
        lambda m: arrivals['joint_states'].append(
            m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec + offset),
        qos_profile_sensor_data)
    policy_figures: dict[str, str] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('policy_node'):
                policy_figures.update({kv.key: kv.value for kv in status.values})

    probe.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    probe.create_subscription(JointState, 'joint_effort_cmd',
                              lambda _m: arrivals['joint_effort_cmd'].append(time.monotonic()),
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    sampler: Sampler | None = None
    try:
        runner.start()
        deadline = time.monotonic() + 60.0
        while len(arrivals['joint_effort_cmd']) < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        sampler = Sampler(runner.pids())
        sampler.start()
        for stream in arrivals.values():
            stream.clear()
        cpu0 = cpu_times()
        missed0 = int(policy_figures.get('missed_deadlines', 0))
        steps0 = int(policy_figures.get('steps', 0))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        steal = steal_share(cpu0)
        sampler.running = False
        sampler.join()
        states = runner.poll()
    finally:
        runner.stop()
        if busy is not None:
            busy.kill()
            busy.wait()
        probe.destroy_node()
        rclpy.try_shutdown()
    figures = {'realtime': realtime or 'off', 'busy_loop': load, 'seconds': seconds,
               'graph_failure': states,
               'steal_share': steal,
               'joint_states (sim_bridge)': _gaps(arrivals['joint_states'], sampler,
                                                  'sim_bridge'),
               'joint_effort_cmd (policy_node)': _gaps(arrivals['joint_effort_cmd'], sampler,
                                                       'policy_node'),
               'policy_missed_deadlines': int(policy_figures.get('missed_deadlines', 0))
               - missed0,
               'policy_steps': int(policy_figures.get('steps', 0)) - steps0,
               'policy_state_at_end': policy_figures.get('state', '?')}
    for name in sampler.samples:
        on_cpu, waiting = sampler.during(name, sampler.samples[name][0][0],
                                         sampler.samples[name][-1][0])
        figures[f'{name}_cpu_share'] = round(on_cpu / seconds, 3)
        figures[f'{name}_run_queue_share'] = round(waiting / seconds, 3)
    return figures


def main(out_dir: pathlib.Path) -> dict:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    seconds = float(os.environ.get('HEXAPOD_BENCH_DEADLINE_S', '60'))
    figures = {'normal_one_busy_core': run_condition(seconds, '', load=True),
               'realtime_one_busy_core': run_condition(seconds, REALTIME, load=True),
               'config': {'gap_s': GAP_S, 'sample_s': SAMPLE_S, 'cpus': os.cpu_count(),
                          'load_average_at_start': os.getloadavg()}}
    for cond in ('normal_one_busy_core', 'realtime_one_busy_core'):
        for stream in ('joint_states (sim_bridge)', 'joint_effort_cmd (policy_node)'):
            s = figures[cond][stream]
            LOG.info('%-24s %-32s p99 %6.2f ms  max %6.1f ms  gaps %3d %s', cond, stream,
                     s['period_p99_ms'], s['period_max_ms'], s['gaps_over_40ms'],
                     s['gap_kinds'])
        LOG.info('%-24s policy: %d missed deadlines in %d steps, %s at the end', cond,
                 figures[cond]['policy_missed_deadlines'], figures[cond]['policy_steps'],
                 figures[cond]['policy_state_at_end'])
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    result = main(pathlib.Path('out/bench'))
    pathlib.Path('out/bench').mkdir(parents=True, exist_ok=True)
    pathlib.Path('out/bench/deadlines.json').write_text(json.dumps(result, indent=2))
    LOG.info('%s', json.dumps(result, indent=2))
