"""policy_node over real rclpy/DDS, driven in sim time by the lockstep fake robot."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from policy_test_support import (
    CLOCK_NS, CONTROL_NS, PATIENCE_S, quat_from_rpy, wait_for)
from hexapod_description.constants import (
    DEFAULT_JOINT_POS, JOINT_NAMES, NUM_JOINTS, TORQUE_LIMIT)
from hexapod_policy import testing
from hexapod_policy.contract import TrainedFor
from hexapod_policy.observation import (
    OBS_DIM, SLICE_ANG_VEL, SLICE_CLOCK, SLICE_COMMAND, SLICE_GRAVITY,
    SLICE_JOINT_POS, SLICE_JOINT_VEL, SLICE_PREV_TORQUE)
from hexapod_policy.policy_node import PolicyNode
from hexapod_description.safety import SafetyState
from hexapod_policy.supervisor import Input

PERIOD = CONTROL_NS * 1e-9
GYRO = np.array([0.4, -0.8, 1.2])
RPY = (0.2, -0.1, 0.7)
CMD = (0.1, -0.05, 0.2)
Q_OFFSET = np.linspace(-0.3, 0.3, NUM_JOINTS)
QD = np.linspace(-2.0, 2.0, NUM_JOINTS) + 0.05


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz Ry Rx from elementary rotations (independent of the quaternion code)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def set_known_inputs(robot) -> None:
    robot.names = list(reversed(JOINT_NAMES))  # the node must reorder by name
    robot.q = DEFAULT_JOINT_POS + Q_OFFSET
    robot.qd = QD.copy()
    robot.gyro = GYRO.copy()
    robot.quat = quat_from_rpy(*RPY)
    robot.cmd = CMD


def activation_time(node) -> float:
    return [t.time for t in node.supervisor.history if t.target is SafetyState.ACTIVE][-1]


def wait_state(node, state: SafetyState) -> None:
    wait_for(lambda: node.supervisor.state is state, f'state {state.value}')


GROUPS = [list(range(start, min(start + NUM_JOINTS, OBS_DIM)))
          for start in range(0, OBS_DIM, NUM_JOINTS)]


@pytest.mark.parametrize('indices', GROUPS, ids=[f'obs{g[0]}-{g[-1]}' for g in GROUPS])
def test_observation_slices_land_where_the_contract_says(harness, indices):
    """Read the observation back through a slice-copy policy and the torque topic."""
    set_known_inputs(harness.robot)
    node = harness.start_policy(testing.slice_copy_model(indices), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    t_active = activation_time(node)
    harness.robot.advance(0.2)
    (stamp_prev, tau_prev), (stamp, tau) = harness.robot.efforts_after(int(t_active * 1e9))[-2:]
    assert stamp - stamp_prev == CONTROL_NS

    expected = np.full(OBS_DIM, np.nan)
    expected[SLICE_ANG_VEL] = GYRO * 0.25
    expected[SLICE_GRAVITY] = rotation_from_rpy(*RPY).T @ np.array([0.0, 0.0, -1.0])
    expected[SLICE_COMMAND] = np.array(CMD) * (2.0, 2.0, 0.25)
    expected[SLICE_JOINT_POS] = Q_OFFSET
    expected[SLICE_JOINT_VEL] = QD * 0.05
    expected[SLICE_PREV_TORQUE] = tau_prev / 3.8  # previous *published* command
    angle = 2.0 * math.pi * (stamp * 1e-9 - t_active) / node.config.gait_period
    expected[SLICE_CLOCK] = (math.sin(angle), math.cos(angle))
    assert np.allclose(tau[:len(indices)], expected[indices], rtol=1e-5, atol=1e-6), (
        f'obs{indices}: got {tau[:len(indices)]}, expected {expected[indices]}')
    assert np.all(tau[len(indices):] == 0.0)


def test_torques_every_control_period_and_clipped(harness):
    harness.robot.q = DEFAULT_JOINT_POS + Q_OFFSET
    node = harness.start_policy(testing.slice_copy_model(range(9, 27), gain=100.0),
                                autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    harness.robot.advance(0.5)
    commands = harness.robot.efforts_after(int(activation_time(node) * 1e9))
    stamps = np.array([c[0] for c in commands])
    assert len(commands) >= 20
    assert np.all(np.diff(stamps) == CONTROL_NS)  # one command per 20 ms of sim time
    tau = commands[-1][1]
    wanted = np.clip(100.0 * Q_OFFSET, -TORQUE_LIMIT, TORQUE_LIMIT)
    assert np.allclose(tau, wanted, rtol=1e-5)
    assert np.max(np.abs(tau)) == pytest.approx(TORQUE_LIMIT[0])
    assert np.any(np.abs(tau) < TORQUE_LIMIT)  # the small offsets pass unclipped


def test_stale_imu_goes_safe_within_three_periods_then_damps_then_off(harness):
    robot = harness.robot
    robot.qd = np.linspace(-10.0, 10.0, NUM_JOINTS)  # the ends need clipping at Kd 0.5
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True,
                                safe_damping_time=0.2)
    wait_state(node, SafetyState.ACTIVE)
    robot.imu_on = False
    wait_state(node, SafetyState.SAFE)
    transition = node.supervisor.history[-1]
    assert transition.reason.startswith('imu/data stale')
    stale_after = node.supervisor.config.stale_after
    age = transition.time - node.supervisor.last_arrival(Input.IMU)
    assert stale_after < age <= stale_after + PERIOD + 1e-6  # the first step past 3 periods
    since_sent = transition.time - robot.last_imu_ns * 1e-9
    assert since_sent <= stale_after + PERIOD + CLOCK_NS * 1e-9 + 1e-6
    robot.advance(0.4)
    after = robot.efforts_after(int(round(transition.time * 1e9)) - 1)
    damping = np.clip(-0.5 * robot.qd, -TORQUE_LIMIT, TORQUE_LIMIT)
    # Damping for 0.2 s (10 periods), then zeros. A command is stamped with the sample it
    # answers, which may lead the node's clock by one /clock tick, so the switch may show
    # one period either way in the stamps; the order and the values may not vary.
    kinds = ['damping' if np.allclose(tau, damping) else 'off' if np.all(tau == 0.0)
             else 'other' for _, tau in after]
    assert 'other' not in kinds
    switch = kinds.index('off')
    assert set(kinds[:switch]) == {'damping'} and set(kinds[switch:]) == {'off'}
    assert 9 <= switch <= 11 and len(kinds) - switch >= 5


def test_stale_joint_states_go_safe_with_zero_torque(harness):
    robot = harness.robot
    robot.qd = np.full(NUM_JOINTS, 1.0)
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.joint_states_on = False
    wait_state(node, SafetyState.SAFE)
    transition = node.supervisor.history[-1]
    assert transition.reason.startswith('joint_states stale')
    age = transition.time - node.supervisor.last_arrival(Input.JOINT_STATES)
    stale_after = node.supervisor.config.stale_after
    assert stale_after < age <= stale_after + PERIOD + 1e-6
    robot.advance(0.1)
    # Velocities are unknown once joint_states is stale: no damping from old data.
    assert all(np.all(tau == 0.0) for _, tau in robot.efforts_after(int(transition.time * 1e9)))
    response = harness.call('enable')
    assert not response.success and 'joint_states stale' in response.message


def test_nan_policy_goes_safe_and_never_publishes_nan(harness):
    harness.robot.qd = np.full(NUM_JOINTS, 2.0)
    node = harness.start_policy(testing.nan_model(), autostart=True)
    wait_state(node, SafetyState.SAFE)
    transition = node.supervisor.history[-1]
    assert transition.source is SafetyState.ACTIVE
    assert transition.reason.startswith('non-finite policy output')
    harness.robot.advance(0.1)
    efforts = np.array([tau for _, tau in harness.robot.commands])
    assert np.all(np.isfinite(efforts))
    assert np.allclose(harness.robot.latest()[1], -0.5 * 2.0)  # damping


def test_stale_cmd_vel_means_zero_command_not_safe(harness):
    robot = harness.robot
    robot.cmd = (0.1, -0.05, 0.2)
    node = harness.start_policy(testing.slice_copy_model(range(6, 9)), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(0.1)
    assert np.allclose(robot.latest()[1][:3], (0.2, -0.1, 0.05), rtol=1e-5)
    robot.cmd = (5.0, -5.0, 5.0)  # clamped to max_cmd_vel
    robot.advance(0.1)
    clamped = np.array(node.config.max_cmd_vel) * (1.0, -1.0, 1.0)
    assert np.allclose(robot.latest()[1][:3], clamped * (2.0, 2.0, 0.25), rtol=1e-5)
    robot.cmd = None
    robot.advance(0.3)
    assert not np.allclose(robot.latest()[1][:3], 0.0)  # 0.3 s < cmd_timeout
    robot.advance(0.4)
    assert np.all(robot.latest()[1][:3] == 0.0)
    assert node.supervisor.state is SafetyState.ACTIVE


def test_the_command_clamp_and_envelope_come_from_the_models_metadata(harness):
    robot = harness.robot
    trained = TrainedFor(command_limit=(0.15, 0.04, 0.3), stall_torque=3.0,
                         no_load_speed=3.5, torque_speed_envelope=True)
    model = testing.with_metadata(testing.slice_copy_model(range(6, 9)),
                                  trained_for=trained)
    node = harness.start_policy(model, autostart=True)
    assert node.controller.no_load_speed == 3.5
    assert np.allclose(node.controller.stall_torque, 3.0)
    robot.cmd = (5.0, -5.0, 5.0)
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(0.1)
    assert np.allclose(robot.latest()[1][:3], np.array([0.15, -0.04, 0.3]) * (2.0, 2.0, 0.25),
                       rtol=1e-5)


def test_a_model_without_trained_for_metadata_keeps_the_parameters(harness):
    node = harness.start_policy(testing.slice_copy_model([]))
    assert node.trained_for is None
    assert np.allclose(node._cmd_limit, node.config.max_cmd_vel)
    assert node.controller.torque_speed_limit is node.config.torque_speed_limit


def publish_each(node, name: Input, publisher, msgs) -> None:
    """Publish one message at a time (sensor QoS is best effort, depth 5), awaiting each."""
    for msg in msgs:
        count = node.rejected[name]
        publisher.publish(msg)
        wait_for(lambda: node.rejected[name] == count + 1, f'rejection of {msg}')


def test_malformed_inputs_are_rejected_counted_and_lose_nothing(harness):
    robot = harness.robot
    robot.q = DEFAULT_JOINT_POS + Q_OFFSET
    node = harness.start_policy(testing.slice_copy_model(range(9, 27)), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.joint_states_on = False

    def joint_states(**change) -> JointState:
        msg = robot.joint_state_msg()
        for key, value in change.items():
            setattr(msg, key, value)
        return msg

    bad = [
        joint_states(name=['lf_base'] + list(JOINT_NAMES[1:-1]) + ['tail']),
        joint_states(name=[JOINT_NAMES[0]] + list(JOINT_NAMES[:-1])),
        joint_states(velocity=[0.0] * 17),
        joint_states(position=[math.nan] + [0.0] * 17),
        joint_states(effort=[1.0] * 3),
        joint_states(name=list(JOINT_NAMES[:17]), position=[0.0] * 17, velocity=[0.0] * 17),
    ]
    publish_each(node, Input.JOINT_STATES, robot.js_pub, bad)
    robot.advance(0.1)
    # Nothing was applied: the joint-position readback is still the last valid message.
    assert node.supervisor.state is SafetyState.SAFE  # only bad messages -> stale -> safe
    assert 'joint_states stale' in node.supervisor.reason
    assert np.allclose(node._q[0], robot.q)

    imu_bad = [robot.imu_msg() for _ in range(3)]
    imu_bad[0].orientation.w = 2.0
    imu_bad[1].orientation_covariance[0] = -1.0
    imu_bad[2].angular_velocity.x = math.inf
    publish_each(node, Input.IMU, robot.imu_pub, imu_bad)
    assert node.last_rejection == 'imu/data: non-finite orientation or angular velocity'
    robot.cmd = (math.nan, 0.0, 0.0)
    robot.advance(0.1)
    assert node.rejected[Input.CMD_VEL] >= 1 and node.last_rejection.startswith('cmd_vel')
    assert np.all(node._cmd == 0.0)


def test_enable_and_stop_services(harness):
    robot = harness.robot
    robot.q = DEFAULT_JOINT_POS + Q_OFFSET
    node = harness.start_policy(testing.slice_copy_model(range(9, 27)))
    robot.advance(0.2)
    assert node.supervisor.state is SafetyState.STANDBY  # no autostart
    assert node.steps >= 10 and robot.commands == []  # standby commands nothing
    response = harness.call('enable')
    assert response.success and node.supervisor.state is SafetyState.ACTIVE
    robot.advance(0.1)
    assert np.allclose(robot.latest()[1], Q_OFFSET, rtol=1e-5)
    response = harness.call('stop')
    assert response.success and node.supervisor.state is SafetyState.SAFE
    assert node.supervisor.reason == 'stop service called'
    robot.advance(1.2)  # past the damping time: torque off
    assert np.all(robot.latest()[1] == 0.0)
    robot.imu_on = False
    robot.advance(0.1)
    response = harness.call('enable')
    assert not response.success and 'imu/data stale' in response.message
    assert node.supervisor.state is SafetyState.SAFE
    robot.imu_on = True
    robot.advance(0.05)
    assert harness.call('enable').success and node.supervisor.state is SafetyState.ACTIVE


def test_fall_goes_safe_and_enable_is_refused_while_down(harness):
    robot = harness.robot
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.quat = quat_from_rpy(1.4, 0.0, 0.0)  # 80 deg roll
    wait_state(node, SafetyState.SAFE)
    assert node.supervisor.reason.startswith('fall: projected gravity z')
    response = harness.call('enable')
    assert not response.success and 'fall' in response.message


def _status(name: str, level: bytes, hardware_id: str) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.status = [DiagnosticStatus(name=name, level=level, message='overload on id 7',
                                   hardware_id=hardware_id)]
    return msg


def test_hardware_error_goes_safe(harness):
    robot = harness.robot
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    bus = 'dynamixel:/dev/ttyUSB0'
    robot.diag_pub.publish(_status('driver_node: bus', DiagnosticStatus.WARN, bus))
    robot.diag_pub.publish(_status('rtmg_node: gait', DiagnosticStatus.ERROR,
                                   'hexapod:rtmg_node'))
    # The same robot's driver in another namespace (a second robot on the domain).
    robot.diag_pub.publish(_status('other_robot/driver_node: bus', DiagnosticStatus.ERROR,
                                   bus))
    robot.advance(0.1)
    assert node.supervisor.state is SafetyState.ACTIVE  # a warning, software, or not ours
    robot.diag_pub.publish(_status('driver_node: bus', DiagnosticStatus.ERROR, bus))
    wait_state(node, SafetyState.SAFE)
    assert node.supervisor.reason == 'hardware error: driver_node: bus: overload on id 7'


@pytest.mark.parametrize('name, hardware_id', [
    ('left_bus: bus', 'dynamixel:/dev/ttyUSB0'),       # bringup renamed the driver
    ('left_bus: coxa_lf', 'dynamixel:/dev/ttyUSB0#1'),  # one servo's status
    ('imu_front: EBIMU-9DOFV5', 'ebimu:/dev/ttyUSB1'),  # a renamed IMU
])
def test_a_renamed_hardware_node_still_trips_the_policy(harness, name, hardware_id):
    """What a status is comes from its hardware_id, not from the sender's node name."""
    robot = harness.robot
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.diag_pub.publish(_status(name, DiagnosticStatus.ERROR, hardware_id))
    wait_state(node, SafetyState.SAFE)
    assert node.supervisor.reason.startswith(f'hardware error: {name}: ')


