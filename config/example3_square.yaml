# Example 3 of the paper: four followers in a square (R_f = 4 m) around a leader on the ellipse
# 10 x 5, T = 360 s. R_f > R_des^min = 2.5 m breaks (38): Follower 2 (alpha = pi/2) exceeds w_max.
/**:
  ros__parameters:
    robot:
      wheel_radius: 0.02
      wheel_base: 0.09
      max_wheel_speed: 52.0
      max_linear_speed: 0.52
      max_angular_speed: 11.5
    controller:
      eta_v: 10.0
      eta_omega: 10.0
      sample_time: 0.01
      epsilon: 0.1
      omega_margin: 7.9
    trajectory:
      type: ellipse
      center: [0.0, 0.0]
      semi_axes: [10.0, 5.0]
      period: 360.0
    leader:
      initial_pose: [10.0, 0.0, 1.57]
    formation:
      radius: 4.0
      angles: [0.0, 1.5707963267948966, 3.141592653589793, 4.71238898038469]
      followers: [robot1, robot2, robot3, robot4]
      initial_poses: [1.0, 0.0, 1.0,
                      1.0, 1.0, -1.0,
                      1.0, -1.0, 0.0,
                      0.0, -0.5, -1.0]
    feasibility:
      delta_theta: 0.99
      zeta: 0.01
    duration: 360.0
