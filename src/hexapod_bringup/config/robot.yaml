# The robot: Dynamixel bus, EBIMU, torque policy. The driver runs in current (torque) mode.
name: robot
nodes:
  - name: driver_node
    package: hexapod_driver
    executable: driver_node
    params: [hexapod_driver/driver.yaml]
    # Real time (hexapod_description.realtime; the systemd unit grants LimitRTPRIO and
    # LimitMEMLOCK): the bus first, then the policy, then the IMU, each on a core of the
    # Jetson Nano's four that the rest of the system leaves alone (isolate them for best
    # results); GC frozen after start-up.
    realtime: priority=85,cpus=2,lock_memory=1,gc=freeze
  - name: imu_node
    package: hexapod_imu
    executable: imu_node
    params: [hexapod_imu/imu.yaml]
    realtime: priority=75,cpus=2,lock_memory=1,gc=freeze
  - name: policy_node
    package: hexapod_policy
    executable: policy_node
    params: [hexapod_policy/policy.yaml]
    realtime: priority=80,cpus=3,lock_memory=1,gc=freeze
