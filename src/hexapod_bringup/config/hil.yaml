# Hardware in the loop: the robot graph (config/robot.yaml) unchanged but for its two
# port paths, with hil_sim (MuJoCo behind an emulated Dynamixel bus and an emulated EBIMU,
# each on a pty) in place of the hardware. hil_sim starts first and stops last (stop_last:
# after every other node has exited), so the policy's parting zero and the driver's torque
# off reach the emulated servos.
name: hil
# The kernel's unbound workers move the serial bytes (U2D2 via ftdi_sio, the HIL's ptys) to
# the nodes that read them; at normal priority they wait behind any busy process while a
# real-time reader waits for them. SCHED_FIFO 1 while the graph runs: above all normal
# work, below every node (hexapod_description.realtime.KernelWorkerBoost; CAP_SYS_NICE,
# else logged and left as they are).
kernel_worker_priority: 1
nodes:
  - name: hil_sim
    package: hexapod_hil
    executable: hil_sim
    params: [hexapod_hil/hil_sim.yaml]
    # The emulated servos stand in for hardware that answers within its Return Delay
    # Time: above the driver (85), or a busy machine delays replies past the driver's
    # 1 ms-latency-timer timeouts. Where real-time scheduling is refused, replies are late
    # under load and the driver counts bus errors. gc=freeze as the robot's nodes: a full
    # collection of its ~80000 start-up objects takes ~30 ms, every thread of it (the
    # servos' replies, the physics) held meanwhile.
    realtime: priority=90,lock_memory=1,gc=freeze
    stop_last: true
  - name: driver_node
    package: hexapod_driver
    executable: driver_node
    params: [hexapod_driver/driver.yaml]
    overrides: {port: /tmp/hexapod_hil/dxl}
    # Configure opens the port once: start only when hil_sim's link is there.
    wait_for: [port]
    realtime: priority=85,cpus=2,lock_memory=1,gc=freeze
  - name: imu_node
    package: hexapod_imu
    executable: imu_node
    params: [hexapod_imu/imu.yaml]
    overrides: {port: /tmp/hexapod_hil/ebimu}
    wait_for: [port]
    realtime: priority=75,cpus=2,lock_memory=1,gc=freeze
  - name: policy_node
    package: hexapod_policy
    executable: policy_node
    params: [hexapod_policy/policy.yaml]
    realtime: priority=80,cpus=3,lock_memory=1,gc=freeze
