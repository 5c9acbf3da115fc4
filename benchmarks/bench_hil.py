"""The robot graph through ``bringup hil``: the bus cycle on the wire, and a 10-minute soak.

Issue 13 items 3 and 5, measured with the installed nodes as processes (``GraphRunner``
on ``config/hil.yaml``, the robot's parameter files, only the two port links changed):

* ``bus_cycle``: ``hil_sim`` + ``driver_node`` at 1, 2, 3 and 4 Mbit/s (both sides set
  to the rate; the emulated servos pace their replies at it, plus the 1 ms USB latency
  timer), torque on at zero current: the driver's cycle as the emulator's wire side
  measures it (``BusCycleMeter``: state read to the end of the Sync Write after it) and
  as the driver measures it (``bus_time_ms``).
* ``soak``: the whole graph for ``HEXAPOD_BENCH_SOAK_S`` seconds (default 600) after the
  stand-up, walking a circle (0.1 m/s forward, 0.3 rad/s): the driver's latest cycle
  start after its schedule and the cycles more than 5 ms late; the policy's missed
  deadlines and longest period; messages counted on both sides (the sender's count at
  the moment of each receiver status, interpolated between the sender's statuses: the
  difference is the loss plus what was in flight, one or two messages); each process's
  resident memory after the first minute and at the end; safety transitions seen.
* ``latency``: the same walk for ``HEXAPOD_BENCH_LATENCY_S`` seconds (default 60) per way
  of answering a sample (:data:`LATENCY_MODES`): the robot's configuration (the driver
  writes the command it holds in its next cycle, the policy steps on its timer), the
  driver writing each command as it comes (``write_on_arrival``), and that with the
  policy stepping on each sample (``loop_trigger: joint_states``): the driver's
  state-to-goal latency, its lateness, the policy's missed deadlines and the loss.

* ``standups``: ``HEXAPOD_BENCH_STANDUPS`` (default 10) separate start-ups of the whole
  graph, each with its own wires, as ``run_sim --hil``'s operator runs them (limp robot,
  enable until accepted, 3 s to stand up, 2 s of walking): per run the policy's safety
  trips, the driver's failed configures, the Bus Watchdog expiries and each hil_sim
  thread's longest stall, read from the nodes' logs.

Nodes run with the graph's real-time settings where the kernel grants them (root here).
Nothing is asserted; figures go to out/bench/hil.json. ``HEXAPOD_BENCH_SOAK_S=0`` skips
the soak, ``HEXAPOD_BENCH_LATENCY_S=0`` the latency walks, ``HEXAPOD_BENCH_STANDUPS=0`` the
stand-ups and ``HEXAPOD_BENCH_BUS_CYCLE=0`` the bus cycles.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import pathlib
import re
import shutil
import tempfile
import time
import uuid

import numpy as np

from benchmarks.bench_deadlines import Sampler
from benchmarks.processes import StealSampler, cpu_times, steal_share

LOG = logging.getLogger('bench_hil')
BAUDS = (1_000_000, 2_000_000, 3_000_000, 4_000_000)
BUS_WINDOW_S = 8.0
START_S = 90.0
#: Ways of answering a state sample, as node parameter overrides of the robot graph.
LATENCY_MODES = {
    'next_cycle': {},
    'on_arrival': {'driver_node': {'write_on_arrival': True}},
    'on_arrival_joint_states': {'driver_node': {'write_on_arrival': True},
                                'policy_node': {'loop_trigger': 'joint_states'}},
}


class _Probe:
    """Diagnostics of the graph's nodes (the latest, and a history), a cmd_vel publisher."""

    def __init__(self, namespace: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_srvs.srv import Trigger

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_hil_probe', namespace=namespace,
                                      context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.prefix = namespace.strip('/') + '/'
        self.latest: dict[str, tuple[str, dict[str, str]]] = {}
        self.history: dict[str, list[tuple[float, dict[str, str]]]] = {}
        self.transitions: list[str] = []
        self.transition_times: list[float] = []  #: monotonic time of each transition
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.cmd = self.node.create_publisher(
            Twist, 'cmd_vel', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.twist = Twist
        self.enable_client = self.node.create_client(Trigger, 'policy_node/enable')
        self.trigger = Trigger

    def _on_diag(self, msg) -> None:
        now = time.monotonic()
        for s in msg.status:
            if not s.name.startswith(self.prefix):
                continue
            name = s.name[len(self.prefix):]
            values = {kv.key: kv.value for kv in s.values}
            if name == 'policy_node: policy':
                state = s.message.split(':')[0]
                if not self.transitions or self.transitions[-1].split(':')[0] != state:
                    self.transitions.append(s.message[:160])
                    self.transition_times.append(now)
            self.latest[name] = (s.message, values)
            self.history.setdefault(name, []).append((now, values))

    def value(self, name: str, key: str) -> str:
        return self.latest.get(name, ('', {}))[1].get(key, '')

    def spin_until(self, done, limit_s: float, what: str) -> None:
        deadline = time.monotonic() + limit_s
        while not done():
            self.executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError(f'no {what} within {limit_s} s: {self.latest}')

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def enable(self) -> None:
        """``policy_node/enable`` as an operator: again while it refuses."""
        self.spin_until(self.enable_client.service_is_ready, START_S, 'enable service')
        deadline = time.monotonic() + START_S
        while True:
            future = self.enable_client.call_async(self.trigger.Request())
            self.spin_until(future.done, 30.0, 'enable answer')
            if future.result().success:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f'enable refused: {future.result().message}')
            self.spin_for(0.5)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _graph(tmp: pathlib.Path, names: tuple[str, ...], overrides: dict):
    from hexapod_bringup.graph import GraphRunner, load_graph

    graph = load_graph('hil')
    graph = dataclasses.replace(graph, nodes=tuple(n for n in graph.nodes if n.name in names))
    namespace = f'/bench_hil_{uuid.uuid4().hex[:8]}'
    links = {'hil_sim': {'dxl_link': str(tmp / 'dxl'), 'imu_link': str(tmp / 'ebimu'),
                         'diagnostics_period': 1.0},
             'driver_node': {'port': str(tmp / 'dxl')}, 'imu_node': {'port': str(tmp / 'ebimu')}}
    node_overrides = {n: {**links.get(n, {}), **overrides.get(n, {})} for n in names}
    runner = GraphRunner(graph, namespace=namespace, log_dir=tmp / 'logs',
                         node_overrides={k: v for k, v in node_overrides.items() if v})
    return runner, namespace


def bus_cycle(baud: int) -> dict:
    """The driver's cycle at ``baud``, wire side and driver side."""
    with tempfile.TemporaryDirectory(prefix='bench_hil_bus_') as tmp:
        runner, namespace = _graph(pathlib.Path(tmp), ('hil_sim', 'driver_node'),
                                   {'hil_sim': {'baud_rate': baud},
                                    'driver_node': {'baud_rate': baud}})
        probe = _Probe(namespace)
        try:
            runner.start()
            probe.spin_until(lambda: probe.value('hil_sim: simulation', 'torque_enabled')
                             == '18', START_S, 'driver armed')
            probe.spin_for(BUS_WINDOW_S)
            sim = probe.latest['hil_sim: simulation'][1]
            bus = probe.latest['driver_node: bus'][1]
            return {
                'wire_cycle_ms_p50': float(sim['bus_cycle_ms_p50']),
                'wire_cycle_ms_p99': float(sim['bus_cycle_ms_p99']),
                'wire_cycle_ms_max': float(sim['bus_cycle_ms_max']),
                'wire_period_ms_p50': float(sim['bus_period_ms_p50']),
                'driver_bus_time_ms_p50': float(bus['bus_time_ms_p50']),
                'driver_bus_time_ms_max': float(bus['bus_time_ms_max']),
                'driver_rate_hz': float(bus['rate_hz_measured']),
                'timeouts': int(bus['timeouts']), 'fast_sync_read': bus['fast_sync_read']}
        finally:
            runner.stop()
            probe.close()


def _rss_kb(pid: int) -> int | None:
    try:
        for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _loss(sender: list[tuple[float, dict[str, str]]], sent_key: str,
          receiver: list[tuple[float, dict[str, str]]], got_key: str) -> dict:
    """Sender's count interpolated at each receiver status, minus the receiver's count."""
    ts = np.array([t for t, _ in sender])
    sent = np.array([float(v[sent_key]) for _, v in sender])
    rows = [(t, float(v[got_key])) for t, v in receiver if ts[0] <= t <= ts[-1]]
    if not rows:
        return {'samples': 0}
    diff = np.array([np.interp(t, ts, sent) - got for t, got in rows])
    return {'samples': len(rows), 'sent_minus_received_max': round(float(diff.max()), 1),
            'sent_minus_received_final': round(float(diff[-1]), 1),
            'sent_final': int(sent[-1]), 'received_final': int(rows[-1][1])}


def _in_soak(bus: list[tuple[float, dict[str, str]]], pol: list[tuple[float, dict[str, str]]],
             start: float) -> dict:
    """Counter increments from the first status the soak received to the last, and when
    (s from the soak's start, monotonic as the driver's clock) the slowest cycle was."""
    first_bus, last_bus = bus[0][1], bus[-1][1]
    out: dict = {k: int(last_bus[k]) - int(first_bus[k])
                 for k in ('late_over_5ms', 'failed_cycles', 'timeouts', 'overruns',
                           'health_reads_deferred')}
    out['policy_missed_deadlines'] = (int(pol[-1][1]['missed_deadlines'])
                                      - int(pol[0][1]['missed_deadlines']))
    out['gc_pauses_at_start'] = first_bus['gc_pauses']
    at = re.search(r' at ([0-9.]+) s \(monotonic\)', last_bus['slowest_cycle'])
    out['slowest_cycle_s'] = round(float(at.group(1)) - start, 1) if at else None
    return out


def soak(duration_s: float, overrides: dict | None = None) -> dict:
    """The whole graph walking for ``duration_s`` after the stand-up."""
    names = ('hil_sim', 'driver_node', 'imu_node', 'policy_node')
    with tempfile.TemporaryDirectory(prefix='bench_hil_soak_') as tmp:
        runner, namespace = _graph(pathlib.Path(tmp), names, overrides or {})
        probe = _Probe(namespace)
        try:
            runner.start()
            probe.spin_until(lambda: probe.value('hil_sim: simulation', 'torque_enabled')
                             == '18' and probe.value('driver_node: bus', 'state') == 'active',
                             START_S, 'driver armed')
            probe.enable()
            probe.spin_until(lambda: probe.value('policy_node: policy', 'state') == 'active',
                             30.0, 'policy active')
            probe.spin_for(3.0)  # the stand-up
            twist = probe.twist()
            twist.linear.x, twist.angular.z = 0.1, 0.3
            pids = dict(runner.pids())
            # hil_sim's wires live in its child process (hexapod_hil.hil_process): its
            # memory is the simulator's, the node's process holds only the ROS side.
            core = probe.value('hil_sim: simulation', 'core_pid')
            tracked = list(names)
            if core.isdigit() and int(core) > 0:
                pids['hil_sim_core'] = int(core)
                tracked.append('hil_sim_core')
            rss: dict[str, dict[str, int | None]] = {n: {} for n in tracked}
            start = time.monotonic()
            cpu0 = cpu_times()
            steal = StealSampler()
            steal.start()
            sched = Sampler({'hil_sim_core': pids['hil_sim_core']}
                            if 'hil_sim_core' in pids else {},
                            child_threads(pids.get('hil_sim_core')))
            sched.start()
            probe.history.clear()
            next_rss, next_cmd = start + 60.0, start
            while (now := time.monotonic()) - start < duration_s:
                if now >= next_cmd:
                    probe.cmd.publish(twist)
                    next_cmd = now + 0.1
                if now >= next_rss:
                    for n in tracked:
                        rss[n].setdefault('after_60s_kb', _rss_kb(pids[n]))
                    next_rss = float('inf')
                probe.executor.spin_once(timeout_sec=0.02)
                if runner.poll() is not None:
                    raise RuntimeError(f'graph stopped: {runner.poll()}')
            steal.stop()
            sched.running = False
            for n in tracked:
                rss[n]['end_kb'] = _rss_kb(pids[n])
                a, b = rss[n].get('after_60s_kb'), rss[n]['end_kb']
                rss[n]['growth_kb'] = (b - a) if a is not None and b is not None else None
            hist = probe.history
            bus, pol = hist['driver_node: bus'], hist['policy_node: policy']
            sim = probe.latest['hil_sim: simulation'][1]
            last_bus, last_pol = bus[-1][1], pol[-1][1]
            periods = [float(v['loop_period_max_s']) for _, v in pol]
            return {
                'duration_s': round(time.monotonic() - start, 1),
                'steal_share': steal_share(cpu0),
                'driver': {k: last_bus[k] for k in (
                    'state', 'late_max_ms', 'late_over_5ms', 'overruns', 'cycles',
                    'failed_cycles', 'timeouts', 'cycle_time_ms_max_total',
                    'rate_hz_measured', 'commands_timed', 'slowest_cycle', 'gc_pauses',
                    'health_reads_deferred')},
                # state read on the bus -> the Goal Current written from it (the last
                # 3000 commands): physics -> torque, but for the present values' age
                # (at most one physics step) and the servo applying it (the next step)
                'state_to_goal_ms': {q: last_bus[f'state_to_goal_ms_{q}']
                                     for q in ('p50', 'p99', 'max')},
                # The driver's and policy's counters run from their activation (the
                # stand-up included); these are the soak's own share of them.
                'in_soak': _in_soak(bus, pol, start),
                'policy': {'state': last_pol['state'],
                           'missed_deadlines': last_pol['missed_deadlines'],
                           'loop_period_max_ms': round(max(periods) * 1e3, 3),
                           # diagnostics windows (1 s) whose longest period started its
                           # step more than 5 ms late
                           'windows_over_25ms': sum(p > 0.025 for p in periods),
                           'windows': len(periods),
                           'steps': last_pol['steps']},
                'commands': _loss(pol, 'commands_published', bus, 'commands_received'),
                'joint_states': _loss(bus, 'joint_states_published', pol,
                                      'joint_states_received'),
                'wire': {k: sim[k] for k in sim if k.startswith('bus_')},
                'physics': {k: sim[k] for k in ('real_time_factor', 'resyncs', 'max_lag_ms',
                                                'torso_height_m')},
                'rss': rss,
                'stalls': _attributed_stalls(pathlib.Path(tmp) / 'logs' / 'hil_sim.log',
                                             steal, sched, start),
                'driver_slow_cycles': _slow_cycles(pathlib.Path(tmp) / 'logs' / 'driver_node.log'),
                'steal_bursts': [{**b, 'start': round(b['start'] - start, 3),
                                  'end': round(b['end'] - start, 3)}
                                 for b in steal.bursts()],
                'policy_transitions': probe.transitions,
                #: seconds from the soak's start (negative: during the stand-up)
                'policy_transition_s': [round(t - start, 1) for t in probe.transition_times],
            }
        finally:
            runner.stop()
            probe.close()


_STALL = re.compile(r'stall: (\w+) held up ([0-9.]+) ms')
_STALL_AT = re.compile(r'stall: (\w+) held up ([0-9.]+) ms, .*\(monotonic ([0-9.]+) s\)')
_GC_AT = re.compile(r'gc pause: gen(\d) ([0-9.]+) ms in the simulator, '
                    r'.*\(monotonic ([0-9.]+) s\)')


def _gc_pauses(text: str) -> list[tuple[float, float]]:
    """(monotonic start, length s) of each collector pause hil_sim logged."""
    return [(float(m[3]), float(m[2]) / 1e3) for m in map(_GC_AT.search, text.splitlines())
            if m]


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Seconds two (start, length) intervals share."""
    return max(0.0, min(a[0] + a[1], b[0] + b[1]) - max(a[0], b[0]))


def child_threads(pid: int | None) -> dict[str, tuple[int, int]]:
    """``{'<comm>:<tid>': (pid, tid)}`` of the simulator child's threads (the child names
    its wire threads after their Python names), for a per-thread :class:`Sampler`."""
    if pid is None:
        return {}
    found = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return {}
    for tid in tids:
        try:
            comm = pathlib.Path(f'/proc/{pid}/task/{tid}/comm').read_text().strip()
        except OSError:
            continue
        found[f'{comm}:{tid}'] = (pid, int(tid))
    return found


def _attributed_stalls(log: pathlib.Path, steal: StealSampler, sched: Sampler,
                       start: float) -> list[dict]:
    """Each stall hil_sim logged during the soak, with what the simulator's process and
    the CPUs did meanwhile: **steal** when one CPU lost at least half the stall to the
    hypervisor, **gc** when a collection in the simulator's process (which holds the GIL
    every wire thread needs) covered half of it, **starved** when the process's threads
    waited that long in the run queue, **blocked** otherwise (asleep: a lock, a pipe,
    uninterruptible I/O)."""
    found = []
    text = log.read_text(errors='replace') if log.exists() else ''
    collections = _gc_pauses(text)
    for match in map(_STALL_AT.search, text.splitlines()):
        if not match or float(match[3]) < start:
            continue
        at, length = float(match[3]), float(match[2]) / 1e3
        lost = steal.steal_ms(at, at + length)
        on_cpu, waiting = (sched.during('hil_sim_core', at, at + length)
                           if 'hil_sim_core' in sched.pids else (0.0, 0.0))
        in_gc = sum(_overlap((at, length), pause) for pause in collections)
        # which of the child's threads ran meanwhile (ms on a CPU, over 1 ms only)
        threads = {name: round(ms, 1) for name in sched.threads
                   if (ms := sched.during(name, at, at + length)[0] * 1e3) > 1.0}
        kind = ('steal' if lost and max(lost) >= 500 * length else
                'gc' if in_gc >= 0.5 * length else
                'starved' if waiting > 0.5 * length else 'blocked')
        found.append({'thread': match[1], 'ms': float(match[2]), 't_s': round(at - start, 3),
                      'kind': kind, 'steal_ms': lost, 'on_cpu_ms': round(on_cpu * 1e3, 1),
                      'run_queue_ms': round(waiting * 1e3, 1), 'gc_ms': round(in_gc * 1e3, 1),
                      'threads_on_cpu_ms': threads})
    return found


def _slow_cycles(log: pathlib.Path) -> list[str]:
    """The driver's warnings of cycles over two periods, each with its phases and GC."""
    text = log.read_text(errors='replace') if log.exists() else ''
    return [line.split('slow cycle: ', 1)[1][:240] for line in text.splitlines()
            if 'slow cycle: ' in line]


