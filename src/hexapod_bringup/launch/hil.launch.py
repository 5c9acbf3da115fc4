"""The graph of config/hil.yaml, as ``bringup hil`` runs it.

``ros2 launch hexapod_bringup hil.launch.py [namespace:=...] [use_sim_time:=true]
[discovery:=subnet]``
"""

from hexapod_bringup.launch_plan import generate_for


def generate_launch_description():
    return generate_for('hil')