def test_diagnostics_report_loop_inputs_and_state(harness):
    robot = harness.robot
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(1.2)

    def ours() -> list[dict[str, str]]:
        return [{kv.key: kv.value for kv in s.values} for m in list(robot.diagnostics)
                for s in m.status if s.name == 'policy_node: policy']

    wait_for(lambda: any(d['state'] == 'active' and d['steps'] != '0' for d in ours()),
             'an active diagnostics message')
    figures = [d for d in ours() if d['state'] == 'active'][-1]
    assert figures['last_transition_reason'] == 'autostart: inputs fresh'
    assert float(figures['loop_period_mean_s']) == pytest.approx(PERIOD, abs=1e-6)
    assert float(figures['age_joint_states_s']) <= 3 * PERIOD
    assert float(figures['inference_max_s']) > 0.0
    assert figures['age_cmd_vel_s'] == 'inf'  # never sent: zero command
    assert figures['rejected_joint_states'] == '0'
    for key in ('age_imu_data_s', 'missed_deadlines', 'model', 'input_latency_max_s',
                'step_time_max_s'):
        assert key in figures


def test_unstamped_joint_states_are_said_on_diagnostics(harness):
    """A driver that leaves header.stamp at zero cannot trigger steps (the watchdog timer
    steps instead, up to 1.5 periods late): the node must say so, not degrade silently."""
    robot = harness.robot
    stamped = robot.joint_state_msg

    def unstamped():
        msg = stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
        return msg

    robot.joint_state_msg = unstamped
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True,
                                loop_trigger='joint_states')
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(1.2)

    def warned():
        return [(s, {kv.key: kv.value for kv in s.values}) for m in list(robot.diagnostics)
                for s in m.status if s.name == 'policy_node: policy'
                and 'zero or repeated stamp' in s.message]

    wait_for(lambda: warned(), 'a diagnostics message about the stamps')
    status, figures = warned()[-1]
    assert status.level == DiagnosticStatus.WARN
    assert int(figures['joint_states_stale_stamps']) > 10
    assert node.supervisor.state is SafetyState.ACTIVE  # still running, on the timer


