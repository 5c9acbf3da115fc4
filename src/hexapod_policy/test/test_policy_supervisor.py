"""The safety state machine with explicit timestamps (no sleeping, no ROS)."""

from __future__ import annotations

import math

import pytest

from hexapod_description.safety import SafetyState
from hexapod_policy.supervisor import Input, Output, Supervisor, SupervisorConfig, Transition

UPRIGHT = -1.0
DT = 0.02


def fresh(sup: Supervisor, now: float) -> None:
    for name in (Input.JOINT_STATES, Input.IMU):
        sup.note_input(name, now)


def active(autostart: bool = True, **config) -> Supervisor:
    sup = Supervisor(SupervisorConfig(autostart=autostart, **config), now=0.0)
    fresh(sup, 0.0)
    assert sup.update(0.0, UPRIGHT) == Transition(0.0, SafetyState.STANDBY, SafetyState.ACTIVE,
                                                  'autostart: inputs fresh')
    return sup


def test_starts_in_standby_with_no_torque():
    sup = Supervisor(SupervisorConfig(), now=5.0)
    assert sup.state is SafetyState.STANDBY and sup.reason == 'start-up'
    assert sup.output(5.0) is Output.OFF
    fresh(sup, 5.0)
    assert sup.update(5.0, UPRIGHT) is None  # no autostart
    assert sup.state is SafetyState.STANDBY


def test_autostart_waits_for_both_sensors_and_an_upright_robot():
    sup = Supervisor(SupervisorConfig(autostart=True))
    sup.note_input(Input.JOINT_STATES, 0.0)
    assert sup.update(0.0, UPRIGHT) is None and sup.problem(0.0, UPRIGHT) == (
        'imu/data never received')
    sup.note_input(Input.IMU, 0.01)
    assert sup.update(0.01, 0.0) is None  # lying on its side
    assert sup.update(0.02, UPRIGHT).target is SafetyState.ACTIVE
    assert sup.output(0.02) is Output.POLICY


def test_autostart_waits_until_the_inputs_have_been_steady():
    """A gap while the graph starts restarts the wait instead of tripping an active policy."""
    sup = Supervisor(SupervisorConfig(autostart=True, autostart_steady_s=1.0))
    t = 0.0
    for _ in range(30):  # 0.6 s of samples, then a 0.3 s stall of the starting graph
        t += DT
        fresh(sup, t)
        assert sup.update(t, UPRIGHT) is None
    t += 0.3
    assert sup.update(t, UPRIGHT) is None and sup.state is SafetyState.STANDBY
    resumed = t + DT
    while sup.state is SafetyState.STANDBY:
        t += DT
        fresh(sup, t)
        transition = sup.update(t, UPRIGHT)
        assert t <= resumed + 1.0 + 1e-9
    assert transition.target is SafetyState.ACTIVE and t == pytest.approx(resumed + 1.0)
    assert transition.reason == 'autostart: inputs fresh for 1.00 s'


@pytest.mark.parametrize('stale', [Input.JOINT_STATES, Input.IMU])
def test_a_sensor_older_than_three_periods_is_stale(stale):
    sup = active()
    other = Input.IMU if stale is Input.JOINT_STATES else Input.JOINT_STATES
    for k in range(1, 4):  # the other input keeps coming
        sup.note_input(other, k * DT)
        assert sup.update(k * DT, UPRIGHT) is None  # exactly 3 periods old: still fresh
    sup.note_input(other, 3 * DT + 0.001)
    transition = sup.update(3 * DT + 0.001, UPRIGHT)
    assert transition.target is SafetyState.SAFE and transition.source is SafetyState.ACTIVE
    assert transition.reason == f'{stale.value} stale: age 0.0610 s > 0.0600 s'
    assert sup.output(3 * DT + 0.001) is Output.DAMPING


def test_stale_periods_is_configurable():
    sup = active(stale_periods=5.0)
    assert sup.update(5 * DT, UPRIGHT) is None
    assert sup.update(5 * DT + 0.001, UPRIGHT).target is SafetyState.SAFE


def test_a_fall_goes_safe():
    sup = active(fall_gravity_z=-0.5)
    fresh(sup, 0.02)
    assert sup.update(0.02, -0.51) is None
    transition = sup.update(0.02, -0.49)
    assert transition.reason == 'fall: projected gravity z -0.490 > -0.500'


