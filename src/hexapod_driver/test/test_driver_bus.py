"""dynamixel-sdk (real PortHandler, pyserial) against the emulator on a real pty."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler, port_handler

from hexapod_driver import protocol as p
from hexapod_driver.bus import (STARTUP_RETRIES, CommError, ConfigVerifyError, DxlBus,
                                LowLatencyPortHandler, ModelMismatchError, PortError,
                                PortLostError, ServoConfig, ServoError)
from hexapod_driver.emulator import EMULATED_LATENCY_TIMER_MS, DxlEmulator
from hexapod_driver.units import BUILTIN_MODELS

XM430 = BUILTIN_MODELS['XM430-W350']
IDS = list(range(1, 19))
CONFIG = ServoConfig(operating_mode=p.OperatingMode.CURRENT,
                     current_limit={i: 700 + i for i in IDS}, shutdown=52, bus_watchdog=5)


@pytest.fixture
def emulator():
    emu = DxlEmulator(IDS, 'XM430-W350', reboot_time_s=0.05)
    emu.start()
    yield emu
    emu.stop()


#: The bus fixture's latency timer: a reply timeout of 2 x 50 + 2 ms, which a loaded host's
#: scheduling of the emulator's thread cannot reach, so the tests that count instructions,
#: failures or the read method see only what they injected (the emulator's own 16 ms gives
#: 34 ms, and one late reply then retries a write or turns a Fast Sync Read into a Sync
#: Read).
PATIENT_TIMER_MS = 50.0


@pytest.fixture
def bus(emulator):
    bus = DxlBus(emulator.slave_path, IDS, XM430, latency_timer_ms=PATIENT_TIMER_MS)
    bus.open()
    yield bus
    bus.close()


def test_plain_sdk_talks_to_the_emulator_unchanged(emulator, monkeypatch) -> None:
    """The stock PortHandler opens the pty path like /dev/ttyUSB0 and pings (with the
    SDK's own latency-timer constant raised, as for a slow adapter: the 34 ms it gives
    by default is one stall of a loaded machine)."""
    monkeypatch.setattr(port_handler, 'LATENCY_TIMER', PATIENT_TIMER_MS)
    port = PortHandler(emulator.slave_path)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = PacketHandler(2.0)
    model, result, error = ph.ping(port, 5)
    assert (model, result, error) == (1020, COMM_SUCCESS, 0)
    value, result, _ = ph.read4ByteTxRx(port, 5, 132)
    assert (value, result) == (2048, COMM_SUCCESS)
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and sorted(found) == IDS
    port.closePort()


def test_ping_checks_model_and_names_missing_ids(emulator, bus) -> None:
    found = bus.ping_all()
    assert set(found) == set(IDS) and all(m == 1020 for m, _ in found.values())
    emulator.set_faults(missing_ids=frozenset({4, 11}))
    with pytest.raises(CommError) as info:
        bus.ping_all()
    assert set(info.value.ids) == {4, 11}


def test_model_mismatch_is_reported() -> None:
    with DxlEmulator(IDS, 'XM430-W210') as emu:
        bus = DxlBus(emu.slave_path, IDS, XM430, latency_timer_ms=EMULATED_LATENCY_TIMER_MS)
        bus.open()
        with pytest.raises(ModelMismatchError, match='ID 1: 1030'):
            bus.ping_all()
        bus.close()


def test_old_firmware_disables_fast_sync() -> None:
    with DxlEmulator([1, 2], 'XM430-W350', firmware=44) as emu:
        bus = DxlBus(emu.slave_path, [1, 2], XM430, latency_timer_ms=EMULATED_LATENCY_TIMER_MS)
        bus.open()
        bus.ping_all()
        assert not bus.use_fast_sync
        assert bus.read_state().method == 'sync'
        bus.close()


def test_configure_writes_and_reads_back(emulator, bus) -> None:
    held = bus.configure(CONFIG)
    for dxl_id in IDS:
        assert held[dxl_id] == {'return_delay_time': 0, 'operating_mode': 0,
                                'current_limit': 700 + dxl_id, 'shutdown': 52,
                                'bus_watchdog': 5, 'torque_enable': 0}
        assert emulator.read_item(dxl_id, 'return_delay_time') == 0
        assert emulator.read_item(dxl_id, 'current_limit') == 700 + dxl_id


def test_configure_skips_eeprom_writes_that_are_already_held(emulator, bus) -> None:
    bus.configure(CONFIG)
    writes = emulator.instruction_count(p.Instruction.WRITE)
    bus.configure(CONFIG)
    # second time: torque off x18, watchdog clear + set x18, nothing in EEPROM
    assert emulator.instruction_count(p.Instruction.WRITE) - writes == 3 * len(IDS)


def test_eeprom_is_locked_while_torque_is_on(emulator, bus) -> None:
    bus.configure(CONFIG)
    bus.set_torque(True)
    with pytest.raises(ServoError, match='access error'):
        bus.write_item(3, 'operating_mode', 3)
    assert emulator.read_item(3, 'operating_mode') == 0
    bus.set_torque(False)
    bus.write_item(3, 'operating_mode', 3)
    assert emulator.read_item(3, 'operating_mode') == 3


def test_out_of_range_config_is_refused_and_verified(emulator, bus) -> None:
    too_big = ServoConfig(0, {i: 5000 for i in IDS})
    with pytest.raises(ServoError, match='data limit error'):
        bus.configure(too_big)


def test_config_verify_catches_a_servo_that_does_not_hold_a_value(emulator, bus,
                                                                  monkeypatch) -> None:
    original = bus.read_item

    def lying_read(dxl_id: int, name: str) -> int:
        value = original(dxl_id, name)
        return value + 1 if (dxl_id, name) == (9, 'shutdown') else value

    monkeypatch.setattr(bus, 'read_item', lying_read)
    with pytest.raises(ConfigVerifyError, match='ID 9 shutdown'):
        bus.configure(CONFIG)


def test_fast_sync_read_returns_present_values(emulator, bus) -> None:
    for dxl_id in IDS:
        emulator.set_item(dxl_id, 'present_position', 1000 + dxl_id)
        emulator.set_item(dxl_id, 'present_velocity', -dxl_id)
    reading = bus.read_state()
    assert reading.method == 'fast'
    assert list(reading.position) == [1000 + i for i in IDS]
    assert list(reading.velocity) == [-i for i in IDS]
    assert emulator.instruction_count(p.Instruction.FAST_SYNC_READ) == 1


def test_falls_back_to_sync_read_when_fast_sync_fails(emulator, bus) -> None:
    emulator.set_faults(no_fast_sync=True)
    emulator.set_item(7, 'present_position', 3000)
    reading = bus.read_state()
    assert reading.method == 'sync' and reading.position[6] == 3000
    assert bus.stats.fast_failures == 1 and bus.stats.sync_reads == 1


def test_fast_sync_is_given_up_after_failing_every_cycle_while_sync_read_works(
        emulator, bus) -> None:
    """Servos that report new firmware but ignore 0x8A: not retried every cycle forever."""
    emulator.set_faults(no_fast_sync=True)
    methods = [bus.read_state().method for _ in range(bus.fast_sync_give_up + 5)]
    assert methods == ['sync'] * len(methods)
    assert bus.stats.fast_failures == bus.fast_sync_give_up  # then it stopped trying
    assert not bus.use_fast_sync and 'in a row' in bus.stats.fast_sync_disabled


def test_occasional_fast_sync_failures_keep_fast_sync(emulator, bus) -> None:
    bus.fast_sync_give_up = 5
    for _ in range(4):  # 16 failures in all, never 5 in a row
        emulator.set_faults(no_fast_sync=True)
        for _ in range(bus.fast_sync_give_up - 1):
            assert bus.read_state().method == 'sync'
        emulator.set_faults(no_fast_sync=False)
        assert bus.read_state().method == 'fast'  # a success starts the count again
    assert bus.use_fast_sync and bus.stats.fast_sync_disabled == ''
    assert bus.stats.fast_failures == 16


class SteppingClock:
    """A clock that moves 0.1 s each time it is read and runs ``then`` at one reading:
    the bus reads its clock once per retry beyond the retry count, so the test decides in
    which retry the chain comes back, whatever the host's timing."""

    def __init__(self, then_at: int = -1, then=lambda: None) -> None:
        self.reads, self.then_at, self.then = 0, then_at, then

    def __call__(self) -> float:
        self.reads += 1
        if self.reads == self.then_at:
            self.then()
        return 0.1 * self.reads


