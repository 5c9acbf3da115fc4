"""The control cycle and safety state machine, against the emulator, with a manual clock.

Expected raw values are computed here from the e-Manual constants (4.1 N m at 2.3 A,
2.69 mA/LSB, 4096 pulses/rev, 0.229 rpm/LSB), not from the code under test.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from driver_ros_rig import wait_for
from hexapod_description.constants import JOINT_NAMES
from hexapod_description.safety import SafetyState

from hexapod_driver import protocol as p
from hexapod_driver.bus import HEALTH_PARTS, DxlBus
from hexapod_driver.driver_core import CommandError, DriverCore, DriverSettings, SettingsError
from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator
from hexapod_driver.joint_map import parse_joint_map
from hexapod_driver.units import BUILTIN_MODELS, ServoModel

XM430 = BUILTIN_MODELS['XM430-W350']
KT = 4.1 / 2.3  # N m / A, e-Manual stall point at 12 V
LSB_A = 2.69e-3
RAD_PER_PULSE = 2 * math.pi / 4096
RAD_S_PER_LSB = 0.229 * 2 * math.pi / 60
PERIOD = 0.02

#: A joint map with mirrored joints, offsets and one lowered torque limit.
DIRECTION = np.array([1, -1, 1, -1, 1, -1, 1, 1, -1, -1, 1, -1, 1, -1, -1, 1, 1, -1], float)
OFFSET = np.linspace(-0.3, 0.3, 18)
MAP = parse_joint_map({'joints': {
    name: {'id': k + 1, 'direction': int(DIRECTION[k]), 'zero_offset': float(OFFSET[k]),
           **({'torque_limit': 2.0} if name == 'lm_elbow' else {})}
    for k, name in enumerate(JOINT_NAMES)}})
LIMIT = np.array([2.0 if n == 'lm_elbow' else 3.8 for n in JOINT_NAMES])


class Clock:
    """A clock the test advances by hand (bus I/O still runs in real time)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def advance(self, dt: float) -> None:
        self.t += dt


@pytest.fixture
def emulator():
    emu = DxlEmulator(range(1, 19), reboot_time_s=0.05)
    emu.start()
    yield emu
    emu.stop()


def connect_core(emulator: DxlEmulator, clock: Clock, **settings) -> DriverCore:
    bus = DxlBus(emulator.slave_path, MAP.id_list, XM430,
                 latency_timer_ms=EMULATED_LATENCY_TIMER_MS)
    core = DriverCore(bus, MAP, XM430, DriverSettings(**{'reboot_settle_s': 0.1,
                                                         **settings}), clock=clock)
    core.connect()
    return core


@pytest.fixture
def make_core(emulator):
    cores = []

    def make(**settings) -> tuple[DriverCore, Clock]:
        clock = Clock()
        core = connect_core(emulator, clock, **settings)
        cores.append(core)
        return core, clock

    yield make
    for core in cores:
        core.disconnect()


def settle(core: DriverCore) -> None:
    """One acknowledged round trip: the emulator has processed every earlier packet."""
    core.bus.read_item(1, 'torque_enable')


def goal_currents(emulator) -> np.ndarray:
    return np.array([emulator.read_item(i, 'goal_current') for i in range(1, 19)])


def expected_current(tau_joint: np.ndarray) -> np.ndarray:
    tau = np.clip(tau_joint, -LIMIT, LIMIT)
    return DIRECTION * tau / KT / LSB_A


def run(core: DriverCore, clock: Clock, cycles: int) -> None:
    for _ in range(cycles):
        clock.advance(PERIOD)
        core.cycle()


def test_startup_configuration_and_current_limit(emulator, make_core) -> None:
    core, _ = make_core()
    for k, dxl_id in enumerate(range(1, 19)):
        assert emulator.read_item(dxl_id, 'operating_mode') == 0
        assert emulator.read_item(dxl_id, 'return_delay_time') == 0
        assert emulator.read_item(dxl_id, 'bus_watchdog') == 5  # 100 ms / 20 ms
        assert emulator.read_item(dxl_id, 'shutdown') == 52
        assert emulator.read_item(dxl_id, 'torque_enable') == 0
        assert emulator.read_item(dxl_id, 'current_limit') == math.ceil(
            LIMIT[k] / KT / LSB_A)
    assert core.state is SafetyState.STANDBY


