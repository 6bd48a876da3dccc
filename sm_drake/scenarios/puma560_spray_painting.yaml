# The paper's case study: Gracia, Garelli & Sala (2013), Section 7.
# A PUMA-560 with a spray gun paints the eight-petal flower (40) on a canvas
# at x = 0.7818 m, within velocity, workspace and configuration limits.
# Item numbers (i)-(xiii) are those of Section 7.3. Units: m, rad, s.
name: puma560_spray_painting

robot:
  model: package://sm_drake/puma560/puma560.urdf
  tcp_frame: tcp                       # 0.450 m from the wrist centre (ix)
  characteristic_frames: [link1_end, link2_end, link3_end, wrist_centre, flange, nozzle]  # p1..p6
  task_joints: [joint1, joint2, joint3, joint4, joint5]   # joint 6 does not move the tcp
  tool_axis: [0.0, 0.0, 1.0]           # the gun's axis: z of the tcp frame
  q0: [-0.316, 1.368, -3.821, -0.401, 0.923, 0.0]   # rad (xiii)
  qdot0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]              # rad/s, at rest
  base_pose:                           # where it stands: its model moved by this; the paper's at the origin
    translation: [0.0, 0.0, 0.0]       # m, in the world
    rpy: [0.0, 0.0, 0.0]               # rad: roll, pitch, yaw about the world's x, y, z
  packages: {}                         # package name -> folder, for package:// URLs of your own

limits:                                # (v): kept by the SAA, checked by the summary
  p_dot_max: 0.6                       # m/s
  qdot_max: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]   # rad/s
  saturate_commands: false             # cap p_dot_d, qdot_d at the limits (Section 6), off in the paper
  saturate_qdot_d: true                # cap qdot_d alone at qdot_max before the joint controllers (Section 6)

path:                                  # eq. (40)
  centre: [0.7818, -0.1501, 0.0266]    # m
  radius: 0.255                        # m
  frequency: 4.0                       # sin(4 lambda)
  phase: 0.39269908169872414           # pi/8 rad
  lambda_start: 0.0
  lambda_end: 6.283185307179586        # 2 pi

speed_auto_regulation:                 # (v), eqs. (11)-(15)
  alpha: 20.0                          # rad/s
  lambda_dot_d: 1.0                    # 1/s
  f_initial: 0.0                       # start at rest
  tcp_between_samples: extrapolated    # (11)'s p_dot_d between 5 ms samples: extrapolated, or held (line 8)
  p_dot_margin: 0.0                    # fixed chattering margins, fractions of the limits: none, the
  qdot_margin: 0.0                     #   joint command is capped instead (limits.saturate_qdot_d)

path_conditioning:                     # (vi), (iv), (x), eqs. (17)-(21), (32)-(35)
  alpha: 20.0                          # rad/s
  amplitude: 0.15                      # |u_SMp|, m
  amplitude_bound_factor: 0.0          # 0: fixed; f >= 1: f x the lower bound (22), at most amplitude
  constraints:
    - !Canvas {y_a: 0.07, y_b: -0.37, z_c: 0.177, z_d: -0.123, K: 0.03}

kinematic_controller:                  # (iii)
  K_p: 20.0                            # 1/s

redundancy_resolution:                 # (vii), (ii), (iv), (xi), (xii), eqs. (25)-(29), (36)-(39)
  alpha: 20.0                          # rad/s
  amplitude: 5.0                       # |u_SMb|, rad/s
  amplitude_bound_factor: 0.0          # 0: fixed; f >= 1: f x the lower bound (30), at most amplitude
  phi_velocity: commanded              # qdot in phi (25): qdot_d (5.1's kinematic framework) or "measured"
  singular_threshold: 0.02             # m/rad: J+ is damped below this smallest singular value
  max_damping: 0.05                    # m/rad, at a singular configuration
  constraints:
    - !Walls {y_e: 0.01, y_f: -0.26, points: [1, 2, 3, 4, 5, 6], K: 0.1}
    - !JointRange
      q_mid: [0.0, 1.5707963267948966, -1.5707963267948966, 0.5235987755982988, 0.0]   # rad
      dq_max: [5.55, 4.643, 4.521, 4.887, 3.491]   # rad
      K: 0.1
    - !ToolOrientation {beta_max: 0.5, K: 0.03, canvas_normal: [1.0, 0.0, 0.0]}

joint_controller:                      # (i)
  K_dj: 100.0                          # 1/s
  period: 0.005                        # T_R, s: joint controllers and sensors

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
  algorithm_period: 0.0005             # (viii), s
  duration_max: 30.0                   # s
  integration_scheme: runge_kutta2             # the plant's: fixed steps of algorithm_period
  integrator_accuracy: 1.0e-6                   # used by a scheme that controls its error (runge_kutta3, ...)
  trap_time: 2.0                       # s: lambda standing still this long stops the run as trapped
  transient: 1.0                       # s, excluded from tracking statistics