def standups(count: int, log_root: pathlib.Path) -> dict:
    """``count`` start-ups of the graph to a 2 s walk; what tripped and what stalled."""
    from hexapod_bringup.graph import load_graph
    from hexapod_bringup.run_sim import HIL_STAND_UP_S, run_graph_profile
    from hexapod_bringup.scenario import Segment

    runs = []
    for k in range(count):
        wires = pathlib.Path(tempfile.mkdtemp(prefix='bench_hil_'))
        cpu0 = cpu_times()
        logs = log_root / f'standup_{k}'
        nodes = {'hil_sim': {'dxl_link': str(wires / 'dxl'), 'imu_link': str(wires / 'ebimu')},
                 'driver_node': {'port': str(wires / 'dxl')},
                 'imu_node': {'port': str(wires / 'ebimu')}}
        _, reason = run_graph_profile(
            load_graph('hil'), (Segment('walk', 2.0, vx=0.1),), node_overrides=nodes,
            enable='policy_node/enable', reconfigure='driver_node',
            rearm='driver_node/torque', settle_s=HIL_STAND_UP_S, log_dir=logs,
            wall_limit_s=120.0)

        def lines(node: str) -> list[str]:
            path = logs / f'{node}.log'
            return path.read_text(errors='replace').splitlines() if path.exists() else []

        stalls: dict[str, float] = {}
        for match in map(_STALL.search, lines('hil_sim')):
            if match:
                stalls[match[1]] = max(stalls.get(match[1], 0.0), float(match[2]))
        runs.append({
            'failure': reason, 'steal_share': steal_share(cpu0),
            'trips': [line.split(']: ', 1)[-1][:160] for line in lines('policy_node')
                      if '-> safe' in line],
            'configure_failures': sum('cannot start the bus' in line
                                      for line in lines('driver_node')),
            'watchdog_expiries': sum('bus watchdog of ID' in line for line in lines('hil_sim')),
            # the driver's own account of a cycle over two periods: which phase took it
            'driver_slow_cycles': _slow_cycles(logs / 'driver_node.log'),
            'longest_stall_ms': stalls,
        })
        shutil.rmtree(wires, ignore_errors=True)
        LOG.info('stand-up %d: %s', k, runs[-1])
    return {'runs': runs, 'count': count,
            'steal_share_max': max((r['steal_share'] for r in runs), default=0.0),
            'runs_with_a_trip': sum(bool(r['trips']) for r in runs),
            'trips': sum(len(r['trips']) for r in runs),
            'configure_failures': sum(r['configure_failures'] for r in runs),
            'longest_stall_ms': {name: max(r['longest_stall_ms'].get(name, 0.0) for r in runs)
                                 for name in ('physics_loop', 'physics_step', 'bus_loop',
                                              'imu_line')}}


