"""EBIMU-9DOFV5 serial IMU parser, node and serial emulator."""

from hexapod_description.ros_spin import deferred_main

#: The ``imu_node`` executable: stop signals are handled from before the node's imports.
imu_node_entry = deferred_main('hexapod_imu.imu_node:main')
