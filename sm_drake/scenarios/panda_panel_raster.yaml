# A painting cell's own task: the Panda of panda_wall_painting sprays a panel
# tilted 20 degrees back from the vertical by a raster of horizontal strokes
# (a !Raster path: six strokes of 0.3 m, 50 mm apart, joined by C2 turns),
# at a desired 0.25 m/s along the path. The PCA keeps p*_ref within 20 mm of
# the panel (a !Panel: four planes of the panel's own orientation), so the
# turns, which reach 25 mm beyond its sides, are bent back; the RRS keeps the
# joints in range and the gun within 0.2 rad of the panel's normal; the SAA
# keeps the Panda's speed limits. q0 puts the tcp on the raster's start, the gun square to the panel
# (Drake's InverseKinematics: docs/your_robot_and_path.md). Units: m, rad, s.
name: panda_panel_raster

robot:
  model: package://sm_drake/panda/panda.urdf
  tcp_frame: tcp
  characteristic_frames: [elbow, wrist, flange, nozzle]   # p1..p4
  task_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  tool_axis: [0.0, 0.0, 1.0]
  q0: [0.0551, -0.1263, 0.0919, -2.0703, 0.4078, 1.6351, 0.8812]   # rad: the tcp at the corner
  qdot0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

limits:
  p_dot_max: 0.3                        # m/s
  qdot_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]   # rad/s, Franka's datasheet
  saturate_commands: false

path: !Raster                           # the panel: corner + a edge_u + b edge_v, a, b in [0, 1]
  corner: [0.58, 0.15, 0.33]            # m, where the first stroke starts
  edge_u: [0.0, -0.3, 0.0]              # m, the strokes: horizontal, 0.3 m
  edge_v: [0.085505, 0.0, 0.234923]     # m, 0.25 m up the panel, 20 degrees back from the vertical
  spacing: 0.05                         # m between strokes

speed_auto_regulation:
  alpha: 20.0
  lambda_dot_d: 0.25                    # m/s along the path: lambda is a length (m)
  f_initial: 0.0
  p_dot_margin: 0.0
  qdot_margin: 0.0

path_conditioning:
  alpha: 20.0
  amplitude: 0.1                        # m
  amplitude_bound_factor: 0.0
  constraints:                          # the panel itself, 20 mm wider on every side: the turns are bent in
    - !Panel {name: panel, corner: [0.58, 0.15, 0.33], edge_u: [0.0, -0.3, 0.0], edge_v: [0.085505, 0.0, 0.234923], margin: 0.02, K: 0.03}

redundancy_resolution:
  alpha: 20.0
  amplitude: 5.0                        # rad/s
  amplitude_bound_factor: 0.0
  phi_velocity: commanded
  singular_threshold: 0.02
  max_damping: 0.05
  constraints:
    - !JointRange                       # 90 % of each joint's range about its middle
      q_mid: [0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0]
      dq_max: [5.215, 3.173, 5.215, 2.702, 5.215, 3.393, 5.215]
      K: 0.1
    - !ToolOrientation {beta_max: 0.2, K: 0.03, canvas_normal: [0.939693, 0.0, -0.34202]}   # into the panel

kinematic_controller:
  K_p: 20.0

joint_controller:
  K_dj: 100.0
  period: 0.005

spray_gun:
  nozzle_frame: nozzle
  error_threshold: 0.01
  proportional_flow: false

simulation:
  algorithm_period: 0.0005
  duration_max: 30.0
  integration_scheme: runge_kutta2
  integrator_accuracy: 1.0e-6
  transient: 1.0
  trap_time: 2.0
