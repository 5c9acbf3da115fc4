# Simulation graph under the torque policy: the sim bridge stands in for driver + IMU.
name: sim_policy
nodes:
  - name: sim_bridge
    package: hexapod_sim_bridge
    executable: sim_bridge
    params: [hexapod_sim_bridge/sim_bridge.yaml]
    # policy_node applies the servo's torque-speed envelope once per control period,
    # as training does; the bridge must not apply it a second time per physics step.
    overrides: {torque_speed_envelope: false}
    # Real time where permitted (CAP_SYS_NICE or an RLIMIT_RTPRIO; else logged, normal
    # scheduling). Every thread of the process, Fast DDS's too: with one busy core the
    # bridge's publish waited up to 229 ms (1.1 waits over 15 ms per 30 s run, CPU idle:
    # its asynchronous DDS writer thread was starved) and tripped the policy in 1 run of
    # 20; at SCHED_FIFO none in 8 runs (hexapod_sim_bridge/README.md, "Real time").
    realtime: priority=85,gc=freeze
  - name: policy_node
    package: hexapod_policy
    executable: policy_node
    params: [hexapod_policy/policy.yaml]
    # In simulation the policy may take over as soon as its inputs are fresh; on the
    # robot (robot.yaml) it waits for an explicit ~/enable.
    # Step on joint_states (the bridge publishes imu/data just before it): the policy
    # sees the state its torque starts from, as in training, in realtime and lockstep.
    # A sensor gap of 5 periods (100 ms) before safe, not the robot's 3: a Python bridge
    # stepping MuJoCo in real time on a busy 2-core machine misses 60 ms now and then,
    # and a safe robot lies down for the rest of the run (robot.yaml keeps 3).
    # Autostart once the inputs have been steady for 1 s: while the graph's processes
    # start (MuJoCo, onnxruntime, DDS discovery) a 2-core machine starves them for up to a
    # few hundred ms, and a policy that took over at the first sample went safe at once.
    overrides: {autostart: true, autostart_steady_s: 1.0, loop_trigger: joint_states,
                stale_periods: 5.0}
    realtime: priority=80,gc=freeze
