# The Example 2 pentagon (R_f = 2 m) waiting for goals: no goal in the config, so the leader
# holds its start pose (the origin, facing +x) until one comes on /formation/goal_pose (RViz's
# "2D Goal Pose", Foxglove's pose tool or publish panel) or /formation/goal_path; it then plans a
# reference the formation can follow and takes it there (config/goals_pentagon.yaml has a goal
# list in the config instead).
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
      type: goals
      speed: 0.3
    leader:
      initial_pose: [0.0, 0.0, 0.0]
    formation:
      radius: 2.0
      angles: [0.0, 1.2566370614359172, 2.5132741228718345, 3.7699111843077517, 5.026548245743669]
      followers: [robot1, robot2, robot3, robot4, robot5]
    duration: 120.0
    feasibility:
      delta_theta: 0.99
      zeta: 0.01
