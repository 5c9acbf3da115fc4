# hil_sim parameters (hexapod_hil/hil_node.py declares them with these defaults).
/**:
  ros__parameters:
    dxl_link: /tmp/hexapod_hil/dxl     # driver_node's port in config/hil.yaml
    imu_link: /tmp/hexapod_hil/ebimu   # imu_node's port in config/hil.yaml
    scene: flat
    rough_height: 0.03
    terrain_seed: 0
    baud_rate: 1000000                 # as driver.yaml: replies are paced at it
    usb_latency_ms: 1.0                # the U2D2's latency timer (driver README, udev rule)
    servo_model: XM430-W350
    joint_map_file: ""                 # "" = the driver's shipped joint map
    torque_speed_envelope: true        # the motor's envelope, per physics step
    imu_axis_remap: ['x', '-y', '-z']  # as imu.yaml's axis_remap
    sensors:
      seed: 0
    physics:
      foot_friction: 0.0
      motor_strength: 1.0
      joint_friction_scale: 1.0
      damping_scale: 1.0
      armature_scale: 1.0
      base_mass_delta: 0.0
      start_x: 0.0
      start_y: 0.0
      start_yaw: 0.0
    odom_rate: 50.0
    odom_frame_id: odom
    base_frame_id: base_link
    diagnostics_period: 1.0
    faults:                            # may be set at run time (ros2 param set)
      missing_ids: ""                  # servo IDs that do not answer, e.g. "7"
      imu_unplugged: false
