"""Fixtures for the hexapod_imu tests: the pty emulator, the installed node, a ROS listener."""

from __future__ import annotations

import pathlib
import sys
from typing import Callable, Iterator

import pytest
from imu_test_helpers import Listener, NodeProcess

from hexapod_imu.emulator import EbimuEmulator


@pytest.fixture
def emulator(tmp_path: pathlib.Path) -> Iterator[EbimuEmulator]:
    """A running emulator behind the symlink ``tmp_path/ebimu`` (a udev-like name)."""
    emu = EbimuEmulator(link=tmp_path / 'ebimu', seed=7)
    emu.start()
    yield emu
    emu.stop()


@pytest.fixture
def start_node(tmp_path: pathlib.Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start the installed node; every node started is stopped at teardown."""
    nodes: list[NodeProcess] = []

    def start(params: dict[str, str], params_file: pathlib.Path | None = None) -> NodeProcess:
        node = NodeProcess(tmp_path, params, params_file)
        nodes.append(node)
        return node

    yield start
    for node in nodes:
        code = node.stop()
        sys.stderr.write(f'--- imu_node exit {code} ---\n{node.output()[-3000:]}\n')


@pytest.fixture
def listener() -> Iterator[Listener]:
    """A ROS context of the test's own subscribed to imu/data and /diagnostics."""
    lis = Listener()
    yield lis
    lis.close()