@pytest.mark.parametrize('window_s, answers', [(0.5, True), (0.0, False)])
def test_start_up_outlasts_a_silent_spell_within_its_window(emulator, window_s,
                                                            answers) -> None:
    """A chain silent for 0.3 s (a host held up, servos still booting) is found when the
    window is longer than that; without a window the ping fails on its retry count."""
    emulator.set_faults(missing_ids=frozenset(IDS))
    clock = SteppingClock(then_at=4, then=emulator.clear_faults)
    bus = DxlBus(emulator.slave_path, IDS, XM430, latency_timer_ms=EMULATED_LATENCY_TIMER_MS,
                 startup_window_s=window_s, clock=clock)
    bus.open()
    try:
        if answers:
            assert set(bus.ping_all()) == set(IDS)
            assert emulator.instruction_count(p.Instruction.PING) > STARTUP_RETRIES + 1
        else:
            with pytest.raises(CommError, match='ping') as info:
                bus.ping_all()
            assert 1 in info.value.ids  # gave up after its retries, before the chain woke
    finally:
        bus.close()


def test_a_chain_that_never_answers_fails_after_one_window_not_one_per_servo(
        emulator) -> None:
    emulator.set_faults(missing_ids=frozenset(IDS))
    clock = SteppingClock()
    bus = DxlBus(emulator.slave_path, IDS, XM430, latency_timer_ms=EMULATED_LATENCY_TIMER_MS,
                 startup_window_s=0.5, clock=clock)
    bus.open()
    try:
        with pytest.raises(CommError) as info:
            bus.ping_all()
    finally:
        bus.close()
    assert set(info.value.ids) == set(IDS)
    # every servo its retry count, and beyond it one window's retries in all (the clock
    # moves 0.1 s a reading), where a window per servo would be 18 of them (9 s)
    by_count = len(IDS) * (STARTUP_RETRIES + 1)
    assert by_count < emulator.instruction_count(p.Instruction.PING) <= by_count + 5


