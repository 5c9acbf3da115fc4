# Simulation graph under the paper's position baseline (RTMG + joint PD in the sim bridge).
name: sim_baseline
nodes:
  - name: sim_bridge
    package: hexapod_sim_bridge
    executable: sim_bridge
    params: [hexapod_sim_bridge/sim_bridge.yaml]
    # Real time where permitted, as sim_policy.yaml (the reason is there).
    realtime: priority=85,gc=freeze
  - name: rtmg_node
    package: hexapod_rtmg
    executable: rtmg_node
    params: [hexapod_rtmg/rtmg.yaml]
    realtime: priority=80,gc=freeze