def test_joint_states_triggered_loop_steps_once_per_period(harness):
    """loop_trigger=joint_states: 100 Hz sensors are decimated to one step per period."""
    robot = harness.robot
    robot.q = DEFAULT_JOINT_POS + Q_OFFSET
    node = harness.start_policy(testing.slice_copy_model(range(9, 27)), autostart=True,
                                loop_trigger='joint_states')
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(1.0)
    commands = robot.efforts_after(int(activation_time(node) * 1e9))
    assert np.median(np.diff([c[0] for c in commands])) == CONTROL_NS
    assert np.allclose(commands[-1][1], Q_OFFSET, rtol=1e-5)
    robot.joint_states_on = False  # the watchdog timer still steps and goes safe
    stopped_ns = robot.sim_ns
    wait_state(node, SafetyState.SAFE)
    assert node.supervisor.reason.startswith('joint_states stale')
    age = node.supervisor.since - node.supervisor.last_arrival(Input.JOINT_STATES)
    assert age <= node.supervisor.config.stale_after + PERIOD + 1e-6
    robot.advance(0.2)
    # Without samples the timer steps: first 1.5 periods after the last sample and one
    # more tick (the first overdue tick only arms the watchdog), so a harness that waits
    # every period may time out twice; then every period, in safe as well (damping, then
    # zeros).
    assert robot.lockstep_timeouts <= 2
    stamps = [c[0] for c in robot.efforts_after(stopped_ns)]
    assert len(stamps) >= 10 and np.diff(stamps).max() <= 2 * CONTROL_NS
    assert np.median(np.diff(stamps)) == CONTROL_NS