def test_a_missing_servo_is_named_exactly(emulator, bus) -> None:
    emulator.set_faults(missing_ids=frozenset({7}))
    with pytest.raises(CommError) as info:
        bus.read_state()
    assert info.value.ids == (7,)
    emulator.clear_faults()
    assert bus.read_state().method == 'fast'


def test_corrupted_replies_are_rejected(emulator, bus) -> None:
    emulator.set_faults(corrupt_rate=1.0)
    with pytest.raises(CommError) as info:
        bus.read_state()
    assert info.value.kind == 'corrupt'
    assert emulator.stats.replies_corrupted >= 2
    with pytest.raises(CommError):
        bus.read_item(1, 'present_position')


def test_delayed_replies_time_out_and_short_delays_do_not(emulator, bus) -> None:
    emulator.set_faults(delay_s=0.002)  # well inside the reply timeout
    assert bus.read_state().method == 'fast'
    # Far beyond the ~102 ms timeout (50 ms latency timer), so that even a reader thread
    # descheduled for a while on a loaded machine finds no reply before its deadline.
    emulator.set_faults(delay_s=0.5)
    with pytest.raises(CommError) as info:  # one try: retries would outwait the delay
        bus.read_item(2, 'present_position', retries=0)
    assert info.value.kind == 'timeout'
    emulator.clear_faults()
    time.sleep(0.8)  # let the late replies drain; the next transaction flushes them
    assert bus.read_item(2, 'present_position') == 2048


def test_sync_write_lands_in_every_servo(emulator, bus) -> None:
    bus.configure(CONFIG)
    bus.set_torque(True)
    bus.sync_write('goal_current', [(-1) ** i * 10 * i for i in range(18)])
    deadline = time.monotonic() + 2.0
    expected = [(-1) ** i * 10 * i for i in range(18)]
    while time.monotonic() < deadline:
        if [emulator.read_item(i, 'goal_current') for i in IDS] == expected:
            break
        time.sleep(0.005)
    assert [emulator.read_item(i, 'goal_current') for i in IDS] == expected


