"""Hardware-in-the-loop simulation: MuJoCo behind the Dynamixel bus and the EBIMU line.

Sits above ``hexapod_driver``, ``hexapod_imu`` and ``hexapod_sim_bridge`` (it reuses
their emulators and physics; none of them imports this package).
"""

from hexapod_description.ros_spin import deferred_main

#: The ``hil_sim`` executable: stop signals are handled from before the node's imports.
hil_sim_entry = deferred_main('hexapod_hil.hil_node:main')
