"""Policy benchmarks: inference, observation build, sensor-to-torque latency, loop jitter.

* inference: the paper's 65 -> 512-256-128 (ELU) -> 18 actor with random weights, built
  with onnx.helper, through ``PolicyRunner.run`` (one thread, I/O binding, clip), and
  through a plain allocating ``session.run`` for comparison; and the shipped file
  (``HEXAPOD_BENCH_MODEL``, default the installed ``models/policy.onnx``) through
  ``PolicyRunner.run``: with a command map in front of its network (``make train``'s
  calibration) its figure beside the bare MLP's is the map's cost on the 50 Hz path;
* observation build: one robot into the preallocated buffer, and a 4096-robot batch;
* latency: ``policy_node`` and a 50 Hz sensor node in one process over DDS; the node's
  own figure from the arrival of the ``joint_states`` a command used to the publication
  of that command, for both loop triggers (on the timer it is mostly the phase between
  the sensor stream and the timer, 0-20 ms), and for the joint_states trigger the
  bench's round trip (publish ``joint_states`` -> receive ``joint_effort_cmd``). The
  samples carry a strictly increasing ``header.stamp`` from the node clock, as the driver's
  and the sim bridge's do: the joint_states trigger judges a new sample by its stamp, so
  unstamped samples would be stepped by the node's watchdog timer instead. A command
  stepped by a sample carries that sample's stamp, which is how the bench tells the two
  paths apart (the node counts no steps per trigger): the joint_states figures are taken
  over sample-answered commands only, and the benchmark fails when fewer than
  ``MIN_SAMPLE_ANSWERED`` of the active commands answered a sample. The node calls its
  inputs stale only after ``LATENCY_STALE_PERIODS`` (a sample held up on a busy machine
  must not end the measurement); should it still go safe, the bench enables it again
  (``~/enable``) and counts it (``re_enabled``);
* jitter: the installed ``policy_node`` as its own process on wall time, the period
  between its command stamps, idle and with a busy-loop process on the other core.

Durations: HEXAPOD_BENCH_LATENCY_S (default 10) and HEXAPOD_BENCH_JITTER_S (default 60)
seconds per condition; HEXAPOD_BENCH_JITTER_CONDITIONS (comma-separated, default all of
idle, other_core_loaded, other_core_loaded_realtime) picks the jitter conditions. Nothing
here is asserted; figures go to out/bench/policy.json.
"""

from __future__ import annotations

import json
import logging
import math
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from benchmarks.processes import cpu_times, steal_share
from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES, NUM_JOINTS
from hexapod_policy import testing
from hexapod_policy.contract import PolicyContract
from hexapod_policy.observation import OBS_DIM, build_observation
from hexapod_policy.runner import InferenceStatus, PolicyRunner

LOG = logging.getLogger('bench.policy')
#: With loop_trigger joint_states, at least this share of the active commands must carry
#: the stamp of a sample the bench sent (the rest were stepped by the watchdog timer).
MIN_SAMPLE_ANSWERED = 0.5
#: The latency bench's node calls its inputs stale only after this many periods (1 s, the
#: node's default is 3): it measures the step path, and a sample held up on a busy
#: machine must not send the supervisor to safe, where commands are no longer counted.
LATENCY_STALE_PERIODS = 50.0


def _percentiles(samples_s, scale: float = 1e6) -> dict[str, float]:
    """p50 / p99 / max of ``samples_s`` in the unit of ``scale`` (default microseconds)."""
    arr = np.asarray(samples_s, dtype=np.float64) * scale
    return {'p50': round(float(np.percentile(arr, 50)), 2),
            'p99': round(float(np.percentile(arr, 99)), 2),
            'max': round(float(arr.max()), 2), 'n': int(arr.size)}


def _timed(fn, repeats: int) -> list[float]:
    for _ in range(200):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return samples


