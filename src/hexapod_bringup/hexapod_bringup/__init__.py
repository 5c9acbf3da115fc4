"""Graph bringup without ros2 launch, keyboard teleop, recording, and the make-sim scenario."""

from hexapod_description.ros_spin import deferred_main

#: The ``record`` executable: stop signals are handled from before the node's imports.
record_entry = deferred_main('hexapod_bringup.record:main')
