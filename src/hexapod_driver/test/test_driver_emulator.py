"""The emulator's wire-side measurement of the driver's cycle (pure, no pty)."""

import pytest

from hexapod_driver import protocol as p
from hexapod_driver.emulator import BusCycleMeter


def test_bus_cycle_meter_times_state_read_to_write_end_and_ignores_other_reads() -> None:
    state = (p.STATE_BLOCK_ADDRESS.to_bytes(2, 'little')
             + p.STATE_BLOCK_LENGTH.to_bytes(2, 'little'))
    health = p.X_SERIES['bus_watchdog'].address.to_bytes(2, 'little') + b'\x01\x00'
    meter = BusCycleMeter()
    for k in range(3):  # 20 ms periods; each cycle 4 ms to the write's arrival + 0.5 ms wire
        t = 1.0 + 0.02 * k
        meter.observe(p.Instruction.FAST_SYNC_READ, state + bytes(range(1, 19)), t, 3e-4)
        meter.observe(p.Instruction.SYNC_WRITE, b'\x66\x00\x02\x00', t + 0.004, 5e-4)
        meter.observe(p.Instruction.SYNC_READ, health + bytes(range(1, 19)), t + 0.006, 3e-4)
    meter.observe(p.Instruction.SYNC_WRITE, b'\x40\x00\x01\x00', 1.07, 5e-4)  # no read before
    summary = meter.summary()
    assert summary['cycles'] == 3
    assert summary['cycle_ms_max'] == pytest.approx(4.5) and summary['cycle_ms_p50'] == \
        pytest.approx(4.5)
    assert summary['period_ms_max'] == pytest.approx(20.0)
