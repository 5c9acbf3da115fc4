"""The installed ``dxl_emulator`` executable: path file, link, fault options, clean exit."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import tempfile
import time

import pytest
from ament_index_python.packages import get_package_prefix
from dynamixel_sdk import (COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, PacketHandler,
                           PortHandler, port_handler)

EXE = (pathlib.Path(get_package_prefix('hexapod_driver')) / 'lib' / 'hexapod_driver'
       / 'dxl_emulator')


@pytest.fixture
def workdir():
    with tempfile.TemporaryDirectory(prefix='hexapod_dxl_emulator_') as tmp:
        yield pathlib.Path(tmp)


def _wait_file(path: pathlib.Path, proc: subprocess.Popen) -> str:
    deadline = time.monotonic() + 30
    while not path.exists():
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, 'emulator wrote no path file'
        time.sleep(0.05)
    return path.read_text().strip()


def test_cli_serves_a_pty_with_injected_faults(workdir: pathlib.Path, monkeypatch) -> None:
    # The SDK's latency-timer constant raised as for a slow adapter: its default 34 ms
    # packet timeout is one stall of a loaded machine (an expected timeout waits 102 ms).
    monkeypatch.setattr(port_handler, 'LATENCY_TIMER', 50.0)
    path_file, link = workdir / 'dxl.path', workdir / 'ttyDXL'
    proc = subprocess.Popen([str(EXE), '--ids', '1-6', '--path-file', str(path_file),
                             '--link', str(link), '--missing-id', '5',
                             '--hardware-error', '3:0x20', '--no-fast-sync'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        slave = _wait_file(path_file, proc)
        assert os.path.realpath(link) == slave
        port = PortHandler(str(link))  # opened through the link, like /dev/serial/by-id
        assert port.openPort()
        ph = PacketHandler(2.0)
        assert ph.ping(port, 1) == (1020, COMM_SUCCESS, 0)
        assert ph.ping(port, 5)[1] == COMM_RX_TIMEOUT  # --missing-id
        model, result, error = ph.ping(port, 3)
        assert result == COMM_SUCCESS and error & 0x80  # --hardware-error: alert bit
        assert ph.read1ByteTxRx(port, 3, 70)[0] == 0x20
        group = GroupSyncRead(port, ph, 132, 4)
        for dxl_id in (1, 2):
            group.addParam(dxl_id)
        assert group.fastSyncRead() != COMM_SUCCESS  # --no-fast-sync
        assert ph.read1ByteTxRx(port, 1, 6)[0] == 44  # ... and the old firmware that goes with it
        assert group.txRxPacket() == COMM_SUCCESS
        assert group.getData(2, 132, 4) == 2048
        port.closePort()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    assert f'on {slave}' in out
    assert not path_file.exists() and not link.is_symlink()  # unplugged: the node is gone


@pytest.mark.parametrize(('args', 'message'), [
    (['--drop-rate', '2'], 'drop_rate must be in [0, 1]'),
    (['--ids', '1,1'], 'duplicate servo ID 1'),
    (['--baud', '12345'], 'not a Dynamixel baud rate'),
])
def test_cli_rejects_bad_options_clearly(args: list[str], message: str) -> None:
    result = subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert message in result.stdout + result.stderr


def test_cli_help() -> None:
    result = subprocess.run([str(EXE), '--help'], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0 and 'usage: dxl_emulator' in result.stdout
    assert '--hardware-error' in result.stdout
