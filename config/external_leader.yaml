# A team that follows a robot: tb0 (teleoperated, or driven by its own planner) leads, tb1 and
# tb2 (TurtleBot3-size differential drives) hold slots behind it. There is no reference x_d: the
# formation is checked for the leader's envelope, at most 0.08 m/s and turns no tighter than
# 1.5 m. Run the leader with `ros2 run formation_control leader_relay --ros-args --params-file
# config/external_leader.yaml -p source:=/tb0/odom` (see the README, "On real robots").
/**:
  ros__parameters:
    robot:
      wheel_radius: 0.033
      wheel_base: 0.16
      max_wheel_speed: 10.0
    controller:
      eta_v: 5.0
      eta_omega: 5.0
      sample_time: 0.05
      epsilon: 0.1
      omega_margin: 1.2
    trajectory:
      type: external
      center: [0.0, 0.0]
      max_speed: 0.08
      min_turn_radius: 1.5
    leader:
      initial_pose: [0.0, 0.0, 0.0]
    formation:
      radius: 0.5
      angles: [2.356194490192345, -2.356194490192345]
      followers: [tb1, tb2]
    feasibility:
      delta_theta: 0.99
      zeta: 0.01
    duration: 90.0
