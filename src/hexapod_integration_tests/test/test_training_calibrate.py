"""The command map of ``training.calibrate``: its fit, its torch twin, its ONNX."""

import dataclasses
import json

import numpy as np
import pytest

from training.calibrate import (BESIDE, BOTH, CROSS, PAIRS, CommandMap, PiecewiseLinear,
                                blend_robots, fit, fitting_commands)
from training.config import CalibrationConfig

CFG = CalibrationConfig()


def robot(mapped: np.ndarray) -> np.ndarray:
    """A robot whose every axis has a dead zone that vanishes once another axis moves, a
    gain off one that another moving axis changes, and a yaw from strafing and walking."""
    dead, gain = np.array([0.02, 0.025, 0.07]), np.array([1.05, 0.95, 1.0])
    s = np.clip(np.abs(mapped) / np.array([0.06, 0.03, 0.15]), 0, 1)
    others = np.stack([np.maximum(s[:, 1], s[:, 2]), np.maximum(s[:, 0], s[:, 2]),
                       np.maximum(s[:, 0], s[:, 1])], axis=1)
    out = np.sign(mapped) * np.maximum(np.abs(mapped) - dead * (1 - others), 0.0) * gain
    out[:, 1] *= np.where(mapped[:, 1] < 0, 0.9, 1.0)  # strafes right slower than left
    # and slower along one diagonal (forward-left, backward-right) than the other
    out[:, 1] *= np.where(mapped[:, 0] * mapped[:, 1] > 0, 1.0 - 0.5 * s[:, 0], 1.0)
    out[:, 0] *= 1.0 - 0.3 * s[:, 1]  # walks forward slower beside a strafe ...
    out[:, 2] *= 1.0 + 0.3 * s[:, 0]  # ... and turns faster beside a walk
    # a yaw from the strafe and the walk it makes, and a sideways drift walking straight
    out[:, 2] += -0.25 * out[:, 1] + 0.05 * np.abs(out[:, 0])
    out[:, 1] += 0.06 * out[:, 0]
    # and a yaw of the diagonal walk that neither of its parts has, larger to the left
    out[:, 2] += 0.025 * np.minimum(s[:, 0], s[:, 1]) * np.where(mapped[:, 1] > 0, 1.0, -0.6)
    return out


def test_the_fit_inverts_the_dead_zones_alone_and_beside_a_moving_axis() -> None:
    # headroom past the training range: this robot needs 0.2 m/s asked to strafe 0.1
    cfg = dataclasses.replace(CFG, iterations=10, limits=(0.3, 0.3, 0.7))
    cmap, history = fit(lambda m, c: robot(m(c)), cfg)
    assert history[0]['within_alone'] < 0.5  # uncalibrated: most commands miss
    commands = fitting_commands(cfg)
    rng = np.random.default_rng(1)  # and commands it was not fitted on
    others = rng.uniform([-0.2, -0.1, -0.5], [0.2, 0.1, 0.5], (40, 3))
    others[:20] *= np.eye(3)[rng.integers(0, 3, 20)]  # half of them along one axis
    for c in (commands, others):
        achieved = robot(cmap(c))
        tolerance = np.maximum(0.1 * np.abs(c), [0.01, 0.01, 0.03])
        assert (np.abs(achieved - c) <= tolerance + 0.01).all(), np.abs(achieved - c).max(0)
    translation = (commands[:, 2] == 0) & (np.count_nonzero(commands, axis=1) == 1)
    assert np.abs(robot(cmap(commands[translation]))[:, 2]).max() < 0.01
    forward = translation & (commands[:, 0] != 0)
    assert np.abs(robot(cmap(commands[forward]))[:, 1]).max() < 0.005  # no sideways drift
    diagonal = rng.uniform([0.06, 0.03, 0.0], [0.2, 0.1, 0.0], (20, 3)) * rng.choice(
        [-1.0, 1.0], (20, 3))  # walking and strafing at once, not fitted on: no turn
    assert np.abs(robot(cmap(diagonal))[:, 2]).max() < 0.01
    assert np.abs(robot(CommandMap(cmap.alone, cmap.beside, cmap.both, cmap.offset, {
        key: PiecewiseLinear(f.knots, tuple(0.0 for _ in f.knots))
        for key, f in cmap.cross.items()}, cmap.blend)(diagonal))[:, 2]).max() > 0.015
    mirror = robot(cmap(np.array([[0.0, 0.08, 0.0], [0.0, -0.08, 0.0]])))[:, 1]
    assert abs(mirror[0] + mirror[1]) < 0.05 * 0.08  # the asymmetry evened out