def test_a_stale_command_is_zero_not_safe():
    sup = active(cmd_timeout=0.5)
    assert not sup.command_fresh(0.0)  # never received
    sup.note_input(Input.CMD_VEL, 1.0)
    assert sup.command_fresh(1.5) and not sup.command_fresh(1.501)
    fresh(sup, 1.501)
    assert sup.update(1.501, UPRIGHT) is None and sup.state is SafetyState.ACTIVE


def test_damping_lasts_the_configured_time_then_torque_off():
    sup = active(safe_damping_time=0.5)
    sup.stop(1.0)
    assert sup.output(1.0) is Output.DAMPING and sup.output(1.499) is Output.DAMPING
    assert sup.output(1.5) is Output.OFF and sup.state is SafetyState.SAFE


def test_policy_fault_only_from_active():
    sup = Supervisor(SupervisorConfig())
    assert sup.policy_fault(0.0, 'non-finite policy output') is None
    assert sup.state is SafetyState.STANDBY
    sup = active()
    assert sup.policy_fault(0.1, 'non-finite policy output').target is SafetyState.SAFE
    assert sup.reason == 'non-finite policy output'


def test_hardware_error_and_stop_from_any_state():
    sup = Supervisor(SupervisorConfig(autostart=True))
    assert sup.hardware_error(0.0, 'driver_node: overload').reason == (
        'hardware error: driver_node: overload')
    fresh(sup, 0.1)
    assert sup.update(0.1, UPRIGHT) is None  # autostart never leaves safe
    assert sup.stop(0.2) is None  # already safe: reason kept
    assert sup.reason == 'hardware error: driver_node: overload'
    sup = active()
    assert sup.stop(0.1, 'stop service called').source is SafetyState.ACTIVE


def test_leaving_safe_takes_an_enable_that_checks_the_inputs():
    sup = active()
    sup.stop(0.1)
    ok, why = sup.enable(0.2, UPRIGHT)  # inputs from t=0 are 0.2 s old
    assert not ok and why == 'enable refused in safe: joint_states stale: age 0.2000 s > 0.0600 s'
    fresh(sup, 0.2)
    ok, why = sup.enable(0.2, 0.5)
    assert not ok and why.startswith('enable refused in safe: fall')
    ok, why = sup.enable(0.2, UPRIGHT)
    assert ok and why == 'enable requested (from safe)' and sup.state is SafetyState.ACTIVE
    assert sup.enable(0.21, UPRIGHT) == (True, 'already active')


def test_enable_refuses_without_orientation():
    sup = Supervisor(SupervisorConfig())
    fresh(sup, 0.0)
    assert sup.enable(0.0, None) == (False, 'enable refused in standby: no valid orientation '
                                            'for the fall check')
    assert sup.enable(0.0, math.nan)[0] is False


def test_every_transition_is_recorded_with_a_reason():
    sup = active()
    sup.stop(0.5)
    fresh(sup, 0.6)
    sup.enable(0.6, UPRIGHT)
    assert [(t.source, t.target) for t in sup.history] == [
        (SafetyState.STANDBY, SafetyState.ACTIVE), (SafetyState.ACTIVE, SafetyState.SAFE),
        (SafetyState.SAFE, SafetyState.ACTIVE)]
    assert all(t.reason for t in sup.history)
    assert sup.since == 0.6 and sup.input_age(Input.IMU, 1.0) == pytest.approx(0.4)
    assert sup.input_age(Input.CMD_VEL, 1.0) == math.inf


def test_a_clock_jumping_back_forgets_inputs_and_goes_safe():
    sup = active()
    fresh(sup, 10.0)
    transition = sup.clock_jumped_back(0.5)
    assert transition.target is SafetyState.SAFE and transition.reason == 'clock jumped back'
    assert sup.input_age(Input.JOINT_STATES, 0.5) == math.inf
    assert sup.output(0.5) is Output.DAMPING
    assert not sup.enable(0.5, UPRIGHT)[0]


@pytest.mark.parametrize('field, value', [('control_period', 0.0), ('stale_periods', 0.5),
                                          ('cmd_timeout', -1.0), ('fall_gravity_z', 1.5),
                                          ('safe_damping_time', -0.1),
                                          ('control_period', math.nan)])
def test_config_validation(field, value):
    with pytest.raises(ValueError):
        SupervisorConfig(**{field: value})