def main(out_dir: pathlib.Path) -> dict:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    figures: dict = {'bus_cycle': {}}
    for baud in BAUDS if os.environ.get('HEXAPOD_BENCH_BUS_CYCLE', '1') != '0' else ():
        figures['bus_cycle'][f'{baud // 1_000_000}M'] = bus_cycle(baud)
        LOG.info('%d Mbit/s: %s', baud // 1_000_000, figures['bus_cycle'][f'{baud // 1_000_000}M'])
    latency_s = float(os.environ.get('HEXAPOD_BENCH_LATENCY_S', '60'))
    if latency_s > 0:
        figures['latency'] = {}
        for mode, overrides in LATENCY_MODES.items():
            run = soak(latency_s, overrides)
            figures['latency'][mode] = {'overrides': overrides, **{k: run[k] for k in (
                'duration_s', 'steal_share', 'state_to_goal_ms', 'driver', 'policy',
                'commands', 'policy_transitions')}}
            LOG.info('latency %s: state to goal %s', mode, run['state_to_goal_ms'])
    count = int(os.environ.get('HEXAPOD_BENCH_STANDUPS', '10'))
    if count > 0:
        figures['standups'] = standups(count, out_dir / 'hil_standups')
        LOG.info('stand-ups: %d of %d with a trip', figures['standups']['runs_with_a_trip'],
                 count)
    soak_s = float(os.environ.get('HEXAPOD_BENCH_SOAK_S', '600'))
    if soak_s > 0:
        figures['soak'] = soak(soak_s)
        LOG.info('soak: %s', figures['soak'])
    return figures


if __name__ == '__main__':
    import json
    import sys
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else 'out/bench')
    out.mkdir(parents=True, exist_ok=True)
    result = main(out)
    (out / 'hil.json').write_text(json.dumps(result, indent=2) + '\n')