def test_the_bus_watchdog_starts_with_the_control_loop_not_with_arming() -> None:
    """A control loop that starts later than the watchdog after arming trips no servo.

    The emulator's servos count on the test's clock, so a loaded machine cannot expire a
    watchdog between two of the test's steps."""
    clock = Clock()
    emulator = DxlEmulator(range(1, 19), reboot_time_s=0.05, clock=clock)
    emulator.start()
    core = connect_core(emulator, clock)  # bus_watchdog_ms 100
    try:
        core.arm()
        watchdogs = [emulator.read_item(i, 'bus_watchdog') for i in range(1, 19)]
        assert watchdogs == [0] * 18 and all(
            emulator.read_item(i, 'torque_enable') == 1 for i in range(1, 19))
        clock.advance(0.3)  # the loop starts three watchdogs after arming
        time.sleep(0.05)  # the emulator's serving loop sees that time pass (every 5 ms)
        run(core, clock, 1)
        settle(core)
        assert [emulator.read_item(i, 'bus_watchdog') for i in range(1, 19)] == [5] * 18
        assert not emulator.watchdog_expiries
        assert core.state is SafetyState.ACTIVE
        # ... and from then on it guards the bus: a silent driver stops every servo.
        clock.advance(0.3)
        wait_for(lambda: len(emulator.watchdog_expiries) == 18, 15.0, 'the watchdogs to expire')
        assert [emulator.read_item(i, 'bus_watchdog') for i in range(1, 19)] == [-1] * 18
        clock.advance(core.settings.health_period_s)  # the next health poll reads it:
        run(core, clock, len(HEALTH_PARTS))  # one of its reads per cycle
        assert core.state is SafetyState.SAFE and 'bus watchdog expired' in core.reason
    finally:
        core.disconnect()
        emulator.stop()


def test_the_health_poll_makes_one_read_per_cycle_and_checks_the_whole_poll(
        emulator, make_core) -> None:
    """Voltage, errors and watchdogs come in over three cycles (the three reads in one
    cycle overran the period); the poll's checks run once all of it is in."""
    core, clock = make_core()
    core.arm()
    run(core, clock, 1)  # the first cycle polls at once: start the count after it
    run(core, clock, len(HEALTH_PARTS))
    assert set(core.health[1]) == {'voltage', 'temperature', 'hardware_error_status',
                                   'bus_watchdog'}
    assert core.health[1]['bus_watchdog'] == 5

    def plain_reads() -> int:
        settle(core)
        return emulator.instruction_count(p.Instruction.SYNC_READ)

    clock.advance(core.settings.health_period_s)
    before = plain_reads()
    reads = []
    for _ in range(len(HEALTH_PARTS) + 2):
        run(core, clock, 1)
        reads.append(plain_reads() - before)
        before = plain_reads()
    assert reads == [1] * len(HEALTH_PARTS) + [0, 0]  # the state itself: Fast Sync Read
    assert core.state is SafetyState.ACTIVE


def test_a_cycle_whose_read_took_half_its_period_leaves_the_health_read_to_the_next(
        emulator, make_core) -> None:
    """A state read that waited out a timeout must not be followed by a health read in
    the same cycle (the two overran the period in the soak): the poll's read moves to the
    next cycle, counted, and the poll still completes."""
    core, clock = make_core()
    core.arm()
    run(core, clock, 1 + len(HEALTH_PARTS))  # the first poll, complete
    clock.advance(core.settings.health_period_s)
    read_state = core.bus.read_state

    def slow_read():
        clock.advance(0.6 * PERIOD)
        return read_state()

    def health_reads() -> int:
        settle(core)
        return emulator.instruction_count(p.Instruction.SYNC_READ)
    before = health_reads()
    core.bus.read_state = slow_read
    run(core, clock, 1)
    core.bus.read_state = read_state
    assert health_reads() == before and core.health_deferred == 1
    assert core.last_cycle['health'] == 0.0
    run(core, clock, len(HEALTH_PARTS))
    assert health_reads() == before + len(HEALTH_PARTS)
    assert core.status().health_deferred == 1 and core.state is SafetyState.ACTIVE