def bench_inference(repeats: int = 5000) -> dict:
    model = testing.mlp_model(seed=0)
    runner = PolicyRunner(model.SerializeToString(), PolicyContract())
    runner.obs[:] = np.random.default_rng(0).standard_normal((1, OBS_DIM))
    assert runner.run() is InferenceStatus.OK
    bound = _timed(runner.run, repeats)
    obs = runner.obs.copy()
    plain = _timed(lambda: runner.session.run(['actions'], {'obs': obs}), repeats)
    return {'runner_us': _percentiles(bound), 'session_run_us': _percentiles(plain),
            'shipped': bench_shipped(repeats)}


def bench_shipped(repeats: int) -> dict:
    """The shipped (or ``HEXAPOD_BENCH_MODEL``) file through ``PolicyRunner.run``."""
    import onnx

    from hexapod_policy.config import default_model_path
    from hexapod_rtmg.params import RtmgParams

    path = os.environ.get('HEXAPOD_BENCH_MODEL') or default_model_path()
    if not os.path.isfile(path):
        return {'file': path, 'missing': True}
    model = onnx.load(path)
    meta = {p.key: p.value for p in model.metadata_props}
    runner = PolicyRunner(path, PolicyContract.build(gait_period=RtmgParams().gait_period))
    runner.obs[:] = np.random.default_rng(1).standard_normal((1, OBS_DIM))
    assert runner.run() is InferenceStatus.OK
    return {'file': path, 'command_map': 'training.command_map' in meta,
            'graph_nodes': len(model.graph.node),
            'runner_us': _percentiles(_timed(runner.run, repeats))}


def bench_observation(repeats: int = 5000) -> dict:
    def inputs(num: int) -> dict:
        rng = np.random.default_rng(num)
        quat = rng.standard_normal((num, 4))
        return dict(ang_vel=rng.standard_normal((num, 3)),
                    quat=quat / np.linalg.norm(quat, axis=1, keepdims=True),
                    command=rng.standard_normal((num, 3)),
                    joint_pos=rng.standard_normal((num, NUM_JOINTS)),
                    joint_vel=rng.standard_normal((num, NUM_JOINTS)),
                    prev_torque=rng.standard_normal((num, NUM_JOINTS)),
                    phase=rng.uniform(0, 1, num))

    one, out_one = inputs(1), np.zeros((1, OBS_DIM), np.float32)
    batch, out_batch = inputs(4096), np.zeros((4096, OBS_DIM), np.float32)
    single = _timed(lambda: build_observation(**one, out=out_one), repeats)
    many = _timed(lambda: build_observation(**batch, out=out_batch), 200)
    return {'single_us': _percentiles(single), 'batch4096_ms': _percentiles(many, 1e3)}


class _Stamper:
    """Strictly increasing header stamps from a node's clock, as the driver stamps."""

    def __init__(self, node) -> None:
        self._node = node
        self._last_ns = -1

    def stamp(self, msg) -> int:
        """Stamp ``msg.header`` with the node clock (at least 1 ns after the last one)."""
        from builtin_interfaces.msg import Time
        ns = max(self._node.get_clock().now().nanoseconds, self._last_ns + 1)
        self._last_ns = ns
        msg.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        return ns


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _sensor_messages(q: np.ndarray):
    from sensor_msgs.msg import Imu, JointState
    js = JointState()
    js.name = list(JOINT_NAMES)
    js.position = [float(v) for v in q]
    js.velocity = [0.0] * NUM_JOINTS
    imu = Imu()
    imu.orientation.w = 1.0
    return js, imu