def test_hardware_error_sets_alert_and_reboot_clears_it(emulator, bus) -> None:
    bus.configure(CONFIG)
    bus.set_torque(True)
    emulator.inject_hardware_error(5, 0x20)
    reading = bus.read_state()
    assert reading.alert_ids(IDS) == [5]
    assert bus.read_item(5, 'hardware_error_status') == 0x20
    assert emulator.read_item(5, 'torque_enable') == 0  # overload is a shutdown bit
    with pytest.raises(ServoError, match='result fail'):
        bus.write_item(5, 'torque_enable', 1)
    bus.reboot([5])
    time.sleep(0.2)
    assert bus.read_item(5, 'hardware_error_status') == 0
    assert bus.read_state().alert_ids(IDS) == []


def test_bus_watchdog_expires_and_is_rearmed(emulator, bus) -> None:
    bus.configure(ServoConfig(0, {i: 700 for i in IDS}, bus_watchdog=2))  # 40 ms
    bus.set_torque(True)
    time.sleep(0.15)
    assert bus.read_health()[1]['bus_watchdog'] == -1
    with pytest.raises(ServoError, match='data range'):
        bus.write_item(1, 'goal_current', 10)
    bus.rearm_watchdog(50)
    bus.write_item(1, 'goal_current', 10)
    assert emulator.read_item(1, 'goal_current') == 10
    # The emulator says when and after how long a silence each servo's watchdog expired.
    expiries = {dxl_id: silence for _, dxl_id, silence in emulator.watchdog_expiries}
    assert set(expiries) == set(IDS)
    assert all(silence > 0.04 for silence in expiries.values())


def test_health_block(emulator, bus) -> None:
    emulator.set_item(2, 'present_input_voltage', 118)
    emulator.set_item(2, 'present_temperature', 47)
    health = bus.read_health()[2]
    assert health == {'voltage': 118, 'temperature': 47, 'hardware_error_status': 0,
                      'bus_watchdog': 0}


def test_unplugged_adapter_raises_port_lost(emulator, bus) -> None:
    bus.read_state()
    emulator.stop()
    with pytest.raises(PortLostError):
        for _ in range(3):  # the first read may still see buffered bytes
            bus.read_state()


def test_open_errors_are_typed(tmp_path) -> None:
    with pytest.raises(PortError, match='cannot open'):
        DxlBus(str(tmp_path / 'ttyUSB9'), IDS, XM430).open()
    with DxlEmulator([1]) as emu:
        with pytest.raises(PortError, match='baud rate 123'):
            DxlBus(emu.slave_path, [1], XM430, baud_rate=123).open()


def test_low_latency_timeout_uses_the_configured_timer() -> None:
    port = LowLatencyPortHandler('/dev/null', latency_timer_ms=1.0)
    port.tx_time_per_byte = 0.01  # 1 Mbps
    port.setPacketTimeout(100)
    assert port.packet_timeout == pytest.approx(1.0 + 2.0 + 2.0)


def test_a_late_reply_is_never_taken_for_the_answer_to_the_next_request(emulator, bus) -> None:
    """The HIL graph's configure once read back every item shifted by one: the reply to a
    read that had timed out arrived during the next read and was taken for its answer."""
    emulator.set_item(1, 'current_limit', 793)  # 0x0319: as a one-byte answer, 0x19 = 25
    timeout_s = (2 * PATIENT_TIMER_MS + 2) / 1000.0
    emulator.set_faults(delay_s=timeout_s + 0.015)  # the reply comes after the timeout
    with pytest.raises(CommError, match='no status packet'):
        bus.read_item(1, 'current_limit', retries=0)
    emulator.set_faults(delay_s=0.0)
    assert bus.read_item(1, 'shutdown') == emulator.read_item(1, 'shutdown') == 52
    assert bus.read_item(1, 'current_limit') == 793
