"""The no-ROS reference of a simulation run: the same physics and policy step, called directly.

``make sim`` reports, beside the ROS graph's figures, the same command profile run on the
sim bridge's :class:`SimCore` with the :class:`PolicyController` that ``policy_node``
steps, both configured from the graph's own parameter files and overrides, in one process
and without DDS. What separates the two runs is the ROS layer alone (message timing, the
clock, executor scheduling), so their per-segment speeds side by side measure whether the
graph behaves as the policy does in the loop it was trained in.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from hexapod_description.frames import yaw_of
from hexapod_bringup.graph import GraphError, GraphSpec, NodeSpec, node_parameters
from hexapod_bringup.scenario import (HeadingHold, Recording, Segment, command_at,
                                      profile_duration)
from hexapod_policy.config import PARAMETERS, NodeConfig
from hexapod_policy.controller import PolicyController
from hexapod_policy.runner import InferenceStatus, PolicyRunner
from hexapod_sim_bridge.sim_bridge_node import PARAMETERS as SIM_PARAMETERS, sim_config
from hexapod_sim_bridge.sim_core import SimCore

#: Parameters every node has that are not the node's own (ROS sets them).
_ROS_PARAMETERS = {'use_sim_time'}


def _node(graph: GraphSpec, executable: str) -> NodeSpec:
    for node in graph.nodes:
        if node.executable == executable:
            return node
    raise GraphError(f'graph {graph.name} has no {executable} node')


def _own(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in values.items() if k not in _ROS_PARAMETERS}


def run_reference(graph: GraphSpec, profile: Sequence[Segment], *,
                  node_overrides: Mapping[str, Mapping[str, Any]] | None = None,
                  settle_s: float = 1.0, operator: HeadingHold | None = None) -> Recording:
    """Run ``profile`` on the graph's sim bridge physics and policy step, without ROS.

    Like the graph run, the policy starts on the first step with a zero command for
    ``settle_s`` before the profile; samples are the exact torso state after each step.
    ``operator`` steers the profile's command from the torso pose, as the graph run's.
    """
    overrides = node_overrides or {}
    sim_spec, policy_spec = _node(graph, 'sim_bridge'), _node(graph, 'policy_node')
    sim_values = SIM_PARAMETERS.defaults(
        **_own(node_parameters(sim_spec, overrides.get(sim_spec.name))))
    core = SimCore(sim_config(sim_values))
    policy_values = _own(node_parameters(policy_spec, overrides.get(policy_spec.name)))
    cfg = NodeConfig.from_values({k: v for k, v in policy_values.items()
                                  if k in PARAMETERS.names})
    controller = PolicyController(PolicyRunner(cfg.model_path, cfg.contract(),
                                               cfg.inference_threads),
                                  cfg.control_period, cfg.gait_period, cfg.torque_limit,
                                  cfg.torque_speed_limit)
    period = cfg.control_period
    cmd = np.zeros((1, 3))
    rec = Recording()
    truth = core.ground_truth()

    def command(t: float) -> tuple[float, float, float]:
        wanted = command_at(profile, t)
        if operator is None:
            return wanted
        return operator.command(wanted, truth.position[1], yaw_of(truth.orientation))

    for k in range(int(round((settle_s + profile_duration(profile)) / period))):
        t = k * period - settle_s
        cmd[0] = command(t) if t >= 0.0 else (0.0, 0.0, 0.0)
        joints, imu = core.joint_reading(), core.imu_reading()
        status = controller.step(imu.angular_velocity[None], imu.orientation[None], cmd,
                                 joints.position[None], joints.velocity[None])
        if status is not InferenceStatus.OK:
            raise RuntimeError(f'the policy failed at t = {t:.2f} s: {status.value}, '
                               f'{controller.runner.last_error}')
        core.apply_effort(controller.tau)
        core.step_control_period()
        t_after = t + period
        if t_after < 0.0:
            continue
        truth = core.ground_truth()
        w, x, y, _ = truth.orientation
        v, av = truth.linear_velocity_body, truth.angular_velocity_body
        rec.append(t_after, command(t_after), truth.position,
                   (v[0], v[1], av[2], av[0], av[1]), 1.0 - 2.0 * (x * x + y * y))
    return rec
