# sim_node's parameters with their defaults (ros2 run sail_sim sim_node --ros-args --params-file ...).
# Descriptions and ranges: ros2 param describe /sail_sim <name>; lockstep_boats ['*'] = all boats.
sail_sim:
  ros__parameters:
    boats: [teacher, robot1, robot2]
    mode: realtime
    lockstep_boats: ['*']
    twist_boats: []
    lockstep_timeout: 1.0
    lockstep_start_timeout: 30.0
    realtime_start_timeout: 5.0
    hold_until_command: []
    lockstep_start_after: []
    lockstep_paced_by: []
    course_file: ''
    seed: 0
    frame_rate_hz: 40.0
    true_wind_speed_mps: 10.0
    true_wind_from_deg: 22.5
    max_turn_deg_per_frame: 1.0
    contact_resets_to_start: false
    dead_zone_half_angle_deg: 30.0
    stall_speed_mps: 1.0
    wind_shift_std_deg: 0.0
    wind_gust_std_fraction: 0.0
    restart_every_rounds: 0
    restart_start_jitter_m: 5.0
    restart_heading_jitter_deg: 45.0
    reward_target: 1000.0
    reward_boundary: -10000.0
    reward_stall: -2000.0
    reward_step: -1.0
    n_rays: 360
    publish_scans: true
    publish_referee: true
    markers_rate_hz: 5.0