def test_a_clock_jumping_back_goes_safe_and_keeps_running(harness):
    robot = harness.robot
    node = harness.start_policy(testing.slice_copy_model([]), autostart=True)
    wait_state(node, SafetyState.ACTIVE)
    robot.advance(0.5)
    robot.jump_to(0)
    wait_state(node, SafetyState.SAFE)
    assert node.supervisor.reason == 'clock jumped back'
    robot.advance(0.2)
    steps = node.steps
    robot.advance(0.2)
    assert node.steps >= steps + 9  # still stepping on the new timeline
    assert harness.call('enable').success


def test_a_stall_of_the_policy_process_is_not_taken_for_stale_sensors(harness):
    """After this process stalls past the stale age, the samples that waited in its
    queues (the bridge's imu/data, then the joint_states that triggers a step) are what
    the next step sees: the executor serves the due watchdog timer first and
    subscriptions in creation order, which once sent a CI run to safe on its own lateness.
    The node is spun here on wall time by hand, so the stall is a plain sleep."""
    robot = harness.robot  # only its publishers: its lockstep loop is not started
    path = testing.save_model(testing.slice_copy_model(range(9, 27)),
                              harness.tmp_path / 'policy.onnx')
    node = PolicyNode(parameter_overrides=[
        Parameter('model_path', value=path), Parameter('autostart', value=True),
        Parameter('loop_trigger', value='joint_states'),
        # 200 ms: this test's own publishing may be descheduled on a loaded machine.
        Parameter('stale_periods', value=10.0)])
    gyros: list[np.ndarray] = []
    step = node.controller.step

    def recording_step(gyro, *args):
        gyros.append(gyro[0].copy())
        return step(gyro, *args)

    node.controller.step = recording_step
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        wait_for(lambda: node.count_publishers('joint_states') >= 1
                 and node.count_publishers('imu/data') >= 1, 'the fake robot')

        def publish_pair(gyro) -> None:
            robot.gyro = np.asarray(gyro, dtype=float)
            robot.sim_ns += CONTROL_NS
            robot.imu_pub.publish(robot.imu_msg())  # the bridge's order: IMU first
            robot.js_pub.publish(robot.joint_state_msg())

        def spin_until_answered() -> None:
            stamp = robot.sim_ns * 1e-9  # the pair's joint_states started a step
            deadline = time.monotonic() + PATIENCE_S
            while node._trigger.last_trigger_stamp != pytest.approx(stamp, abs=1e-9):
                assert time.monotonic() < deadline, 'no step on the joint_states sample'
                executor.spin_once(timeout_sec=0.005)

        for _ in range(25):
            publish_pair((0.0, 0.0, 0.0))
            spin_until_answered()
        assert node.supervisor.state is SafetyState.ACTIVE, node.supervisor.reason
        stale_after = node.supervisor.config.stale_after
        seen = len(gyros)
        publish_pair(GYRO)
        time.sleep(2.5 * stale_after)  # the stall: nothing is spun
        spin_until_answered()
        assert node.supervisor.state is SafetyState.ACTIVE, node.supervisor.reason
        np.testing.assert_allclose(gyros[seen], GYRO)
    finally:
        executor.remove_node(node)
        node.destroy_node()