def test_a_slow_cycle_is_split_into_its_phases(emulator, make_core) -> None:
    """The slowest cycle says which part took the time (here a state read held 150 ms)."""
    core, clock = make_core()
    core.arm()
    run(core, clock, 2)
    read_state = core.bus.read_state

    def slow_read():
        clock.advance(0.15)
        return read_state()
    core.bus.read_state = slow_read
    run(core, clock, 1)
    core.bus.read_state = read_state
    run(core, clock, 2)
    slowest = core.status().slowest_cycle
    assert slowest['read'] == pytest.approx(0.15)
    assert slowest['total'] == pytest.approx(0.15)
    assert slowest['supervise'] == slowest['write'] == slowest['health'] == 0.0
    assert slowest['at'] == pytest.approx(100.0 + 3 * PERIOD)
    assert core.last_cycle['total'] == 0.0  # the cycles after it were quick
    assert core.state is SafetyState.ACTIVE


def test_torque_command_lands_in_goal_current_with_sign(emulator, make_core) -> None:
    core, clock = make_core()
    core.arm()
    assert all(emulator.read_item(i, 'torque_enable') == 1 for i in range(1, 19))
    tau = np.linspace(-3.0, 3.0, 18)
    tau[JOINT_NAMES.index('lm_elbow')] = 3.5  # above its 2.0 N m limit: clipped
    tau[0] = 9.0  # above 3.8: clipped
    order = list(reversed(range(18)))  # names in any order
    core.set_command([JOINT_NAMES[k] for k in order], effort=[float(tau[k]) for k in order])
    run(core, clock, 1)
    settle(core)
    actual = goal_currents(emulator)
    np.testing.assert_array_less(np.abs(actual - expected_current(tau)), 1.0 + 1e-9)
    assert core.state is SafetyState.ACTIVE


def test_each_command_is_timed_once_from_the_state_read_it_answers(emulator,
                                                                   make_core) -> None:
    """State-to-goal latency: from the read a command answers to its first Goal Current
    write (the next cycle's); rewrites and commands that name no read are not timed."""
    core, clock = make_core()
    core.arm()
    clock.advance(PERIOD)
    answered = core.cycle()
    clock.advance(0.005)  # the policy's step
    core.set_command(JOINT_NAMES, effort=[0.1] * 18, answers=answered.read_at)
    run(core, clock, 3)
    assert core.status().state_to_goal_s == pytest.approx([0.025])
    core.set_command(JOINT_NAMES, effort=[0.2] * 18)
    run(core, clock, 2)
    assert len(core.status().state_to_goal_s) == 1
    clock.advance(PERIOD)
    answered = core.cycle()
    core.set_command(JOINT_NAMES, effort=[0.3] * 18, answers=answered.read_at)
    run(core, clock, 1)
    assert core.status().state_to_goal_s == pytest.approx([0.025, 0.02])


