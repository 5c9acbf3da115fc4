"""MuJoCo simulation standing in for the Dynamixel driver and the IMU.

mujoco picks its OpenGL back-end from ``MUJOCO_GL`` when it is first imported. The
bridge only ever renders off-screen (the optional video), so when the user has not
chosen a back-end and OSMesa is installed, default to ``osmesa`` here, before any
submodule imports mujoco. Without libOSMesa the variable is left alone: with
``MUJOCO_GL=osmesa`` and no library, ``import mujoco`` itself fails (PyOpenGL raises
AttributeError), which would break the simulation for want of an optional video.
"""

import ctypes.util
import os

if 'MUJOCO_GL' not in os.environ and ctypes.util.find_library('OSMesa'):
    os.environ['MUJOCO_GL'] = 'osmesa'

from hexapod_description.ros_spin import deferred_main  # noqa: E402 (after the set-up above)

#: The ``sim_bridge`` executable: stop signals are handled from before the node's imports.
sim_bridge_entry = deferred_main('hexapod_sim_bridge.sim_bridge_node:main')
