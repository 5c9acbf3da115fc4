"""The graph of config/sim_baseline.yaml, as ``bringup sim_baseline`` runs it.

``ros2 launch hexapod_bringup sim_baseline.launch.py [namespace:=...] [use_sim_time:=true]
[discovery:=subnet]``
"""

from hexapod_bringup.launch_plan import generate_for


def generate_launch_description():
    return generate_for('sim_baseline')
