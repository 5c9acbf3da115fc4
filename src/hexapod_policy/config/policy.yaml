# policy_node parameters (ros2 run hexapod_policy policy_node --ros-args --params-file
# share/hexapod_policy/config/policy.yaml). All are read-only: restart to change them.
# control_period, gait_period, action_scale and torque_limit must match the ONNX
# metadata (the node refuses a model that disagrees). Three parameters are not listed
# because their defaults come from the code the policy is trained with, not from here:
# torque_limit (hexapod_description.constants.TORQUE_LIMIT, the joints' limits),
# gait_period and max_cmd_vel (hexapod_rtmg.params.RtmgParams: gait cycle and command
# limits). Set them here only to match a policy trained with other values.
/**:
  ros__parameters:
    model_path: ''              # '' = installed hexapod_policy/models/policy.onnx
    control_period: 0.02        # s (50 Hz)
    action_scale: 1.0           # N m per unit action
    torque_speed_limit: true    # policy torque through the servo torque-speed envelope (as trained)
    autostart: false            # true: go active once joint_states and imu/data are fresh
    autostart_steady_s: 0.0     # ... and have been for this long (s)
    stale_periods: 3.0          # sensor older than 3 control periods -> safe
    cmd_timeout: 0.5            # s, older cmd_vel -> zero command
    fall_gravity_z: -0.5        # projected gravity z above this = fall (60 deg tilt)
    safe_damping_kd: 0.5        # N m s/rad
    safe_damping_time: 1.0      # s of damping in safe, then torque off
    loop_trigger: timer         # timer | joint_states
    diagnostics_period: 1.0     # s
    hardware_kinds: [dynamixel, ebimu]
    inference_threads: 1
