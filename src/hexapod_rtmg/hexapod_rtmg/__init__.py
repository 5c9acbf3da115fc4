"""Real-Time Motion Generator (tripod gait, Bezier swing, IK) and the position-baseline node."""

from hexapod_description.ros_spin import deferred_main

#: The ``rtmg_node`` executable: stop signals are handled from before the node's imports.
rtmg_node_entry = deferred_main('hexapod_rtmg.rtmg_node:main')
