"""Dynamixel Protocol 2.0 bus driver (dynamixel-sdk) and a wire-protocol emulator."""

from hexapod_description.ros_spin import deferred_main

#: The ``driver_node`` executable: stop signals are handled from before the node's imports.
driver_node_entry = deferred_main('hexapod_driver.driver_node:main')
