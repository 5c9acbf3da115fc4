"""GapMeter: the gaps of a loop over a threshold, with when they happened."""

from __future__ import annotations

import pytest

from hexapod_description.gaps import Gap, GapMeter


def test_only_gaps_over_the_threshold_are_events_and_the_longest_is_kept() -> None:
    meter = GapMeter(0.02)
    for now in (10.0, 10.005, 10.010, 10.060, 10.065, 10.095):
        meter.tick(now)
    assert meter.count == 2
    assert [round(g.length, 3) for g in meter.recent()] == [0.05, 0.03]
    assert meter.recent()[0].start == pytest.approx(10.010)
    assert meter.max_s == pytest.approx(0.05)


def test_unread_returns_each_event_once() -> None:
    meter = GapMeter(0.01)
    meter.tick(0.0)
    meter.tick(0.1)
    assert meter.unread() == [Gap(0.1, pytest.approx(0.1))]
    assert meter.unread() == []
    meter.tick(0.3)
    assert [g.end for g in meter.unread()] == [0.3]
    assert meter.count == 2


def test_restart_forgets_the_last_tick_so_a_pause_on_purpose_is_no_gap() -> None:
    meter = GapMeter(0.01)
    meter.tick(0.0)
    meter.restart()
    assert meter.tick(5.0) == 0.0
    assert meter.count == 0


def test_observe_takes_spans_measured_elsewhere_and_the_history_is_bounded() -> None:
    meter = GapMeter(0.01, keep=3)
    for k in range(5):
        meter.observe(float(k), 0.02 + k * 0.001)
    assert meter.count == 5
    assert [g.end for g in meter.recent()] == [2.0, 3.0, 4.0]
    assert meter.max_s == pytest.approx(0.024)
    meter.observe(5.0, 0.05, (0.04, 0.01))
    meter.observe(6.0, 0.005, (9.0,))  # under the threshold: neither it nor its detail
    assert meter.recent()[-1].detail == (0.04, 0.01) and meter.recent()[-1].end == 5.0


def test_a_threshold_that_is_not_positive_is_refused() -> None:
    with pytest.raises(ValueError, match='threshold_s'):
        GapMeter(0.0)
