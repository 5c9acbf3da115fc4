"""The driver's I/O thread: a wake runs between steps at once, not at the next step.

The period is long (10 s) so that "at once" needs no timing figure: a wake handled
before the second step could only have been handled between the two.
"""

from __future__ import annotations

import threading

from hexapod_driver.driver_node import ControlLoop

LONG_PERIOD_S = 10.0


def test_a_wake_runs_on_wake_in_the_io_thread_before_the_next_step() -> None:
    steps: list[str] = []
    woken = threading.Event()
    seen: list[tuple[str, int]] = []

    def step() -> bool:
        steps.append(threading.current_thread().name)
        return True

    def on_wake() -> None:
        seen.append((threading.current_thread().name, len(steps)))
        woken.set()

    loop = ControlLoop(LONG_PERIOD_S, step, on_wake=on_wake)
    loop.start()
    try:
        for _ in range(3):
            woken.clear()
            loop.wake()
            assert woken.wait(5.0), 'on_wake did not run'
    finally:
        loop.stop()
    assert steps == ['dxl_io'], 'one step only: every wake ran between the first two'
    assert [name for name, _ in seen] == ['dxl_io'] * 3
    assert all(n == 1 for _, n in seen)
    assert not loop.running


def test_stop_ends_the_wait_for_the_next_step() -> None:
    loop = ControlLoop(LONG_PERIOD_S, lambda: True)
    loop.start()
    loop.stop()  # joins with a 5 s limit, under the 10 s period
    assert not loop.running


def test_an_overrun_counts_the_next_start_as_late_as_it_is() -> None:
    """A step that runs four periods long makes the next start three periods late: the
    restarted schedule must not hide it (a loaded machine only adds lateness)."""
    period, calls = 0.05, []
    finished = threading.Event()

    def step() -> bool:
        calls.append(1)
        if len(calls) == 1:
            finished.wait(4 * period)  # runs long: nobody sets it
        if len(calls) == 3:
            finished.set()
            return False
        return True

    loop = ControlLoop(period, step)
    loop.start()
    try:
        assert finished.wait(10.0), 'the loop did not run three steps'
    finally:
        loop.stop()
    assert loop.overruns >= 1
    assert loop.late_max_s >= 3 * period - 1e-3
    assert loop.late_over_5ms >= 1
