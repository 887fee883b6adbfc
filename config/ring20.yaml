# 20 followers on a ring of R_f = 3.0 m around the leader of example2_pentagon.yaml (scripts/ring_config.py)
/**:
  ros__parameters:
    robot: {wheel_radius: 0.02, wheel_base: 0.09, max_wheel_speed: 52.0, max_linear_speed: 0.52,
      max_angular_speed: 11.5}
    controller: {eta_v: 10.0, eta_omega: 10.0, sample_time: 0.01, epsilon: 0.1, omega_margin: 7.9}
    trajectory:
      type: circle
      center: [0.0, 0.0]
      radius: 10.0
      period: 200.0
    leader:
      initial_pose: [10.0, 0.0, 1.57]
    formation:
      radius: 3.0
      angles: [0.0, 0.3141592653589793, 0.6283185307179586, 0.9424777960769379, 1.2566370614359172,
        1.5707963267948966, 1.8849555921538759, 2.199114857512855, 2.5132741228718345,
        2.827433388230814, 3.141592653589793, 3.455751918948772, 3.7699111843077517,
        4.084070449666731, 4.39822971502571, 4.71238898038469, 5.026548245743669,
        5.340707511102648, 5.654866776461628, 5.969026041820607]
      followers: [robot1, robot2, robot3, robot4, robot5, robot6, robot7, robot8,
        robot9, robot10, robot11, robot12, robot13, robot14, robot15, robot16, robot17,
        robot18, robot19, robot20]
    feasibility: {delta_theta: 0.99, zeta: 0.01}
    duration: 200.0