def bench_latency(model_path: str, trigger: str, seconds: float) -> dict:
    """In-process policy node + sensor node over DDS (wall time, 50 Hz sensors)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState
    from std_srvs.srv import Trigger

    from hexapod_policy.policy_node import PolicyNode

    rclpy.init()
    policy = PolicyNode(parameter_overrides=[
        Parameter('model_path', value=model_path), Parameter('autostart', value=True),
        Parameter('loop_trigger', value=trigger),
        Parameter('stale_periods', value=LATENCY_STALE_PERIODS)])
    bench = Node('bench_policy_sensors')
    js_pub = bench.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
    imu_pub = bench.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    js, imu = _sensor_messages(DEFAULT_JOINT_POS)
    stamper = _Stamper(bench)
    sent: dict[int, float] = {}  # joint_states stamp (ns) -> perf_counter at publication
    # Per active command, in arrival order: (answered a sample, round trip, node figure).
    commands: list[tuple[bool, float, float]] = []

    def on_command(msg: JointState) -> None:
        now = time.perf_counter()
        if policy.supervisor.state.value == 'active' and sent:
            sent_at = sent.get(_stamp_ns(msg))
            commands.append((sent_at is not None,
                             math.nan if sent_at is None else now - sent_at,
                             policy.last_latency_s))

    def publish() -> None:
        stamper.stamp(imu)
        imu_pub.publish(imu)
        ns = stamper.stamp(js)
        sent[ns] = time.perf_counter()
        js_pub.publish(js)

    # Should the supervisor still go safe (a stall longer than LATENCY_STALE_PERIODS), the
    # bench enables the node again, as an operator would, and counts it.
    enable = bench.create_client(Trigger, f'{policy.get_fully_qualified_name()}/enable')
    enables: list[bool] = []
    pending: list = []

    def re_enable() -> None:
        if pending and not pending[0].done():
            return
        pending.clear()
        if policy.supervisor.state.value == 'safe' and enable.service_is_ready():
            future = enable.call_async(Trigger.Request())
            future.add_done_callback(lambda f: enables.append(bool(f.result().success)))
            pending.append(future)

    bench.create_subscription(JointState, 'joint_effort_cmd', on_command,
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    bench.create_timer(0.02, publish)
    bench.create_timer(0.25, re_enable)
    executor = SingleThreadedExecutor()
    executor.add_node(policy)
    executor.add_node(bench)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    time.sleep(seconds)
    executor.shutdown(timeout_sec=5.0)
    thread.join(timeout=5.0)
    policy.destroy_node()
    bench.destroy_node()
    rclpy.try_shutdown()
    warm = commands[25:]  # drop discovery and the first half second
    answered = [c for c in warm if c[0]]
    share = len(answered) / max(len(warm), 1)
    figures = {'commands': len(warm), 'sample_answered': len(answered),
               'sample_answered_share': round(share, 4), 're_enabled': sum(enables)}
    if not warm:
        raise RuntimeError(f'loop_trigger {trigger}: the node was active for no more than 25 '
                           f'commands in {seconds:g} s (re-enabled {sum(enables)} times)')
    if trigger == 'timer':
        figures['arrival_to_publish_us'] = _percentiles([c[2] for c in warm])
        return figures
    if share < MIN_SAMPLE_ANSWERED:
        raise RuntimeError(
            f'loop_trigger joint_states: only {len(answered)} of {len(warm)} active commands '
            f'answered a sample (carry its stamp); the rest were stepped by the watchdog '
            f'timer, so this would measure the timer path, not the sample-triggered one')
    # The sample-triggered path only; a watchdog step answers no particular message.
    figures['arrival_to_publish_us'] = _percentiles([c[2] for c in answered])
    figures['bench_round_trip_us'] = _percentiles([c[1] for c in answered])
    return figures


def bench_jitter(model_path: str, seconds: float, load: bool, realtime: str = '') -> dict:
    """Command-stamp period of the installed node on wall time, as its own process
    (``realtime``: its ``HEXAPOD_REALTIME``, as robot.yaml gives it)."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState

    exe = os.path.join(get_package_prefix('hexapod_policy'), 'lib', 'hexapod_policy',
                       'policy_node')
    busy = (subprocess.Popen([sys.executable, '-c', 'while True: pass']) if load else None)
    env = {**os.environ, 'HEXAPOD_REALTIME': realtime}
    node_proc = subprocess.Popen([exe, '--ros-args', '-p', f'model_path:={model_path}',
                                  '-p', 'autostart:=true'], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    bench = Node('bench_policy_jitter')
    js_pub = bench.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
    imu_pub = bench.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    js, imu = _sensor_messages(DEFAULT_JOINT_POS)
    stamper = _Stamper(bench)
    stamps: list[float] = []

    def publish() -> None:
        stamper.stamp(js)
        js_pub.publish(js)
        stamper.stamp(imu)
        imu_pub.publish(imu)

    bench.create_subscription(
        JointState, 'joint_effort_cmd',
        lambda m: stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9),
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    bench.create_timer(0.01, publish)
    executor = SingleThreadedExecutor()
    executor.add_node(bench)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60.0
    while len(stamps) < 50 and time.monotonic() < deadline:
        time.sleep(0.1)
    first = len(stamps)
    cpu_start = cpu_times()
    time.sleep(seconds)
    window = np.array(stamps[first:])
    node_proc.send_signal(signal.SIGINT)
    node_proc.wait(timeout=30)
    if busy is not None:
        busy.kill()
        busy.wait()
    executor.shutdown(timeout_sec=5.0)
    thread.join(timeout=5.0)
    bench.destroy_node()
    rclpy.try_shutdown()
    periods = np.diff(window)
    jitter = np.abs(periods - 0.02)
    return {'period_mean_ms': round(float(periods.mean() * 1e3), 4),
            'jitter_abs_ms': _percentiles(jitter, 1e3),
            'periods_over_25ms': int(np.sum(periods > 0.025)),
            'periods_over_30ms': int(np.sum(periods > 0.03)),
            'periods': int(periods.size), 'realtime': realtime or 'off',
            'steal_share': steal_share(cpu_start)}


def main(out_dir: pathlib.Path) -> dict:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    latency_s = float(os.environ.get('HEXAPOD_BENCH_LATENCY_S', '10'))
    jitter_s = float(os.environ.get('HEXAPOD_BENCH_JITTER_S', '60'))
    figures: dict = {'inference': bench_inference(), 'observation': bench_observation()}
    with tempfile.TemporaryDirectory() as tmp:
        path = testing.save_model(testing.mlp_model(seed=0), pathlib.Path(tmp) / 'mlp.onnx')
        figures['latency'] = {trigger: bench_latency(path, trigger, latency_s)
                              for trigger in ('timer', 'joint_states')}
        conditions = {
            'idle': {'load': False},
            'other_core_loaded': {'load': True},
            # robot.yaml's policy_node settings, on this machine's last CPU.
            'other_core_loaded_realtime': {
                'load': True,
                'realtime': f'priority=80,cpus={max(os.sched_getaffinity(0))},lock_memory=1,'
                            f'gc=freeze'}}
        wanted = os.environ.get('HEXAPOD_BENCH_JITTER_CONDITIONS', ','.join(conditions))
        figures['jitter'] = {name: bench_jitter(path, jitter_s, **conditions[name])
                             for name in wanted.split(',') if name}
    figures['config'] = {'latency_s': latency_s, 'jitter_s': jitter_s, 'cpus': os.cpu_count(),
                         'latency_stale_periods': LATENCY_STALE_PERIODS}
    rows = [
        ('inference, PolicyRunner.run (us)', figures['inference']['runner_us']),
        ('inference, session.run (us)', figures['inference']['session_run_us']),
        *([('inference, shipped file (us)', figures['inference']['shipped']['runner_us'])]
          if 'runner_us' in figures['inference']['shipped'] else []),
        ('observation, 1 robot (us)', figures['observation']['single_us']),
        ('observation, 4096 robots (ms)', figures['observation']['batch4096_ms']),
    ]
    for trigger, lat in figures['latency'].items():
        LOG.info('loop_trigger %s: %d of %d active commands answered a sample (node '
                 're-enabled %d times)', trigger, lat['sample_answered'], lat['commands'],
                 lat['re_enabled'])
        rows.append((f'joint_states -> command, {trigger} (us)', lat['arrival_to_publish_us']))
        if 'bench_round_trip_us' in lat:
            rows.append((f'bench round trip, {trigger} (us)', lat['bench_round_trip_us']))
    for cond, jit in figures['jitter'].items():
        rows.append((f'|period - 20 ms|, {cond} (ms)', jit['jitter_abs_ms']))
    LOG.info('%-42s %10s %10s %10s %6s', 'figure', 'p50', 'p99', 'max', 'n')
    for name, p in rows:
        LOG.info('%-42s %10.2f %10.2f %10.2f %6d', name, p['p50'], p['p99'], p['max'], p['n'])
    return figures


if __name__ == '__main__':
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    LOG.info('%s', json.dumps(main(pathlib.Path('out/bench')), indent=2))
