# 50 followers on a ring of R_f = 4.0 m around the leader of example2_pentagon.yaml (scripts/ring_config.py)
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
      radius: 4.0
      angles: [0.0, 0.12566370614359174, 0.25132741228718347, 0.37699111843077515,
        0.5026548245743669, 0.6283185307179586, 0.7539822368615503, 0.8796459430051421,
        1.0053096491487339, 1.1309733552923256, 1.2566370614359172, 1.382300767579509,
        1.5079644737231006, 1.6336281798666925, 1.7592918860102842, 1.8849555921538756,
        2.0106192982974678, 2.1362830044410597, 2.261946710584651, 2.3876104167282426,
        2.5132741228718345, 2.6389378290154264, 2.764601535159018, 2.8902652413026093,
        3.015928947446201, 3.141592653589793, 3.267256359733385, 3.3929200658769765,
        3.5185837720205684, 3.6442474781641603, 3.7699111843077513, 3.895574890451343,
        4.0212385965949355, 4.1469023027385274, 4.272566008882119, 4.39822971502571,
        4.523893421169302, 4.649557127312894, 4.775220833456485, 4.900884539600077,
        5.026548245743669, 5.15221195188726, 5.277875658030853, 5.403539364174444,
        5.529203070318036, 5.654866776461628, 5.780530482605219, 5.906194188748811,
        6.031857894892402, 6.157521601035994]
      followers: [robot1, robot2, robot3, robot4, robot5, robot6, robot7, robot8,
        robot9, robot10, robot11, robot12, robot13, robot14, robot15, robot16, robot17,
        robot18, robot19, robot20, robot21, robot22, robot23, robot24, robot25, robot26,
        robot27, robot28, robot29, robot30, robot31, robot32, robot33, robot34, robot35,
        robot36, robot37, robot38, robot39, robot40, robot41, robot42, robot43, robot44,
        robot45, robot46, robot47, robot48, robot49, robot50]
    feasibility: {delta_theta: 0.99, zeta: 0.01}
    duration: 200.0
