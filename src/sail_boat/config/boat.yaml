# The real boat's nodes with their defaults (ros2 run sail_boat <node> --ros-args -r __ns:=/<boat>
# --params-file .../share/sail_boat/config/boat.yaml). Descriptions and ranges: ros2 param describe.
# odom_node needs its datum: -p course_file:=<the course, YAML or GeoJSON> (or datum_lat_deg and
# datum_lon_deg, left out here: their default NaN means the course's).
/**/sail_nmea:
  ros__parameters:
    source: serial
    serial_port: /dev/ttyUSB0
    baud_rate: 4800
    udp_address: 127.0.0.1
    udp_port: 10110
    file: ''
    replay: recorded_pace
    replay_rate: 1.0
    replay_lines_per_poll: 200
    replay_wait_s: 10.0
    log_clock: false
    silence_timeout_s: 3.0
    poll_rate_hz: 50.0
    fix_sentences: [GGA, RMC]
    velocity_sentences: [VTG, RMC]
    magnetic_variation_deg: 0.0
    require_checksum: true
    max_line_chars: 120
    frame_prefix: ''
    uere_m: 3.0
    heading_stddev_deg: 1.0
    qos: sensor_data
/**/sail_boat_odom:
  ros__parameters:
    course_file: ''
    max_heading_age_s: 1.0
    max_velocity_age_s: 2.0
    max_distance_from_datum_m: 50000.0
    yaw_rate_window_s: 0.5
    frame_prefix: ''
    qos: sensor_data
/**/sail_boat_wind:
  ros__parameters:
    mount_offset_deg: 0.0
    speed_scale: 1.0
    stamp_with: frame
    max_age_s: 2.0
    frame_prefix: ''
    qos: sensor_data
/**/sail_rudder:
  ros__parameters:
    kff_rad_per_radps: 1.0
    kp_rad_per_radps: 0.5
    ki_rad_per_rad: 0.5
    max_angle_rad: 0.6108652381980153
    max_rate_radps: 1.0471975511965976
    command_timeout_s: 1.0
    measurement_timeout_s: 1.0
    rate_hz: 20.0
    measured_yaw_rate: odom
    yaw_rate_window_s: 0.5
