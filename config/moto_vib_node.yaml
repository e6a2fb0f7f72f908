# Parameters of the moto_vib node: ros2 run moto_vib_ros moto_vib_node --ros-args --params-file THIS
# Keyed /** so the file applies under any namespace (__ns:=/bike1) and node name. All are read-only:
# they are set at start; a run-time `ros2 param set` is refused.
/**:
  ros__parameters:
    mode: road                  # road | imu_seat | imu_axles
    model: ""                   # model YAML; "" = the paper's model (config/paper_model.yaml)
    record: true
    record_dir: ""              # "" = ./moto_vib_<date>_<time>
    record_split_duration_s: 60.0
    record_split_size_mb: 256
    record_flush_period_s: 0.5  # a SIGKILL loses at most this much
    input_reliability: sensor_data
    input_queue_depth: 1000
    output_queue_depth: 2000    # a reliable subscriber may fall this many messages behind without loss
    realtime_priority: 0        # SCHED_FIFO priority of the input thread (needs CAP_SYS_NICE); 0 = off
    spectrum_rate_hz: 200.0
    spectrum_f_min_hz: 0.5
    spectrum_f_max_hz: 20.0
    spectrum_bins: 24
    spectrum_window_s: 8.0
    spectrum_forgetting_s: 60.0
    spectrum_period_s: 1.0
    nrmse_tau_s: 10.0
    mean_tau_s: 10.0
    gap_s: 0.5
    sync_timeout_s: 0.25
    publish_decimation: 1
    diagnostics_period_s: 1.0
    stale_after_s: 2.0
    exposure_period_s: 1.0      # ISO 2631-1 running exposure publications
    daily_exposure_h: 8.0       # daily exposure time for A(8) (EU Directive 2002/44/EC)
    foxglove_port: 0            # Foxglove WebSocket server (read-only), e.g. 8765; 0 = off; needs [foxglove]
    foxglove_host: 127.0.0.1    # other addresses show the rider's data to that network, unencrypted
