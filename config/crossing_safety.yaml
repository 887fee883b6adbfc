# Beyond the paper: six followers start scattered around the leader, each on the far side of
# the leader from its hexagon slot (R_f = 1.5 m), so their paths cross on the way in. Table I
# robot with a 0.08 m body radius: without the collision-avoidance filter robot3 and robot4
# pass 0.004 m apart (centre to centre); with safety.enabled (here) no pair comes closer
# than 2 r = 0.16 m. Run it with and without:
#   scripts/run_formation.sh config/crossing_safety.yaml --lockstep --duration 40
#   scripts/run_formation.sh config/crossing_safety.yaml --lockstep --duration 40 \
#       -p safety.enabled:=false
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
      radius: 1.5
      angles: [0.0, 1.0471975511965976, 2.0943951023931953, 3.141592653589793,
               4.1887902047863905, 5.235987755982989]
      followers: [robot1, robot2, robot3, robot4, robot5, robot6]
      initial_poses: [9.561, -1.561, -2.24,
                      10.915, -0.303, -1.52,
                      10.551, 0.902, 0.85,
                      10.052, 1.239, -0.03,
                      8.975, 1.126, -2.46,
                      9.115, -0.233, -1.4]
    safety:
      enabled: true
      robot_radius: 0.08
    duration: 40.0