def test_on_arrival_a_command_is_written_between_cycles_once_and_timed(
        emulator, make_core) -> None:
    """``write_on_arrival``: a command is on the bus as it comes (a controller step after
    the read it answers) and the next cycle does not write it again; nothing is written
    before the first cycle after arming, without a new command, or in safe."""
    core, clock = make_core(write_on_arrival=True)
    core.arm()
    core.set_command(JOINT_NAMES, effort=[0.1] * 18)
    assert not core.write_arrived(), 'the first cycle sets the Bus Watchdog first'
    clock.advance(PERIOD)
    answered = core.cycle()
    clock.advance(0.005)  # the policy's step
    tau = np.linspace(-1.5, 1.5, 18)
    core.set_command(JOINT_NAMES, effort=tau.tolist(), answers=answered.read_at)
    assert core.write_arrived()
    settle(core)
    np.testing.assert_array_less(np.abs(goal_currents(emulator) - expected_current(tau)),
                                 1.0 + 1e-9)
    assert core.status().state_to_goal_s == pytest.approx([0.005])
    assert not core.write_arrived(), 'nothing new to write'
    emulator.set_item(1, 'goal_current', 7)  # a marker the cycle would overwrite
    run(core, clock, 1)
    settle(core)
    assert emulator.read_item(1, 'goal_current') == 7
    run(core, clock, 3)  # no command for 4 periods: safe
    assert core.state is SafetyState.SAFE
    core.set_command(JOINT_NAMES, effort=[0.5] * 18)
    assert not core.write_arrived()
    assert core.state is SafetyState.SAFE


def test_without_write_on_arrival_nothing_is_written_between_cycles(
        emulator, make_core) -> None:
    core, clock = make_core()
    core.arm()
    run(core, clock, 1)
    core.set_command(JOINT_NAMES, effort=[0.5] * 18)
    assert not core.write_arrived()
    settle(core)
    assert not goal_currents(emulator).any()
    run(core, clock, 1)
    settle(core)
    assert goal_currents(emulator).all()


def test_positions_velocities_efforts_come_out_in_si_with_offsets(emulator,
                                                                  make_core) -> None:
    core, clock = make_core()
    raw_pos = np.arange(18) * 150 + 700
    raw_vel = np.arange(18) - 9
    for k in range(18):
        emulator.set_item(k + 1, 'present_position', int(raw_pos[k]))
        emulator.set_item(k + 1, 'present_velocity', int(raw_vel[k]))
    reading = read(core, clock)
    np.testing.assert_allclose(
        reading.position, DIRECTION * ((raw_pos - 2048) * RAD_PER_PULSE - OFFSET), atol=1e-12)
    np.testing.assert_allclose(reading.velocity, DIRECTION * raw_vel * RAD_S_PER_LSB)
    # effort: the emulator's Present Current follows Goal Current in current mode
    core.arm()
    tau = np.linspace(-1.5, 1.5, 18)
    core.set_command(JOINT_NAMES, effort=tau.tolist())
    run(core, clock, 1)
    settle(core)
    reading = read(core, clock)
    np.testing.assert_array_less(np.abs(reading.effort - tau), LSB_A * KT + 1e-9)


def read(core: DriverCore, clock: Clock):
    """The reading of the next cycle that got one (a loaded machine may lose a reply)."""
    for _ in range(5):
        clock.advance(PERIOD)
        reading = core.cycle().reading
        if reading is not None:
            return reading
    raise AssertionError(f'no reading in 5 cycles: {core.bus.stats.last_error}')


def test_zero_torque_until_the_first_command(emulator, make_core) -> None:
    core, clock = make_core()
    core.arm()
    run(core, clock, 60)  # 1.2 s without any command: armed, limp, not safe
    settle(core)
    assert core.state is SafetyState.ACTIVE
    assert not goal_currents(emulator).any()


def test_stale_command_damps_then_turns_torque_off(emulator, make_core) -> None:
    core, clock = make_core(damping_kd=0.5, damping_duration_s=0.5)
    core.arm()
    raw_vel = np.full(18, 120)
    raw_vel[3] = -200
    for k in range(18):
        emulator.set_item(k + 1, 'present_velocity', int(raw_vel[k]))
    core.set_command(JOINT_NAMES, effort=[1.0] * 18)
    run(core, clock, 3)  # 60 ms = 3 periods: still fresh
    assert core.state is SafetyState.ACTIVE
    run(core, clock, 1)  # 80 ms > 3 periods
    assert core.state is SafetyState.SAFE and 'joint_effort_cmd stale' in core.reason
    settle(core)
    qd = DIRECTION * raw_vel * RAD_S_PER_LSB
    np.testing.assert_array_less(np.abs(goal_currents(emulator)
                                        - expected_current(-0.5 * qd)), 1.0 + 1e-9)
    assert emulator.read_item(1, 'torque_enable') == 1  # still damping
    run(core, clock, 26)  # 0.5 s later
    assert all(emulator.read_item(i, 'torque_enable') == 0 for i in range(1, 19))
    core.set_command(JOINT_NAMES, effort=[1.0] * 18)  # a late command does not leave safe
    run(core, clock, 2)
    assert core.state is SafetyState.SAFE and not core.torque_enabled
    ok, message = core.request_torque(True)
    assert ok, message
    assert core.state is SafetyState.ACTIVE
    assert emulator.read_item(1, 'torque_enable') == 1


