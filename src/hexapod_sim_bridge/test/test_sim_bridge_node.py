"""The sim bridge node over real rclpy/DDS: topics, QoS, frames, lockstep, rejection, services."""

import math
import re
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from sim_bridge_harness import COMMAND_QOS, stamp_s
from hexapod_description.constants import (DEFAULT_JOINT_POS, HOME_TORSO_HEIGHT, JOINT_INDEX,
                                           JOINT_NAMES, NUM_JOINTS)
from hexapod_description.diagnostics import values_of
from hexapod_description.params import ParameterError
from hexapod_description.ros_spin import StartupError
from hexapod_sim_bridge.sim_bridge_node import PARAMETERS
from hexapod_sim_bridge.sim_core import ControlState

NOISE_FREE = {p.name: type(p.default)(0) for p in PARAMETERS.params
              if p.name.startswith('sensors.') and p.name != 'sensors.seed'}
#: Lockstep that only steps on commands within a test's lifetime.
LOCKSTEP = dict(mode='lockstep', lockstep_timeout=600.0, diagnostics_period=0.1)


def effort_msg(values, names=JOINT_NAMES) -> JointState:
    msg = JointState()
    msg.name = list(names)
    msg.effort = [float(v) for v in values]
    return msg


def position_msg(values) -> JointState:
    msg = JointState()
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in values]
    return msg


def latest_status(ros) -> DiagnosticStatus:
    return ros.received['/diagnostics'][-1]


def status_values(status: DiagnosticStatus) -> dict:
    return values_of(status)


