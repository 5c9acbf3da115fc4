"""``HilSim`` and the servo model without ROS and without the wall clock.

The simulator is built but not started: each test steps the physics itself
(:meth:`HilSim.step`) and writes the servos' control table as the wire would
(:meth:`EmulatedServo.write`, the emulator's own write path), so nothing here depends on
how fast the machine is.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
import pytest

from hexapod_description.constants import JOINT_NAMES, TORQUE_LIMIT, VELOCITY_LIMIT
from hexapod_driver import protocol as p
from hexapod_hil.hil_core import HilConfig, HilSim


def _write(servo, name: str, value: int) -> None:
    item = p.X_SERIES[name]
    assert servo.write(item.address, item.encode(value)) == p.StatusError.NONE


@pytest.fixture(scope='module')
def sim(tmp_path_factory: pytest.TempPathFactory) -> HilSim:
    tmp = pathlib.Path(tmp_path_factory.mktemp('hil'))
    return HilSim(HilConfig(dxl_link=tmp / 'dxl', imu_link=tmp / 'ebimu'))


def _arm(sim: HilSim, goal: int = 0) -> None:
    """Current mode, torque on, the same Goal Current on every servo (raw units)."""
    for servo in sim.bus.servos.values():
        _write(servo, 'torque_enable', 0)
        _write(servo, 'operating_mode', p.OperatingMode.CURRENT)
        _write(servo, 'torque_enable', 1)
        _write(servo, 'goal_current', goal)


def test_a_motor_is_driven_only_with_torque_on_in_current_mode_and_within_its_limit(sim):
    model = sim.servos
    dxl_id = model.ids[0]
    servo = sim.bus.servos[dxl_id]
    _write(servo, 'torque_enable', 0)
    _write(servo, 'operating_mode', p.OperatingMode.CURRENT)
    _write(servo, 'goal_current', 100)
    assert servo.drive() == 0, 'torque off: the motor is limp whatever Goal Current holds'
    _write(servo, 'torque_enable', 1)
    assert servo.drive() == 100
    limit = servo.get('current_limit')
    _write(servo, 'goal_current', -limit)
    assert servo.drive() == -limit
    _write(servo, 'torque_enable', 0)
    _write(servo, 'operating_mode', p.OperatingMode.POSITION)
    _write(servo, 'torque_enable', 1)
    assert servo.drive() == 0, 'position mode is not modelled: no current'
    _write(servo, 'torque_enable', 0)


def test_current_to_torque_follows_the_joint_map_and_the_envelope(sim):
    model = sim.servos
    raw = np.resize([200, -350], len(JOINT_NAMES))
    still = model.torque(raw, np.zeros(len(JOINT_NAMES)))
    expected = model.joints.joint_rate(model.units.current_to_torque(raw))
    np.testing.assert_allclose(still, np.clip(expected, -TORQUE_LIMIT, TORQUE_LIMIT))
    assert np.all(still != 0)
    # At the velocity limit, a torque that pushes on along the motion is gone; one that
    # brakes is kept.
    along = model.torque(raw, np.sign(still) * VELOCITY_LIMIT)
    against = model.torque(raw, -np.sign(still) * VELOCITY_LIMIT)
    np.testing.assert_allclose(along, 0.0, atol=1e-9)
    np.testing.assert_allclose(against, still)


def test_present_values_round_trip_to_what_the_driver_reads(sim):
    model = sim.servos
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, len(JOINT_NAMES))
    qd = rng.uniform(-3.0, 3.0, len(JOINT_NAMES))
    tau = rng.uniform(-1.0, 1.0, len(JOINT_NAMES))
    position, velocity, current = model.present(q, qd, tau)
    u, j = model.units, model.joints
    np.testing.assert_allclose(j.joint_position(u.position_to_rad(position)), q,
                               atol=2 * np.pi / 4096)
    np.testing.assert_allclose(j.joint_rate(u.velocity_to_rad_s(velocity)), qd,
                               atol=u.velocity_unit_rpm * 2 * np.pi / 60)
    np.testing.assert_allclose(j.joint_rate(u.current_to_torque(current)), tau,
                               atol=u.current_unit * u.torque_constant)


def test_an_unarmed_robot_sags_onto_its_belly(sim):
    _arm(sim, goal=0)
    for servo in sim.bus.servos.values():
        _write(servo, 'torque_enable', 0)
    start = sim.ground_truth().position[2]
    for _ in range(int(1.0 / sim.timestep)):
        sim.step()
    assert sim.ground_truth().position[2] < min(start, 0.06)


def test_a_push_kicks_the_torso_at_the_next_step_once(sim):
    before = sim.ground_truth().linear_velocity_world.copy()
    sim.push((0.0, 0.8, 0.0))
    sim.step()
    kicked = sim.ground_truth().linear_velocity_world
    assert kicked[1] - before[1] > 0.5, (before, kicked)
    # Applied once: the next steps only decay it (the robot lies on the ground).
    sim.step()
    assert sim.ground_truth().linear_velocity_world[1] < kicked[1]


@pytest.mark.parametrize('bad', [(0.0, float('nan'), 0.0), (1.0, 2.0), 'sideways'])
def test_a_malformed_push_is_refused_and_changes_nothing(sim, bad):
    with pytest.raises(ValueError, match='push'):
        sim.push(bad)
    for _ in range(20):
        sim.step()
    settled = sim.ground_truth().linear_velocity_world.copy()
    sim.step()
    assert np.abs(sim.ground_truth().linear_velocity_world - settled).max() < 0.05


def test_a_missing_servo_is_reported_by_the_fault_switch(sim):
    faults = sim.set_missing_ids([7])
    assert faults.missing_ids == frozenset({7})
    assert sim.set_missing_ids([]).missing_ids == frozenset()


def test_a_physics_step_held_up_is_recorded_as_a_stall_with_its_length(tmp_path):
    """The bus lock held for 200 ms (as a slow reply would) holds the physics step that
    needs it: the step and the loop gap show most of them (the step began waiting within
    the physics period of the lock's taking, unless the host held the thread longer)."""
    sim = HilSim(HilConfig(dxl_link=tmp_path / 'dxl', imu_link=tmp_path / 'ebimu'))
    sim.start()
    try:
        while sim.stats.steps < 10:
            time.sleep(0.01)
        with sim.bus._lock:
            time.sleep(0.2)
        steps = sim.stats.steps
        while sim.stats.steps < steps + 10:
            time.sleep(0.01)
    finally:
        sim.stop()
    assert max(g.length for g in sim.slow_steps.recent()) >= 0.1
    assert sim.loop_gaps.max_s >= 0.1
    assert sim.slow_steps.count >= 1
