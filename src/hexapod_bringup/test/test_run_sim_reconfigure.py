"""``run_sim``'s operator repeats the driver's failed configure, re-arms a driver that a
start-up stall tripped before the profile, and enables the policy once the graph is up,
as a person would.

A managed node named ``driver_node`` (rclpy's LifecycleNode over real DDS) fails its
first configures the way the driver does when no servo answered (``unconfigured`` with an
error on ``/diagnostics``); :class:`~hexapod_bringup.run_sim.ScenarioNode` asks it to
configure and activate again, and gives up after ``RECONFIGURE_TRIES`` rounds.
"""

from __future__ import annotations

import itertools
import os
import time
from typing import Any, Callable

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from hexapod_bringup.graph import RECORDER_NAME
from hexapod_bringup.run_sim import RECONFIGURE_TRIES, ScenarioNode
from hexapod_description.diagnostics import DiagnosticsPublisher, Level, status_prefix

_counter = itertools.count()


class FlakyManaged(LifecycleNode):
    """A managed ``driver_node`` whose first ``failures`` configures fail."""

    def __init__(self, namespace: str, failures: int) -> None:
        super().__init__('driver_node', namespace=namespace)
        self.failures = failures
        self.configures = 0
        self.lifecycle = 'unconfigured'
        self.error = ''
        self._diagnostics = DiagnosticsPublisher(self)
        self.create_timer(0.1, self._publish_status)

    def on_configure(self, state: Any) -> TransitionCallbackReturn:
        self.configures += 1
        if self.configures <= self.failures:
            self.error = 'configure failed: no answer from ID 7'
            return TransitionCallbackReturn.FAILURE
        self.error, self.lifecycle = '', 'inactive'
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: Any) -> TransitionCallbackReturn:
        self.lifecycle = 'active'
        return TransitionCallbackReturn.SUCCESS

    def _publish_status(self) -> None:
        level = Level.ERROR if self.error and self.lifecycle == 'unconfigured' else Level.OK
        self._diagnostics.publish([self._diagnostics.status(
            'bus', level, self.error or self.lifecycle, {'lifecycle': self.lifecycle},
            'dynamixel:test')])


def _spin(executor: SingleThreadedExecutor, done: Callable[[], bool], limit_s: float) -> bool:
    deadline = time.monotonic() + limit_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return done()


@pytest.mark.parametrize('failures', [2, RECONFIGURE_TRIES + 2])
def test_a_failed_configure_is_repeated_a_bounded_number_of_times(failures: int):
    namespace = f'/reconfigure{os.getpid()}_{next(_counter)}'
    rclpy.init()
    managed = FlakyManaged(namespace, failures)
    scenario = ScenarioNode(reconfigure='driver_node', namespace=namespace)
    executor = SingleThreadedExecutor()
    for node in (managed, scenario):
        executor.add_node(node)
    try:
        managed.trigger_configure()  # the node's own start-up (driver.yaml's autostart)
        assert managed.lifecycle == 'unconfigured' and managed.error
        if failures <= RECONFIGURE_TRIES:
            assert _spin(executor, lambda: managed.lifecycle == 'active', 60.0), \
                (managed.configures, scenario.reconfigured)
            assert managed.configures == failures + 1
            assert scenario.reconfigured == failures
        else:
            assert _spin(executor, lambda: managed.configures == 1 + RECONFIGURE_TRIES, 60.0)
            # Given up: more statuses come, no more configures.
            _spin(executor, lambda: False, 2.0)
            assert managed.configures == 1 + RECONFIGURE_TRIES
            assert scenario.reconfigured == RECONFIGURE_TRIES
            assert managed.lifecycle == 'unconfigured'
    finally:
        executor.shutdown()
        scenario.destroy_node()
        managed.destroy_node()
        rclpy.try_shutdown()


class TrippingDriver(Node):
    """A ``driver_node`` whose bus status says ``safe`` (latched) until ``~/torque true``."""

    def __init__(self, namespace: str) -> None:
        super().__init__('driver_node', namespace=namespace)
        self.state = 'active'
        self.torque_requests = 0
        self._diagnostics = DiagnosticsPublisher(self)
        self.create_service(SetBool, '~/torque', self._on_torque)
        self.create_timer(0.1, self._publish_status)

    def trip(self) -> None:
        self.state = 'safe'

    def _on_torque(self, request: SetBool.Request, response: SetBool.Response):
        self.torque_requests += 1
        if request.data:
            self.state = 'active'
        response.success, response.message = True, f'torque {request.data}'
        return response

    def _publish_status(self) -> None:
        level = Level.ERROR if self.state == 'safe' else Level.OK
        self._diagnostics.publish([self._diagnostics.status(
            'bus', level, self.state, {'lifecycle': 'active', 'state': self.state},
            'dynamixel:test')])