def test_realtime_publishes_like_driver_and_imu_nodes(ros):
    bridge = ros.bridge(mode='realtime', diagnostics_period=0.2)
    ros.spin_until(lambda: all(len(ros.received[t]) >= 5 for t in
                               ('joint_states', 'imu/data', 'sim/odom'))
                   and ros.received['/diagnostics'])
    js = ros.received['joint_states'][-1]
    assert list(js.name) == list(JOINT_NAMES)
    assert len(js.position) == len(js.velocity) == len(js.effort) == NUM_JOINTS
    np.testing.assert_allclose(js.position, DEFAULT_JOINT_POS, atol=0.05)  # rad, home pose
    assert np.max(np.abs(js.effort)) < 3.8  # N m, holding the standing robot

    imu = ros.received['imu/data'][-1]
    assert imu.header.frame_id == 'imu_link'
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.3)  # m/s^2, +g up
    assert abs(imu.orientation.w) > 0.99
    declared = PARAMETERS.defaults()
    for cov, name in ((imu.orientation_covariance, 'imu_orientation_covariance'),
                      (imu.angular_velocity_covariance, 'imu_angular_velocity_covariance'),
                      (imu.linear_acceleration_covariance,
                       'imu_linear_acceleration_covariance')):
        assert list(cov) == declared[name]
        assert cov[0] > 0.0  # REP-145: given, not "unknown" (-1)

    odom = ros.received['sim/odom'][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert odom.pose.pose.position.z == pytest.approx(HOME_TORSO_HEIGHT, abs=0.02)

    stamps = [stamp_s(m) for m in ros.received['joint_states']]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # wall-clock stamps advance
    assert not ros.received['/clock']  # realtime: no sim clock
    assert status_values(latest_status(ros))['mode'] == 'realtime'

    for topic in ('joint_states', 'imu/data'):
        (info,) = ros.probe.get_publishers_info_by_topic(topic)
        assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert info.qos_profile.durability == DurabilityPolicy.VOLATILE
    for topic in ('joint_effort_cmd', 'joint_position_cmd'):
        (info,) = ros.probe.get_subscriptions_info_by_topic(topic)
        assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert bridge.core.steps > 0


def test_realtime_with_use_sim_time_is_the_graph_clock(ros):
    ros.bridge(mode='realtime', use_sim_time=True)
    ros.spin_until(lambda: len(ros.received['/clock']) >= 3
                   and len(ros.received['joint_states']) >= 3)
    for msg in ros.received['joint_states'] + ros.received['/clock']:
        k = stamp_s(msg) / 0.02
        assert k == pytest.approx(round(k), abs=1e-6)  # sim time, a whole number of periods
    assert stamp_s(ros.received['/clock'][-1]) < 1e6  # not the wall clock


def test_noise_free_readings_match_the_simulation_exactly(ros):
    bridge = ros.bridge(**LOCKSTEP, **NOISE_FREE)
    ros.wait_for_commands_matched()
    ros.effort_pub.publish(effort_msg(np.zeros(NUM_JOINTS)))
    ros.spin_until(lambda: any(stamp_s(m) > 0 for m in ros.received['joint_states']))
    js = [m for m in ros.received['joint_states'] if stamp_s(m) > 0][-1]
    reading = bridge.core.joint_reading()
    np.testing.assert_array_equal(js.position, reading.position)
    np.testing.assert_array_equal(js.velocity, reading.velocity)
    for name in ('lf_base', 'rm_shoulder', 'rr_elbow'):
        adr = bridge.core.model.joint(name).qposadr[0]
        assert js.position[JOINT_INDEX[name]] == bridge.core.data.qpos[adr]


def test_lockstep_advances_one_period_per_command_and_publishes_clock(ros):
    bridge = ros.bridge(**LOCKSTEP)
    ros.wait_for_commands_matched()
    commands = 25
    for k in range(1, commands + 1):
        ros.effort_pub.publish(effort_msg(np.zeros(NUM_JOINTS)))
        ros.spin_until(lambda: bridge.core.steps == k
                       and any(stamp_s(c) == pytest.approx(0.02 * k)
                               for c in ros.received['/clock']))
    assert bridge.core.steps == commands
    assert bridge.counts['lockstep_timeouts'] == 0
    clocks = sorted(stamp_s(c) for c in ros.received['/clock'] if stamp_s(c) > 0)
    np.testing.assert_allclose(clocks, 0.02 * np.arange(1, commands + 1), atol=1e-9)
    ros.spin_until(lambda: any(stamp_s(m) == pytest.approx(0.02 * commands)
                               for m in ros.received['joint_states']))
    for m in ros.received['joint_states'] + ros.received['imu/data']:
        k = stamp_s(m) / 0.02
        assert k == pytest.approx(round(k), abs=1e-6)  # stamped with sim time


def test_lockstep_timeout_advances_a_sim_without_controller(ros):
    bridge = ros.bridge(mode='lockstep', lockstep_timeout=0.02)
    ros.spin_until(lambda: bridge.core.steps >= 5)
    assert bridge.counts['lockstep_timeouts'] == bridge.core.steps
    assert bridge.core.state is ControlState.HOLD


@pytest.mark.parametrize('make_bad', [
    lambda: effort_msg(np.zeros(NUM_JOINTS), names=JOINT_NAMES[:-1] + ('lf_knee',)),
    lambda: effort_msg([math.nan] + [0.0] * (NUM_JOINTS - 1)),
    lambda: effort_msg(np.zeros(NUM_JOINTS - 2)),
], ids=['unknown_joint', 'non_finite', 'length_mismatch'])
def test_malformed_effort_is_rejected_counted_and_not_applied(ros, make_bad):
    bridge = ros.bridge(**LOCKSTEP)
    ros.wait_for_commands_matched()
    bad = make_bad()
    bad.effort = [3.0 if math.isfinite(v) else v for v in bad.effort]
    ros.effort_pub.publish(bad)
    ros.spin_until(lambda: bridge.counts['rejected_effort'] == 1)
    assert bridge.core.state is ControlState.HOLD  # nothing applied
    assert bridge.core.steps == 0
    assert bridge.last_reject.startswith('joint_effort_cmd')
    ros.spin_until(lambda: ros.received['/diagnostics']
                   and status_values(latest_status(ros))['rejected_effort'] == '1')
    assert latest_status(ros).level == DiagnosticStatus.WARN
    ros.effort_pub.publish(effort_msg(np.zeros(NUM_JOINTS)))  # the sim keeps running
    ros.spin_until(lambda: bridge.core.steps == 1)
    assert bridge.core.state is ControlState.EFFORT


def test_malformed_position_is_rejected_and_a_good_one_applied(ros):
    bridge = ros.bridge(**LOCKSTEP)
    ros.wait_for_commands_matched()
    bad = position_msg(DEFAULT_JOINT_POS)
    bad.velocity = [0.0] * 4
    ros.position_pub.publish(bad)
    ros.spin_until(lambda: bridge.counts['rejected_position'] == 1)
    assert bridge.counts['rejected_length_mismatch'] == 1
    target = DEFAULT_JOINT_POS.copy()
    target[JOINT_INDEX['lf_base']] = 0.4
    for k in range(1, 31):
        ros.position_pub.publish(position_msg(target))
        ros.spin_until(lambda: bridge.core.steps == k)
    assert bridge.core.state is ControlState.POSITION
    assert bridge.core.joint_reading().position[JOINT_INDEX['lf_base']] == pytest.approx(
        0.4, abs=0.05)


def test_reset_service_returns_the_robot_home(ros):
    bridge = ros.bridge(**LOCKSTEP, **NOISE_FREE)
    ros.wait_for_commands_matched()
    target = DEFAULT_JOINT_POS.copy()
    target[JOINT_INDEX['lf_base']] = 0.5
    for k in range(1, 21):
        ros.position_pub.publish(position_msg(target))
        ros.spin_until(lambda: bridge.core.steps == k)
    assert bridge.core.joint_reading().position[JOINT_INDEX['lf_base']] > 0.3
    t_before = bridge.core.time
    ros.received['joint_states'].clear()
    client = ros.probe.create_client(Trigger, 'sim_bridge/reset')
    response = ros.call(client, Trigger.Request())
    assert response.success
    ros.spin_until(lambda: ros.received['joint_states'])
    js = ros.received['joint_states'][-1]
    np.testing.assert_allclose(js.position, DEFAULT_JOINT_POS, atol=1e-6)
    assert stamp_s(js) == pytest.approx(t_before)  # sim time does not run backwards
    assert bridge.core.state is ControlState.HOLD


def test_pause_service_freezes_lockstep_stepping(ros):
    bridge = ros.bridge(**LOCKSTEP)
    ros.wait_for_commands_matched()
    client = ros.probe.create_client(SetBool, 'sim_bridge/pause')
    assert ros.call(client, SetBool.Request(data=True)).message == 'paused'
    ros.effort_pub.publish(effort_msg(np.zeros(NUM_JOINTS)))
    ros.spin_until(lambda: bridge.counts['accepted_effort'] == 1)
    assert bridge.core.steps == 0  # accepted and held, but no time passes
    ros.spin_until(lambda: ros.received['/diagnostics']
                   and 'paused' in latest_status(ros).message)
    assert ros.call(client, SetBool.Request(data=False)).message == 'running'
    ros.effort_pub.publish(effort_msg(np.zeros(NUM_JOINTS)))
    ros.spin_until(lambda: bridge.core.steps == 1)


def test_pause_service_freezes_the_realtime_timer(ros):
    bridge = ros.bridge(mode='realtime')
    client = ros.probe.create_client(SetBool, 'sim_bridge/pause')
    ros.spin_until(lambda: bridge.core.steps >= 3)
    ros.call(client, SetBool.Request(data=True))
    frozen = bridge.core.steps
    ros.spin_for(0.3)  # ~15 timer periods: none may step
    assert bridge.core.steps == frozen
    ros.call(client, SetBool.Request(data=False))
    ros.spin_until(lambda: bridge.core.steps > frozen)


def test_a_held_up_realtime_loop_is_measured_but_a_pause_is_not(ros):
    """A stall of the real-time loop (here: nobody spins the executor for 0.3 s) shows as
    a tick gap in the diagnostics; a pause on request is not a stall."""
    bridge = ros.bridge(mode='realtime', diagnostics_period=0.1)
    ros.spin_until(lambda: bridge.core.steps >= 3)
    assert bridge.tick_gaps.count == 0
    time.sleep(0.3)
    ros.spin_until(lambda: bridge.tick_gaps.count >= 1)
    assert bridge.tick_gaps.max_s >= 0.29
    ros.spin_until(lambda: ros.received['/diagnostics'] and float(
        status_values(latest_status(ros))['tick_gap_max_ms']) >= 290)
    assert 'gen2' in status_values(latest_status(ros))['gc_pauses']
    # A step that waits 60 ms inside the physics (asleep: no CPU) is split as such.
    step = bridge.core.step_control_period

    def waiting_step() -> None:
        bridge.core.step_control_period = step
        time.sleep(0.06)
        step()
    bridge.core.step_control_period = waiting_step
    ros.spin_until(lambda: bridge.slow_steps.recent()
                   and bridge.slow_steps.recent()[-1].detail[0] >= 0.06)
    split = bridge.slow_steps.recent()[-1].detail
    physics, physics_cpu = split[:2]
    assert len(split) == 7  # and the three publishes
    assert physics_cpu < physics - 0.05
    stepped = bridge.core.steps  # the tick after it closes its gap
    ros.spin_until(lambda: bridge.core.steps >= stepped + 3)
    counted = bridge.tick_gaps.count
    client = ros.probe.create_client(SetBool, 'sim_bridge/pause')
    ros.call(client, SetBool.Request(data=True))
    ros.spin_for(0.3)
    ros.call(client, SetBool.Request(data=False))
    stepped = bridge.core.steps
    ros.spin_until(lambda: bridge.core.steps >= stepped + 5)
    assert bridge.tick_gaps.count == counted


def test_watchdog_trips_to_damping_in_lockstep_timeouts(ros):
    bridge = ros.bridge(mode='lockstep', lockstep_timeout=0.01, command_timeout_periods=2,
                        damping_periods=3, diagnostics_period=0.1)
    ros.wait_for_commands_matched()
    ros.effort_pub.publish(effort_msg(np.full(NUM_JOINTS, 0.2)))
    ros.spin_until(lambda: bridge.core.state is ControlState.OFF)
    ros.spin_until(lambda: ros.received['/diagnostics']
                   and status_values(latest_status(ros))['control_state'] == 'off')
    assert 'watchdog' in latest_status(ros).message


def test_default_imu_noise_matches_the_published_covariance():
    declared = PARAMETERS.defaults()
    for sensor, name in (('orientation', 'imu_orientation_covariance'),
                         ('gyro', 'imu_angular_velocity_covariance'),
                         ('accel', 'imu_linear_acceleration_covariance')):
        variance = (declared[f'sensors.{sensor}_noise'] ** 2
                    + declared[f'sensors.{sensor}_bias'] ** 2)
        assert variance == pytest.approx(declared[name][0], rel=1e-6), sensor


def out_of_range(name: str) -> str:
    """What a value outside a declared range is refused with (rclpy checks the range)."""
    return rf'^{re.escape(name)}: Invalid parameter value .* out of range'


# A bound the descriptor's range excludes is refused by rclpy at declare time; an open
# bound (> 0: the range includes 0) and every other rule by the table's own check.
@pytest.mark.parametrize('params, error, match', [
    (dict(mode='fast'), ParameterError, 'mode must be one of'),
    (dict(lockstep_timeout=0.0), ParameterError, r'lockstep_timeout must be > 0'),
    (dict(kp=-5.0), ParameterError, out_of_range('kp')),
    (dict(kp='fifty'), ParameterError, 'kp must be a finite number'),
    (dict(control_period=0.012), ParameterError, 'multiple'),
    (dict(command_timeout_periods=0), ParameterError, out_of_range('command_timeout_periods')),
    (dict(rough_height=0.5), ParameterError, out_of_range('rough_height')),
    (dict(**{'sensors.gyro_noise': -1.0}), ParameterError, out_of_range('sensors.gyro_noise')),
    (dict(**{'physics.motor_strength': 0.0}), ParameterError,
     'physics.motor_strength must be > 0'),
    (dict(**{'physics.base_mass_delta': -100.0}), ParameterError, 'torso without mass'),
    (dict(scene='moon'), StartupError, 'moon'),
    (dict(video_path='/tmp/video.avi'), ParameterError, 'video_path must be'),
    (dict(video_width=8), ParameterError, out_of_range('video_width')),
    (dict(video_fps=0.0), ParameterError, 'video_fps must be > 0'),
    (dict(imu_angular_velocity_covariance=[1.0] * 8), ParameterError,
     'imu_angular_velocity_covariance must be 9 finite numbers'),
    (dict(imu_frame_id=''), ParameterError, 'imu_frame_id must not be empty'),
    (dict(base_frame_id=''), ParameterError, 'base_frame_id must not be empty'),
    (dict(imu_orientation_covariance=[1.0, 0.5] + [0.0] * 7), ParameterError,
     'imu_orientation_covariance is not symmetric'),
    (dict(diagnostics_period=-1.0), ParameterError, out_of_range('diagnostics_period')),
])
def test_bad_parameters_are_refused_with_a_clear_error(ros, params, error, match):
    with pytest.raises(error, match=match):
        ros.bridge(**params)


def test_every_parameter_is_declared_read_only_with_its_description_and_range(ros):
    bridge = ros.bridge(**LOCKSTEP)
    for param in PARAMETERS.params:
        desc = bridge.describe_parameter(param.name)
        assert desc.description == param.description, param.name
        assert desc.read_only, param.name
        assert desc.additional_constraints.startswith(param.type_name), param.name
        if param.constraints():
            assert param.constraints() in desc.additional_constraints, param.name
        if param.low is not None and param.element_type is float:
            (interval,) = desc.floating_point_range
            assert interval.from_value == param.low, param.name
        if param.low is not None and param.element_type is int:
            (interval,) = desc.integer_range
            assert interval.from_value == param.low, param.name
    # Every value with a valid range has one: the rest are booleans, the start pose and
    # the added mass (any sign; the model refuses a torso left without mass).
    free = {n for n in PARAMETERS.names if not PARAMETERS[n].constraints()}
    assert free == {'hold_home_until_command', 'torque_speed_envelope',
                    'physics.base_mass_delta', 'physics.start_x', 'physics.start_y',
                    'physics.start_yaw'}


def test_an_int_is_accepted_for_a_float_parameter(ros):
    bridge = ros.bridge(kp=20, **LOCKSTEP)
    assert bridge.config.kp == 20.0 and isinstance(bridge.config.kp, float)


def test_read_only_parameters_refuse_a_change_at_run_time(ros):
    bridge = ros.bridge(**LOCKSTEP)
    (result,) = bridge.set_parameters([Parameter('kp', value=10.0)])
    assert not result.successful
    assert bridge.get_parameter('kp').value == 50.0


def test_diagnostics_name_hardware_and_keys(ros):
    ros.bridge(**LOCKSTEP)
    ros.spin_until(lambda: ros.received['/diagnostics'])
    status = latest_status(ros)
    assert status.name == 'sim_bridge: simulation'
    assert status.hardware_id == 'mujoco:flat'
    values = status_values(status)
    assert values['paused'] == 'false'
    assert values['rejected_push'] == '0'
    assert all(re.fullmatch(r'[a-z][a-z0-9_]*', key) for key in values), values


def test_a_rejected_push_is_counted_in_diagnostics(ros):
    bridge = ros.bridge(**LOCKSTEP)
    push = ros.probe.create_publisher(Vector3, 'sim/push', COMMAND_QOS)
    ros.spin_until(lambda: push.get_subscription_count() > 0)
    push.publish(Vector3(x=math.nan, y=0.0, z=0.0))
    ros.spin_until(lambda: bridge.counts['rejected_push'] == 1)
    ros.spin_until(lambda: ros.received['/diagnostics']
                   and status_values(latest_status(ros))['rejected_push'] == '1')
    assert bridge.core.steps == 0  # a push never steps the simulation
