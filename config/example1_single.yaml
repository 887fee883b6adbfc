# Example 1 of the paper: one robot tracks the ellipse 10 x 6 (T = 200 s) from [0, -1, 0.5].
# Table I parameters. No formation section: the "leader" is the robot itself.
/**:
  ros__parameters:
    robot:
      wheel_radius: 0.02        # R [m]
      wheel_base: 0.09          # L [m]
      max_wheel_speed: 52.0     # omega_{r,l}^max [rad/s]
      max_linear_speed: 0.52    # v_max [m/s] (3)
      max_angular_speed: 11.5   # omega_max [rad/s] (3)
    controller:
      eta_v: 10.0
      eta_omega: 10.0
      sample_time: 0.01         # tau [s]
      epsilon: 0.1              # epsilon_theta [rad/s]
      omega_margin: 7.9         # Omega_max [rad/s]
    trajectory:
      type: ellipse
      center: [0.0, 0.0]
      semi_axes: [10.0, 6.0]
      period: 200.0
    leader:
      initial_pose: [0.0, -1.0, 0.5]
    feasibility:
      delta_theta: 0.99
      zeta: 0.01
    duration: 200.0
