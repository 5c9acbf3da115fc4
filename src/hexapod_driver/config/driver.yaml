# driver_node parameters (hexapod_driver/driver_node.py declares them with these defaults).
/**:
  ros__parameters:
    port: /dev/ttyUSB0            # better: the /dev/serial/by-id/usb-FTDI_..._U2D2 link
    baud_rate: 1000000            # the servos' Baud Rate (8) must match (README)
    servo_model: XM430-W350
    servo_models_file: ""         # "" = built-in table of hexapod_driver/units.py
    joint_map_file: ""            # "" = share/hexapod_driver/config/joint_map.yaml
    control_mode: torque          # torque | position | current_position
    rate_hz: 50.0
    latency_timer_ms: 1.0         # the U2D2's USB latency timer (README, udev rule)
    fast_sync_read: true
    startup_window_s: 0.5         # bus silence a ping or configure outlasts (booting chain, busy host)
    command_timeout_periods: 3    # no joint_effort_cmd for 3 periods -> safe
    bus_error_window: 5           # consecutive failed reads tolerated
    damping_kd: 0.5               # N m s/rad, damping in safe
    damping_duration_s: 0.5
    bus_watchdog_ms: 100          # servo-side fail-safe if the driver dies
    shutdown_bits: 52             # overload | electrical shock | overheating (factory)
    health_period_s: 1.0
    reboot_settle_s: 0.5
    write_on_arrival: false       # true: each command written as it comes (README, latency)
    diagnostics_period_s: 1.0
    autostart: true
