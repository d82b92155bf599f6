# robot_localization navsat_transform parameters for the Husky bag (test1.bag): its /fix as
# gps/fix, heading from the filter's own yaw (the bag's IMU yaw is magnetic and unreferenced).
navsat_transform:
  ros__parameters:
    frequency: 10.0
    delay: 0.0
    magnetic_declination_radians: 0.0
    yaw_offset: 0.0
    zero_altitude: true
    use_odometry_yaw: true
    wait_for_datum: false
    publish_filtered_gps: false
