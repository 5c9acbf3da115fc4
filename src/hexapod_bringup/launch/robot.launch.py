"""The graph of config/robot.yaml, as ``bringup robot`` runs it.

``ros2 launch hexapod_bringup robot.launch.py [namespace:=...] [use_sim_time:=true]
[discovery:=subnet]``
"""

from hexapod_bringup.launch_plan import generate_for


def generate_launch_description():
    return generate_for('robot')
