"""training.stairs_frontier: a course's shake read at one speed, from its runs' line."""

from __future__ import annotations

import json
import logging
import math

import pytest

from training.stairs_frontier import frontier, main


def _report(runs: list[tuple[float, float, bool]]) -> dict:
    return {'courses': {'stairs_up': {'policy': {'runs': [
        {'seed': k, 'success': ok, 'mean_forward_speed': v, 'torso_osc': osc}
        for k, (v, osc, ok) in enumerate(runs)]}}}}


def test_the_line_through_the_successful_runs_is_read_at_the_speed() -> None:
    # osc = 2 v + 0.05 on the runs that arrived; a stalled run (slow, calm) is left out
    runs = [(v, 2.0 * v + 0.05, True) for v in (0.09, 0.10, 0.12, 0.13, 0.14)]
    line = frontier(_report(runs + [(0.015, 0.2, False)]), 'stairs_up', 0.139)
    assert line is not None and line.runs == 5
    assert line.slope == pytest.approx(2.0)
    assert line.osc_at_speed == pytest.approx(2.0 * 0.139 + 0.05)
    assert line.mean_speed == pytest.approx(0.116)


def test_too_few_runs_or_one_speed_fit_no_line_and_no_runs_give_none() -> None:
    few = frontier(_report([(0.1, 0.3, True)] * 3), 'stairs_up', 0.139)
    assert few is not None and math.isnan(few.osc_at_speed) and few.mean_osc == 0.3
    same = frontier(_report([(0.1, 0.3, True)] * 6), 'stairs_up', 0.139)
    assert same is not None and math.isnan(same.slope)
    assert frontier(_report([(0.01, 0.2, False)]), 'stairs_up', 0.139) is None
    assert frontier(_report([(0.1, 0.3, True)]), 'stairs_down', 0.139) is None


def test_the_command_line_reports_against_the_baseline(tmp_path, caplog) -> None:
    path = tmp_path / 'stairs10_up.json'
    path.write_text(json.dumps(_report([(v, 2.0 * v, True) for v in (0.1, 0.12, 0.14, 0.16)])))
    empty = tmp_path / 'empty.json'
    empty.write_text(json.dumps({'courses': {}}))
    with caplog.at_level(logging.INFO, logger='training.stairs_frontier'):
        assert main([str(path), str(empty), '--speed', '0.15', '--baseline-osc', '0.4']) == 0
    assert '0.3000 (25.0 % below the baseline)' in caplog.text
    assert 'no successful stairs_up run' in caplog.text
    caplog.clear()
    with caplog.at_level(logging.INFO, logger='training.stairs_frontier'):
        assert main([str(path)]) == 0  # the ascent baseline's own: 0.278 at 0.139 m/s
    assert '0.2780 (12.4 % below the baseline)' in caplog.text
    caplog.clear()
    with caplog.at_level(logging.INFO, logger='training.stairs_frontier'):
        assert main([str(path), '--baseline-osc', '0.2']) == 0
    assert '(39.0 % above the baseline)' in caplog.text
