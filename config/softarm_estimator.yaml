# Parameters of softarm_estimator (see softarm_ros/parameters.py for units and ranges).
# ros2 run softarm_ros softarm_estimator --ros-args --params-file config/softarm_estimator.yaml
# Keyed /** so that the file applies to the node in any namespace (one file, many arms).
/**:
  ros__parameters:
    arm_config: planar_30mm
    base_frame: ''
    tip_frame: ''
    input_mode: per_channel
    array_type: float64
    pressure_scale: 1.0
    pressure_reference: gauge
    ambient_pressure: 101325.0
    pressure_offset: 0.0
    pressure_tolerance: 1000.0
    pressure_variance: 75625.0
    pressure_resolution: 200.0
    max_rate_hz: 500.0
    load_timeout: 1.0
    channel_timeout: 0.1
    stale_timeout: 1.0
    fault_hold: 2.0
    steps: 18
    tolerance: 1.0e-08
    publish_backbone: true
    gravity:
    - 0.0
    - 0.0
    - 0.0
    cable_tension: 0.0
    cable_anchor:
    - 0.0
    - 0.0
    - 1.0
    friction_mu: 0.0
    friction_direction:
    - -1.0
    - 0.0
    - 0.0
    tf_prefix: ''
    diagnostics_period: 1.0
    model_position_sigma: -1.0
    model_rotation_sigma: -1.0
    wrench_force_sigma: 0.0
    check_branch: false
    autostart: true
    estimation: 'off'
    imu_plates: ''
    measured_tip_sigma: 0.001
    measured_tip_rotation_sigma: 0.02
    imu_sigma: 0.02
    measurement_timeout: 1.0
    estimation_process_noise: 0.01