def test_torch_twin_and_json_round_trip_match_the_numpy_map() -> None:
    torch = pytest.importorskip('torch')  # the twin is what the ONNX export traces

    def pl(*pairs: tuple[float, float]) -> PiecewiseLinear:
        return PiecewiseLinear(tuple(k for k, _ in pairs), tuple(v for _, v in pairs))
    rng = np.random.default_rng(0)
    ends = (0.2, 0.1, 0.5)

    def odd(end: float, gain: float) -> PiecewiseLinear:  # through 0, a gain either side
        return pl((-end, -end * gain * rng.uniform(0.9, 1.1)), (0.0, 0.0), (end / 2, end / 2),
                  (end, end * gain))
    yaw = pl((-0.5, -0.55), (-0.1, -0.18), (0.0, 0.0), (0.1, 0.18), (0.5, 0.55))
    cmap = CommandMap(
        (odd(0.2, 1.05), odd(0.1, 1.3), yaw),
        {key: odd(ends[key[0]], rng.uniform(0.8, 1.2)) for key in BESIDE},
        {key: odd(ends[key[0]], rng.uniform(0.8, 1.2)) for key in BOTH},
        {(i, j): pl((-ends[j], rng.uniform(-0.03, 0.03)), (0.0, 0.0),
                    (ends[j], rng.uniform(-0.03, 0.03))) for i, j in PAIRS},
        {(i, sk): pl((-0.2, rng.uniform(-0.03, 0.03)), (0.0, 0.0), (0.2, rng.uniform(-0.03, 0.03)))
         for i, sk in CROSS},
        (0.06, 0.03, 0.15))
    commands = rng.uniform([-0.3, -0.15, -0.7], [0.3, 0.15, 0.7], (500, 3))  # past the ends
    commands[:100] *= np.eye(3)[rng.integers(0, 3, 100)]
    expected = cmap(commands)
    got = cmap.torch(torch.from_numpy(commands)).numpy()
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(CommandMap.from_json(cmap.to_json())(commands), expected,
                               atol=1e-5)
    assert cmap(np.zeros(3)) == pytest.approx([0.0, 0.0, 0.0])
    for axis in range(3):  # continuous where another axis's sign, and so its maps, flip
        at = np.array([0.12, 0.05, 0.3])
        at[axis] = 1e-7
        flipped = at.copy()
        flipped[axis] = -1e-7
        np.testing.assert_allclose(cmap(at), cmap(flipped), atol=1e-5)


def test_a_map_of_an_older_form_is_refused_with_the_reason() -> None:
    for old in ({'alone': [], 'moving': [], 'wz_from_vx': {}, 'wz_from_vy': {}},
                {'alone': [], 'beside': {}, 'offset': {}},
                {'alone': [], 'beside': {}, 'both': [], 'offset': {}}):
        with pytest.raises(ValueError, match='older form'):
            CommandMap.from_json(json.dumps({**old, 'blend': [0.06, 0.03, 0.15]}))
    # a map written before the offsets beside both others existed reads with them at zero
    cmap = CommandMap.identity(CFG)
    before = json.loads(cmap.to_json())
    del before['cross']
    commands = np.random.default_rng(2).uniform(-0.2, 0.2, (50, 3))
    np.testing.assert_allclose(CommandMap.from_json(json.dumps(before))(commands),
                               cmap(commands))


def test_the_fit_weighs_the_nominal_robot_against_the_randomised_mean() -> None:
    nominal = np.array([[0.10, 0.0, 0.0], [0.0, 0.05, 0.0]])
    randomized = np.array([[0.08, 0, 0], [0.10, 0, 0], [0, 0.03, 0], [0, 0.05, 0]], float)
    two = dataclasses.replace(CFG, robots=2)
    np.testing.assert_allclose(blend_robots(nominal, randomized, two),
                               [[0.095, 0, 0], [0, 0.045, 0]])
    np.testing.assert_allclose(
        blend_robots(nominal, randomized, dataclasses.replace(two, nominal_weight=0.25)),
        [[0.0925, 0, 0], [0, 0.0425, 0]])
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match='nominal_weight'):
            dataclasses.replace(CFG, nominal_weight=bad)
