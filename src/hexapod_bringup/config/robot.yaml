# The robot: Dynamixel bus, EBIMU, torque policy. The driver runs in current (torque) mode.
name: robot
# The kernel's unbound workers move the serial bytes (U2D2 via ftdi_sio, the HIL's ptys) to
# the nodes that read them; at normal priority they wait behind any busy process while a
# real-time reader waits for them. SCHED_FIFO 1 while the graph runs: above all normal
# work, below every node (hexapod_description.realtime.KernelWorkerBoost; CAP_SYS_NICE,
# else logged and left as they are).
kernel_worker_priority: 1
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