def test_a_driver_tripped_before_the_profile_is_rearmed_a_bounded_number_of_times():
    namespace = f'/rearm{os.getpid()}_{next(_counter)}'
    rclpy.init()
    driver = TrippingDriver(namespace)
    scenario = ScenarioNode(rearm='driver_node/torque', namespace=namespace)
    executor = SingleThreadedExecutor()
    for node in (driver, scenario):
        executor.add_node(node)
    try:
        assert _spin(executor, lambda: bool(scenario.rec.events), 30.0), 'no first status'
        for round_ in range(1, RECONFIGURE_TRIES + 1):
            driver.trip()
            assert _spin(executor, lambda: driver.state == 'active', 30.0), round_
            assert driver.torque_requests == scenario.rearmed == round_
            assert _spin(executor, lambda: scenario.rec.events[-1]['state'] == 'active', 30.0)
        driver.trip()  # once more: given up, the run will show the trip

        def trips_seen() -> int:
            return [e['state'] for e in scenario.rec.events].count('safe')
        assert _spin(executor, lambda: trips_seen() == RECONFIGURE_TRIES + 1, 30.0), \
            trips_seen()
        _spin(executor, lambda: False, 2.0)  # and then nothing re-arms it
        assert driver.state == 'safe' and driver.torque_requests == RECONFIGURE_TRIES
        assert trips_seen() == RECONFIGURE_TRIES + 1
        assert scenario.t0 is None, 'the profile does not start while the driver is safe'
    finally:
        executor.shutdown()
        scenario.destroy_node()
        driver.destroy_node()
        rclpy.try_shutdown()


class WaitingGraph(Node):
    """A policy's ``~/enable`` (counting calls), and on request the simulator's odometry
    and the recorder's status that it has recorded it."""

    def __init__(self, namespace: str) -> None:
        super().__init__('policy_node', namespace=namespace)
        self.enables = 0
        self.odometry = self.recorded = False
        self.create_service(Trigger, '~/enable', self._on_enable)
        self._odom = self.create_publisher(Odometry, 'sim/odom', 10)
        self._recorder = DiagnosticsPublisher(self)
        self.create_timer(0.05, self._publish)

    def _on_enable(self, request: Trigger.Request, response: Trigger.Response):
        self.enables += 1
        response.success, response.message = True, 'active: enable requested'
        return response

    def _publish(self) -> None:
        if self.odometry:
            msg = Odometry()
            msg.header.stamp.sec = 5
            self._odom.publish(msg)
        topics = self.resolve_topic_name('sim/odom') if self.recorded else ''
        status = self._recorder.status('recording', Level.OK, 'recording',
                                       {'topics_recorded': topics}, 'mcap:test')
        status.name = f'{status_prefix(self.get_namespace(), RECORDER_NAME)}: recording'
        self._recorder.publish([status])


def test_the_operator_enables_the_policy_only_once_the_graph_is_up():
    """make sim's operator: no enable before this node has the simulator's odometry and
    the recorder has recorded it (a late match held the simulator up), then one."""
    namespace = f'/graphup{os.getpid()}_{next(_counter)}'
    rclpy.init()
    graph = WaitingGraph(namespace)
    scenario = ScenarioNode(enable='policy_node/enable', wait_for_recorder=True,
                            namespace=namespace)
    executor = SingleThreadedExecutor()
    for node in (graph, scenario):
        executor.add_node(node)
    try:
        _spin(executor, lambda: False, 1.5)  # three enable periods: the service is there
        assert graph.enables == 0 and not scenario.graph_up()
        graph.odometry = True
        assert _spin(executor, lambda: scenario.sim_now > 0.0, 30.0), 'no odometry'
        _spin(executor, lambda: False, 1.5)
        assert graph.enables == 0, 'enabled before the recorder had the simulator'
        graph.recorded = True
        assert _spin(executor, lambda: scenario.enabled, 30.0), 'never enabled'
        _spin(executor, lambda: False, 1.5)
        assert graph.enables == 1
    finally:
        executor.shutdown()
        scenario.destroy_node()
        graph.destroy_node()
        rclpy.try_shutdown()
