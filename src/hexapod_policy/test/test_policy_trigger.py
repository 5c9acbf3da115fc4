"""StepTrigger: which samples and timer ticks are control steps, on exact jittered times."""

import numpy as np
import pytest

from hexapod_policy.trigger import StepTrigger

PERIOD = 0.02


def run(trigger: StepTrigger, events: list[tuple[str, float]]) -> list[float]:
    """Feed ('sample' | 'timer', time) events; return the times that stepped."""
    steps = []
    for kind, t in events:
        go = trigger.on_sample(t) if kind == 'sample' else trigger.on_timer(t)
        if go:
            trigger.stepped(t)
            steps.append(t)
    return steps


def late_ticks(n: int, seed: int = 0) -> list[float]:
    """Timer callbacks at each period boundary, each run 0-3 ms late (a busy executor)."""
    rng = np.random.default_rng(seed)
    return [k * PERIOD + rng.uniform(0.0, 0.003) for k in range(1, n + 1)]


def test_without_samples_every_late_timer_tick_steps() -> None:
    """In safe with no joint_states the node must still command at 50 Hz: a tick slightly
    under one period after the previous (late) one is not a double step."""
    trigger = StepTrigger(PERIOD, on_samples=True)
    ticks = late_ticks(500)
    steps = run(trigger, [('timer', t) for t in ticks])
    assert steps == ticks


def test_timer_mode_steps_on_every_tick_and_ignores_samples() -> None:
    trigger = StepTrigger(PERIOD, on_samples=False)
    events = [('sample', k * PERIOD + 0.001) for k in range(10)]
    events += [('timer', t) for t in late_ticks(10)]
    assert run(trigger, sorted(events, key=lambda e: e[1])) == late_ticks(10)


def test_samples_at_twice_the_rate_are_decimated_to_one_step_per_period() -> None:
    trigger = StepTrigger(PERIOD, on_samples=True)
    samples = [('sample', k * PERIOD / 2) for k in range(200)]
    steps = run(trigger, samples)
    assert np.allclose(np.diff(steps), PERIOD)


def test_timer_waits_while_samples_flow_then_takes_over_after_one_armed_tick() -> None:
    trigger = StepTrigger(PERIOD, on_samples=True)
    events = []
    for k in range(1, 11):  # samples at each period, ticks 5 ms later
        events += [('sample', k * PERIOD), ('timer', k * PERIOD + 0.005)]
    steps = run(trigger, events)
    assert steps == [k * PERIOD for k in range(1, 11)]  # the timer never doubled a step
    # Samples stop after 0.2 s: the tick 1.25 periods after the last step waits, the one at
    # 2.25 (past 1.5) arms, the next one steps, and then every tick.
    ticks = [k * PERIOD + 0.005 for k in range(11, 20)]
    steps = run(trigger, [('timer', t) for t in ticks])
    assert steps == ticks[2:]
    assert steps[0] - 10 * PERIOD == pytest.approx(3 * PERIOD + 0.005)


def test_a_sample_waiting_behind_the_first_overdue_tick_still_triggers_the_step() -> None:
    """After a stall the due timer runs before the queued sample: it only arms."""
    trigger = StepTrigger(PERIOD, on_samples=True)
    assert run(trigger, [('sample', PERIOD)]) == [PERIOD]
    stalled = PERIOD + 0.2
    assert run(trigger, [('timer', stalled), ('sample', 2 * PERIOD)]) == [2 * PERIOD]


def test_a_reset_steps_on_the_next_tick() -> None:
    trigger = StepTrigger(PERIOD, on_samples=True)
    run(trigger, [('sample', 1.0)])
    assert not trigger.on_timer(1.001)
    trigger.reset()
    assert trigger.on_timer(0.0)


def test_zero_or_repeated_stamps_never_trigger_and_are_counted() -> None:
    """A driver that does not stamp its samples: the timer steps, and the count says why."""
    trigger = StepTrigger(PERIOD, on_samples=True)
    assert run(trigger, [('sample', 0.0)] * 5) == []
    assert trigger.stale_stamps == 5
    assert run(trigger, [('sample', 1.0), ('sample', 1.0), ('sample', 0.99)]) == [1.0]
    assert trigger.stale_stamps == 7


def test_after_a_reset_earlier_stamps_trigger_again() -> None:
    trigger = StepTrigger(PERIOD, on_samples=True)
    assert run(trigger, [('sample', 5.0)]) == [5.0]
    trigger.reset()  # the sim was reset: its clock starts again at 0
    assert run(trigger, [('sample', 0.02), ('sample', 0.04)]) == [0.02, 0.04]
    assert trigger.stale_stamps == 0
