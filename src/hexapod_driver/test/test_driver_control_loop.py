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
