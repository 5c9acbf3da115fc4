"""First physical proof: the position baseline (RTMG -> joint PD at physics rate) walks.

MuJoCo only, no ROS: the RTMG's references drive ``SimCore``'s joint PD (Kp 50, Kd 0.5,
torques clipped to the servo limit) on ``scene_flat.xml`` for 10 s of sim time.
"""

import math

import numpy as np
import pytest

from hexapod_description.constants import HOME_TORSO_HEIGHT
from hexapod_description.frames import yaw_of
from hexapod_rtmg.generator import Rtmg
from hexapod_sim_bridge.sim_core import SimConfig, SimCore

DURATION_S = 10.0
#: The torso may sag under the PD's steady-state error but never approach the ground.
HEIGHT_FLOOR = 0.6 * HOME_TORSO_HEIGHT


def walk(command: tuple[float, float, float]) -> dict:
    sim = SimCore(SimConfig(scene='flat', kp=50.0, kd=0.5))
    rtmg = Rtmg(num=1)
    cmd = np.array([command], dtype=np.float64)
    start = sim.ground_truth()
    min_height, yaw, prev = math.inf, 0.0, yaw_of(start.orientation)
    for _ in range(int(round(DURATION_S / sim.config.control_period))):
        ref = rtmg.step(cmd, sim.config.control_period)
        sim.apply_position(ref.q_ref[0], ref.qd_ref[0])
        sim.step_control_period()
        truth = sim.ground_truth()
        min_height = min(min_height, float(truth.position[2]))
        now = yaw_of(truth.orientation)
        yaw += math.remainder(now - prev, 2 * math.pi)  # unwrapped heading change
        prev = now
    end = sim.ground_truth()
    c, s = math.cos(yaw_of(start.orientation)), math.sin(yaw_of(start.orientation))
    dx, dy = (end.position[:2] - start.position[:2])
    return {'forward': c * dx + s * dy, 'left': -s * dx + c * dy, 'yaw': yaw,
            'min_height': min_height}


@pytest.mark.slow
def test_forward_0p1_m_s_for_10_s() -> None:
    r = walk((0.1, 0.0, 0.0))
    assert r['forward'] >= 0.8, r
    assert abs(r['left']) < 0.15, r
    assert abs(math.degrees(r['yaw'])) < 10.0, r
    assert r['min_height'] > HEIGHT_FLOOR, r


@pytest.mark.slow
def test_lateral_0p05_m_s_for_10_s() -> None:
    r = walk((0.0, 0.05, 0.0))
    assert r['left'] >= 0.8 * 0.5, r
    assert abs(r['forward']) < 0.1, r
    assert abs(math.degrees(r['yaw'])) < 10.0, r
    assert r['min_height'] > HEIGHT_FLOOR, r


@pytest.mark.slow
def test_turning_0p3_rad_s_for_10_s() -> None:
    r = walk((0.0, 0.0, 0.3))
    assert r['yaw'] >= 0.8 * 3.0, r
    assert math.hypot(r['forward'], r['left']) < 0.15, r
    assert r['min_height'] > HEIGHT_FLOOR, r