def test_bus_errors_within_the_window_are_tolerated(emulator, make_core) -> None:
    core, clock = make_core(bus_error_window=5)
    core.arm()
    core.set_command(JOINT_NAMES, effort=[0.5] * 18)
    emulator.set_faults(missing_ids=frozenset({7}))
    for _ in range(4):
        core.set_command(JOINT_NAMES, effort=[0.5] * 18)
        run(core, clock, 1)
    assert core.state is SafetyState.ACTIVE and core.consecutive_failures == 4
    emulator.clear_faults()
    run(core, clock, 1)
    assert core.consecutive_failures == 0 and core.failed_cycles == 4
    emulator.set_faults(missing_ids=frozenset({7}))
    for _ in range(5):
        core.set_command(JOINT_NAMES, effort=[0.5] * 18)
        run(core, clock, 1)
    assert core.state is SafetyState.SAFE
    assert 'bus errors' in core.reason and 'lr_base (id 7)' in core.reason
    emulator.clear_faults()
    result = (clock.advance(PERIOD), core.cycle())[1]
    assert result.reading is not None  # the bus recovered ...
    assert core.state is SafetyState.SAFE  # ... but safe is latched
    ok, message = core.request_torque(True)
    assert ok, message
    assert core.state is SafetyState.ACTIVE


def test_hardware_error_goes_safe_names_the_bit_and_needs_a_reboot(emulator,
                                                                   make_core) -> None:
    core, clock = make_core(damping_duration_s=0.1)
    core.arm()
    core.set_command(JOINT_NAMES, effort=[0.2] * 18)
    emulator.inject_hardware_error(5, 0x20)
    run(core, clock, 1)
    assert core.state is SafetyState.SAFE
    assert 'lm_shoulder (id 5): overload error' in core.reason
    ok, message = core.reboot()
    assert not ok and 'torque is on' in message
    run(core, clock, 6)  # damping over: torque off
    assert not core.torque_enabled
    ok, message = core.request_torque(True)
    assert not ok and 'reboot required' in message and 'overload' in message
    ok, message = core.reboot()
    assert ok, message
    assert core.state is SafetyState.STANDBY and not core.hardware_errors
    assert emulator.read_item(5, 'hardware_error_status') == 0
    assert emulator.read_item(5, 'bus_watchdog') == 5  # RAM re-configured after reboot
    ok, message = core.request_torque(True)
    assert ok, message


def test_explicit_stop_is_safe_with_damping(emulator, make_core) -> None:
    core, clock = make_core(damping_duration_s=0.1)
    core.arm()
    ok, _ = core.request_torque(False)
    assert ok and core.state is SafetyState.SAFE and core.reason == 'torque off requested'
    run(core, clock, 6)
    assert emulator.read_item(9, 'torque_enable') == 0


NAN = float('nan')


