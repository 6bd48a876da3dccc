# A third robot through the same blocks: a Franka Emika Panda (7 joints, a
# 3-D position task: four degrees of redundancy) with a spray gun square to
# its flange paints the flower (40) on a wall in front of it, within a canvas
# (PCA), keeping its elbow and wrist between two side walls, its joints in
# range and its gun within 0.2 rad of the wall's normal (RRS), at most
# 0.3 m/s and its datasheet joint speeds (SAA). The model:
# models/panda/panda.urdf (from the Robotics Toolbox's Panda, see its header).
# Units: m, rad, s.
name: panda_wall_painting

robot:
  model: package://sm_drake/panda/panda.urdf
  tcp_frame: tcp                        # 0.15 m beyond the nozzle on the gun's axis
  characteristic_frames: [elbow, wrist, flange, nozzle]   # p1..p4
  task_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  tool_axis: [0.0, 0.0, 1.0]            # the gun's axis: z of the tcp frame
  q0: [-0.0527, -0.1298, -0.0321, -1.9244, 0.2622, 1.6788, 0.594]   # rad: 36 mm from p_ref(0)
  qdot0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

limits:
  p_dot_max: 0.3                        # m/s
  qdot_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]   # rad/s, Franka's datasheet
  saturate_commands: false

path:                                   # the flower on the wall x = 0.65 m
  centre: [0.65, 0.0, 0.45]             # m
  radius: 0.15                          # m
  frequency: 4.0
  phase: 0.39269908169872414
  lambda_start: 0.0
  lambda_end: 6.283185307179586

speed_auto_regulation:
  alpha: 20.0
  lambda_dot_d: 1.0
  f_initial: 0.0
  p_dot_margin: 0.0
  qdot_margin: 0.0

path_conditioning:
  alpha: 20.0
  amplitude: 0.1                        # m
  amplitude_bound_factor: 0.0
  constraints:                          # the canvas, narrower than the flower
    - !Canvas {y_a: 0.12, y_b: -0.12, z_c: 0.58, z_d: 0.32, K: 0.03}

redundancy_resolution:
  alpha: 20.0
  amplitude: 5.0                        # rad/s
  amplitude_bound_factor: 0.0
  phi_velocity: commanded
  singular_threshold: 0.02
  max_damping: 0.05
  constraints:
    - !Walls {y_e: 0.07, y_f: -0.07, points: [1, 2], K: 0.1}   # elbow and wrist between side walls
    - !JointRange                       # 90 % of each joint's range about its middle
      q_mid: [0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0]
      dq_max: [5.215, 3.173, 5.215, 2.702, 5.215, 3.393, 5.215]
      K: 0.1
    - !ToolOrientation {beta_max: 0.2, K: 0.03, canvas_normal: [1.0, 0.0, 0.0]}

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
