"""When policy_node steps: on each new joint_states sample, or on its own timer.

Pure and clock-free (times are arguments), so the decisions are tested with exact,
jittered sequences instead of a loaded machine.

With ``loop_trigger: joint_states`` a new sample starts a step (a faster driver is
decimated); the timer is a watchdog that takes over when samples stop, so a missing input
still reaches the supervisor. With ``loop_trigger: timer`` every tick steps.
"""

from __future__ import annotations

#: A sample starts a step only if the previous triggering sample is at least this many
#: control periods older (by stamp): a faster driver is decimated, jitter tolerated.
MIN_TRIGGER_PERIODS = 0.75
#: After a sample-triggered step the timer waits this many periods before stepping (the
#: next sample is due at one; waiting one would race it and answer it twice).
WATCHDOG_PERIODS = 1.5
#: Once the timer has taken over, a tick steps unless the previous step is younger than
#: this many periods. A timer tick runs a little late, so the next one often comes slightly
#: under one period after the step it made; demanding a whole period dropped every such
#: tick (31 Hz instead of 50 in ``safe`` without samples).
TAKEOVER_MIN_PERIODS = 0.5


class StepTrigger:
    """Decides, per sample or timer tick, whether this is a control step."""

    def __init__(self, control_period: float, on_samples: bool) -> None:
        self.period = control_period
        self.on_samples = on_samples
        self._last_step: float | None = None
        self._last_trigger_stamp: float | None = None
        self._by_sample = False
        self._armed = False
        #: Samples whose stamp was zero or not newer than the last triggering one: they
        #: cannot start a step, so a driver that does not stamp leaves the loop to the
        #: watchdog timer (up to 1.5 periods late). Counted for the diagnostics.
        self.stale_stamps = 0

    @property
    def last_trigger_stamp(self) -> float | None:
        """Stamp (s) of the sample that started the latest sample-triggered step."""
        return self._last_trigger_stamp

    def reset(self) -> None:
        """Forget the previous step and sample (the clock jumped back: a sim reset's new
        samples are stamped earlier than the old ones and must trigger again)."""
        self._last_step = None
        self._last_trigger_stamp = None

    def stepped(self, now: float) -> None:
        """Record that a step ran at ``now`` (whoever started it)."""
        self._last_step = now

    def on_sample(self, stamp: float) -> bool:
        """A valid joint_states sample stamped ``stamp`` arrived: step now?"""
        if not self.on_samples:
            return False
        if stamp <= 0.0 or (self._last_trigger_stamp is not None
                            and stamp <= self._last_trigger_stamp):
            self.stale_stamps += 1
            return False
        if (self._last_trigger_stamp is not None
                and stamp - self._last_trigger_stamp < MIN_TRIGGER_PERIODS * self.period):
            return False
        self._last_trigger_stamp = stamp
        self._by_sample, self._armed = True, False
        return True

    def on_timer(self, now: float) -> bool:
        """The control timer fired at ``now``: step now?"""
        if not self.on_samples or self._last_step is None:
            return True
        age = now - self._last_step
        if not self._by_sample:
            return age >= TAKEOVER_MIN_PERIODS * self.period - 1e-9
        if age < WATCHDOG_PERIODS * self.period - 1e-9:
            self._armed = False
            return False
        if not self._armed:
            # The executor serves due timers before ready subscriptions: after a stall of
            # this process the sample may be waiting behind this very callback. Take over
            # one tick later, if it still has not come.
            self._armed = True
            return False
        self._by_sample = False
        return True