@pytest.mark.parametrize(('names', 'fields', 'message'), [
    (JOINT_NAMES[:17] + ('xx_base',), {'effort': [0.0] * 18}, 'unknown joint'),
    (JOINT_NAMES, {'effort': [0.0] * 17}, 'effort has 17 values for 18'),
    (JOINT_NAMES, {'effort': [0.0] * 17 + [NAN]}, 'effort holds non-finite'),
    (JOINT_NAMES, {'effort': [0.0] * 17 + [float('inf')]}, 'effort holds non-finite'),
    (JOINT_NAMES[:6], {'effort': [0.0] * 6}, 'all 18 joints required'),
    (JOINT_NAMES[:17] + ('lf_base',), {'effort': [0.0] * 18}, 'joint names repeated'),
    (JOINT_NAMES, {}, 'effort is empty but required'),
    # A field torque mode does not use is still part of the message (design §3): a NaN
    # velocity or a 3-element position beside 18 valid efforts rejects it whole.
    (JOINT_NAMES, {'effort': [0.0] * 18, 'velocity': [0.0] * 17 + [NAN]},
     'velocity holds non-finite'),
    (JOINT_NAMES, {'effort': [0.0] * 18, 'position': [0.0] * 3}, 'position has 3 values'),
])
def test_bad_commands_are_rejected_whole_and_counted(emulator, make_core, names, fields,
                                                     message) -> None:
    core, clock = make_core()
    core.arm()
    core.set_command(JOINT_NAMES, effort=[1.0] * 18)
    with pytest.raises(CommandError, match=message):
        core.set_command(list(names), **fields)
    assert core.rejected_commands == 1 and message in core.last_rejection
    run(core, clock, 1)
    settle(core)
    np.testing.assert_array_less(np.abs(goal_currents(emulator)
                                        - expected_current(np.ones(18))), 1.0 + 1e-9)


def test_unplugged_port_is_reported_not_raised(emulator, make_core) -> None:
    core, clock = make_core()
    core.arm()
    emulator.stop()
    results = []
    for _ in range(3):
        clock.advance(PERIOD)
        results.append(core.cycle())
    assert results[-1].port_lost
    assert core.state is SafetyState.SAFE and 'serial port lost' in core.reason
    ok, message = core.request_torque(True)
    assert not ok and 'not connected' in message


def test_position_mode_holds_then_follows_positions(emulator, make_core) -> None:
    for k in range(18):
        emulator.set_item(k + 1, 'present_position', 2500 - 10 * k)
    core, clock = make_core(control_mode='position', damping_duration_s=0.1)
    assert emulator.read_item(1, 'operating_mode') == 3
    core.arm()
    settle(core)
    assert [emulator.read_item(k + 1, 'goal_position') for k in range(18)] == [
        2500 - 10 * k for k in range(18)]
    q = np.linspace(-0.5, 0.5, 18)
    core.set_command(JOINT_NAMES, position=q.tolist(), velocity=[0.0] * 18)
    run(core, clock, 1)
    settle(core)
    goal = np.array([emulator.read_item(k + 1, 'goal_position') for k in range(18)])
    expected = (DIRECTION * q + OFFSET) / RAD_PER_PULSE + 2048
    np.testing.assert_array_less(np.abs(goal - expected), 1.0 + 1e-9)
    with pytest.raises(CommandError, match='velocity'):
        core.set_command(JOINT_NAMES, position=q.tolist(), velocity=[0.0] * 3)
    run(core, clock, 4)  # stale: hold the pose, then torque off
    assert core.state is SafetyState.SAFE and 'joint_position_cmd stale' in core.reason
    run(core, clock, 6)
    assert emulator.read_item(1, 'torque_enable') == 0


@pytest.mark.parametrize(('field', 'value'), [
    ('rate_hz', 0.0), ('control_mode', 'banana'), ('bus_watchdog_ms', 30),
    ('command_timeout_periods', 0), ('damping_kd', float('nan')), ('shutdown_bits', 0x02),
])
def test_settings_are_validated_with_the_name(field: str, value: object) -> None:
    with pytest.raises(SettingsError, match=field):
        DriverSettings(**{field: value}).validate()


def test_a_model_too_weak_for_the_torque_limits_is_refused(emulator) -> None:
    weak = ServoModel('weak', model_number=1020, stall_torque=1.0, stall_current=1.0,
                      current_limit_max=500)  # at most 1.35 N m
    bus = DxlBus(emulator.slave_path, MAP.id_list, weak)
    with pytest.raises(SettingsError, match='exceeds what a weak can be asked for'):
        DriverCore(bus, MAP, weak, DriverSettings())
