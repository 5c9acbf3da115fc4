"""Report figures of the make-sim scenario against hand-computed values."""

import math

import numpy as np
import pytest

from hexapod_bringup.scenario import (DEFAULT_PROFILE, Recording, Segment, command_at,
                                      compute_report, moving_average, profile_duration,
                                      segment_speeds)


def test_profile_covers_forward_lateral_turn_stop_in_about_30_s() -> None:
    names = [s.name for s in DEFAULT_PROFILE]
    assert names[1:] == ['forward', 'lateral', 'turn', 'stop']
    assert 25.0 <= profile_duration(DEFAULT_PROFILE) <= 35.0
    assert command_at(DEFAULT_PROFILE, 3.0) == (0.1, 0.0, 0.0)
    assert command_at(DEFAULT_PROFILE, 1e6) == (0.0, 0.0, 0.0)


def test_moving_average_keeps_length_and_constants() -> None:
    x = np.stack([np.full(50, 2.0), np.arange(50.0)], axis=1)
    y = moving_average(x, 5)
    assert y.shape == x.shape
    np.testing.assert_allclose(y[:, 0], 2.0)
    np.testing.assert_allclose(y[10:40, 1], x[10:40, 1])


def _walk(vx_meas: float, roll_amp: float, n: int = 500, dt: float = 0.02) -> Recording:
    rec = Recording()
    profile = (Segment('forward', n * dt, vx=0.1),)
    for k in range(n):
        t = k * dt
        roll = roll_amp * math.sin(2 * math.pi * t)
        rec.append(t, command_at(profile, t), (vx_meas * t, 0.0, 0.13),
                   (vx_meas, 0.0, 0.0, roll, 0.0), 1.0)
    return rec


def test_tracking_error_distance_and_oscillation() -> None:
    report = compute_report(_walk(vx_meas=0.08, roll_amp=0.3))
    assert report['vx_rmse'] == pytest.approx(0.02, abs=1e-9)
    assert report['vy_rmse'] == pytest.approx(0.0, abs=1e-12)
    assert report['distance_m'] == pytest.approx(0.08 * 499 * 0.02, rel=1e-6)
    # RMS of a sine is amplitude / sqrt(2); pitch is zero, so torso_osc is the roll RMS.
    assert report['torso_osc'] == pytest.approx(0.3 / math.sqrt(2), rel=1e-3)
    assert report['fell'] is False


def test_fall_is_detected_with_its_time() -> None:
    rec = _walk(0.1, 0.0)
    for k in range(300, len(rec.t)):
        rec.pos[k] = (rec.pos[k][0], 0.0, 0.03)
    report = compute_report(rec)
    assert report['fell'] is True
    assert report['fall_time_s'] == pytest.approx(300 * 0.02)


def test_too_few_samples_is_an_error() -> None:
    with pytest.raises(ValueError):
        compute_report(Recording())


def test_segment_speeds_average_each_segment_after_its_settling_time() -> None:
    profile = (Segment('stand', 4.0), Segment('forward', 6.0, vx=0.1))
    rec = Recording()
    for k in range(500):
        t = k * 0.02
        vx = 0.0 if t < 4.0 else (0.3 if t < 6.0 else 0.08)  # a transient, then steady
        rec.append(t, command_at(profile, t), (0.0, 0.0, 0.13), (vx, 0.01, 0.0, 0.0, 0.0), 1.0)
    stand, forward = segment_speeds(rec, profile, skip_s=2.0)
    assert stand['command'] == [0.0, 0.0, 0.0] and forward['command'] == [0.1, 0.0, 0.0]
    assert stand['measured'] == pytest.approx([0.0, 0.01, 0.0])
    assert forward['measured'] == pytest.approx([0.08, 0.01, 0.0])  # the transient skipped
    short = segment_speeds(rec, (Segment('blip', 0.1), Segment('rest', 100.0)), skip_s=2.0)
    assert short[0]['measured'] is not None  # a short segment keeps its second half
    assert segment_speeds(Recording(), profile)[0]['measured'] is None


def test_heading_hold_steers_back_to_the_centre_line_within_its_limit() -> None:
    from hexapod_bringup.scenario import HeadingHold

    op = HeadingHold()
    assert op.command((0.15, 0.0, 0.0), 0.0, 0.0) == (0.15, 0.0, 0.0)  # on the line
    # left of the line (y > 0), heading +x: turn right, by 1.5 x atan(0.1)
    assert op.command((0.15, 0.0, 0.0), 0.1, 0.0)[2] == pytest.approx(-1.5 * math.atan(0.1))
    # on the line but turned left: turn back right; far off: at most 0.3 rad/s
    assert op.command((0.15, 0.0, 0.0), 0.0, 0.1)[2] == pytest.approx(-0.15)
    assert op.command((0.15, 0.0, 0.0), -3.0, 0.0)[2] == pytest.approx(0.3)
    # the profile's own yaw rate is kept; a heading across +-pi wraps the short way
    assert op.command((0.0, 0.0, 0.2), 0.0, 0.0)[2] == pytest.approx(0.2)
    assert op.command((0.0, 0.0, 0.0), 0.0, 2 * math.pi - 0.1)[2] == pytest.approx(0.15)
    assert op.command((0.0, 0.0, 0.0), 0.0, math.pi - 0.05)[2] == pytest.approx(-0.3)
