"""``HilProcess``: the simulator in a child process, driven over a pipe.

The child is a real process (multiprocessing, spawn) running the real ``HilSim``; the
checks are about what crosses the pipe and about who ends the child, never about time.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from hexapod_hil.hil_core import HilConfig, HilError
from hexapod_hil.hil_process import CHILD_NAME, HilProcess

#: Generous: a loaded 2-core machine imports MuJoCo in a fresh interpreter slowly.
WAIT_S = 60.0


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.05)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture
def links(tmp_path: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    return tmp_path / 'dxl', tmp_path / 'ebimu'


def test_the_child_runs_the_simulator_and_answers_over_the_pipe(links) -> None:
    dxl, imu = links
    sim = HilProcess(HilConfig(dxl_link=dxl, imu_link=imu))
    try:
        assert not dxl.exists(), 'no wire before start'
        sim.start()
        assert dxl.is_symlink() and imu.is_symlink()
        _wait(lambda: sim.sim_time > 0.2, 'the physics to run')
        truth = sim.ground_truth()
        assert np.all(np.isfinite(truth.position))
        status = sim.status()
        assert status['physics_steps'] > 0
        comm = pathlib.Path(f'/proc/{sim.pid}/comm')
        if comm.exists():
            assert comm.read_text().strip() == CHILD_NAME
            threads = {(comm.parent / 'task' / tid / 'comm').read_text().strip()
                       for tid in os.listdir(comm.parent / 'task')}
            # the wires' threads by name, for a per-thread sampler
            assert {'hil-physics', 'dxl_emulator', 'ebimu-emulator'} <= threads
        assert set(status['stalls']) == {'physics_loop', 'physics_step', 'bus_loop',
                                         'imu_line'}
        # the child times its own collections (a pause holds every wire thread); its loop
        # frees what it allocates, so it may not have collected yet
        assert set(status['gc']) == {'gen0', 'gen1', 'gen2'}
        assert all(count >= 0 and longest >= 0.0 for count, longest in status['gc'].values())
        assert isinstance(status['new_gc_pauses'], list)
        assert status['torque_enabled_ids'] == [], 'the servos start limp'
        sim.set_missing_ids([7])
        assert sim.status()['missing_ids'] == [7]
        sim.set_imu_plugged(False)
        _wait(lambda: not imu.exists(), 'the EBIMU link to go')
        sim.push((0.0, 0.5, 0.0))
        with pytest.raises(ValueError):
            sim.push((float('nan'), 0.0, 0.0))
    finally:
        sim.stop()
    assert not sim.alive
    assert not dxl.is_symlink() and not imu.is_symlink(), 'no link to a dead pty left'
    assert not dxl.exists(), 'stop unplugs the bus'
    sim.stop()  # idempotent


def test_a_scene_the_child_cannot_build_is_a_clear_start_error(links) -> None:
    dxl, imu = links
    with pytest.raises(HilError, match='no_such_scene'):
        HilProcess(HilConfig(dxl_link=dxl, imu_link=imu, scene='no_such_scene'))
    assert not dxl.exists()


def test_a_parent_killed_takes_the_simulator_and_its_wires_with_it(links) -> None:
    """SIGKILL leaves the parent no chance to stop the child: the pipe's end closing is
    what stops it, and its links go with it."""
    dxl, imu = links
    script = textwrap.dedent(f'''
        import pathlib, sys, time
        from hexapod_hil.hil_core import HilConfig
        from hexapod_hil.hil_process import CHILD_NAME, HilProcess
        sim = HilProcess(HilConfig(dxl_link=pathlib.Path({str(dxl)!r}),
                                   imu_link=pathlib.Path({str(imu)!r})))
        sim.start()
        print(sim.pid, flush=True)
        time.sleep(600)
    ''')
    parent = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                              text=True)
    try:
        child = int(parent.stdout.readline())
        assert dxl.is_symlink()
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=WAIT_S)
        _wait(lambda: not _alive(child), 'the child to exit')
    finally:
        if parent.poll() is None:
            parent.kill()
    assert not dxl.exists() and not imu.exists(), 'no wire left behind'


def test_ctrl_c_to_the_process_group_leaves_the_stop_to_the_parent(links) -> None:
    """The child ignores SIGINT: the wires stay until the parent says stop, so the
    graph's last commands still reach the emulated servos."""
    dxl, imu = links
    sim = HilProcess(HilConfig(dxl_link=dxl, imu_link=imu))
    try:
        sim.start()
        os.kill(sim.pid, signal.SIGINT)
        steps = sim.status()['physics_steps']
        _wait(lambda: sim.status()['physics_steps'] > steps + 10, 'the physics to go on')
        assert sim.alive and dxl.is_symlink()
    finally:
        sim.stop()


def test_a_child_that_died_is_a_clear_error_not_a_hang_and_stop_still_works(links) -> None:
    dxl, imu = links
    sim = HilProcess(HilConfig(dxl_link=dxl, imu_link=imu))
    try:
        sim.start()
        os.kill(sim.pid, signal.SIGKILL)
        _wait(lambda: not sim.alive, 'the child to die')
        with pytest.raises(HilError, match='exited'):
            sim.ground_truth()
    finally:
        sim.stop()
    assert not sim.alive
    assert not dxl.is_symlink() and not imu.is_symlink(), 'no link to a dead pty left'
