"""Observation contract, ONNX policy runner, safety supervisor and the 50 Hz policy node."""

from hexapod_description.ros_spin import deferred_main

#: The ``policy_node`` executable: stop signals are handled from before the node's imports.
policy_node_entry = deferred_main('hexapod_policy.policy_node:main')
