# Example 2 of the paper: five followers in a regular pentagon (R_f = 2 m) around a virtual
# leader on the circle of radius 10 m, T = 200 s. Table I parameters.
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
      type: circle
      center: [0.0, 0.0]
      radius: 10.0
      period: 200.0
    leader:
      initial_pose: [10.0, 0.0, 1.57]
    formation:
      radius: 2.0
      angles: [0.0, 1.2566370614359172, 2.5132741228718345, 3.7699111843077517, 5.026548245743669]
      followers: [robot1, robot2, robot3, robot4, robot5]
      initial_poses: [2.0, 0.0, 1.0,
                      2.0, 2.0, -0.5,
                      0.0, 4.0, 0.0,
                      0.0, -4.0, -1.0,
                      4.0, 0.0, 0.0]
    feasibility:
      delta_theta: 0.99
      zeta: 0.01
    duration: 200.0
