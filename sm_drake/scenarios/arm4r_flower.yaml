# A second robot through the same blocks: the small redundant arm of
# models/arm4r (a yaw and three pitch joints, n = 4, m = 3) paints a smaller
# flower. Shows what a scenario for your own robot needs. Units: m, rad, s.
name: arm4r_flower

robot:
  model: package://sm_drake/arm4r/arm4r.urdf
  tcp_frame: tcp
  characteristic_frames: [shoulder_point, elbow_point, wrist_point]   # p1..p3
  task_joints: [yaw, shoulder, elbow, wrist]
  tool_axis: [1.0, 0.0, 0.0]            # along link 4
  q0: [-0.0565, -0.5471, 1.9746, -1.0957]   # rad: 42 mm from p_ref(0)
  qdot0: [0.0, 0.0, 0.0, 0.0]

limits:
  p_dot_max: 0.3                        # m/s
  qdot_max: [2.0, 2.0, 2.0, 2.0]        # rad/s
  saturate_commands: false              # cap p_dot_d, qdot_d at the limits (Section 6), off in the paper

path:
  centre: [0.55, 0.0, 0.10]             # m
  radius: 0.08                          # m
  frequency: 4.0
  phase: 0.39269908169872414
  lambda_start: 0.0
  lambda_end: 6.283185307179586

speed_auto_regulation:
  alpha: 20.0
  lambda_dot_d: 1.0
  f_initial: 0.0
  p_dot_margin: 0.0                     # chattering safety margins, fractions of the limits
  qdot_margin: 0.0

path_conditioning:
  alpha: 20.0
  amplitude: 0.1                        # m
  constraints:
    - !Canvas {y_a: 0.06, y_b: -0.06, z_c: 0.16, z_d: 0.04, K: 0.03}

kinematic_controller:
  K_p: 20.0

redundancy_resolution:
  alpha: 20.0
  amplitude: 5.0
  constraints:
    - !PointPlane {name: c, normal: [0.0, 0.0, 1.0], offset: 0.50, points: [2], K: 0.1}   # elbow under a ceiling
    - !JointRange {q_mid: [0.0, 0.0, 0.0, 0.0], dq_max: [5.0, 3.0, 5.0, 5.0], K: 0.1}
    - !ToolOrientation {beta_max: 0.6, K: 0.03, canvas_normal: [1.0, 0.0, 0.0]}

joint_controller:
  K_dj: 100.0
  period: 0.005

spray_gun:                             # 7.1.1: paint only when on target
  nozzle_frame: nozzle
  error_threshold: 0.01                # m: the gun is on while |e_p| is below it
  proportional_flow: false             # flow proportional to the tcp speed, else 1 when on

perturbation:                          # what a real cell adds (sm-drake montecarlo); none here
  mass_scales: []                      # the controller's model: per body, mass and inertia times this
  sensor_noise_q: 0.0                  # rad, standard deviation per sample
  sensor_noise_qdot: 0.0               # rad/s
  gain_error: 0.0                      # K_dj off by this fraction
  latency_ticks: 0                     # 1: sensor readings one 0.5 ms tick late
  seed: 0

simulation:
  algorithm_period: 0.0005
  duration_max: 20.0
  integration_scheme: runge_kutta2
  integrator_accuracy: 1.0e-6
  trap_time: 2.0                       # s: lambda standing still this long stops the run as trapped
  transient: 1.0
