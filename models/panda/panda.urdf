<?xml version="1.0"?>
<!--
  Franka Emika Panda (7 joints) with a spray gun, for sm-drake. Written by
  tools/make_panda_urdf.py: edit that script, not this file.

  Units: metres, radians, kilograms, kg m^2, newton metres.

  Sources
  [R]  P. Corke, roboticstoolbox-python 1.5.0, models/DH/Panda.py: Franka's
       modified-DH kinematics and identified link masses, centres of mass and
       inertias (about the centre of mass, in the link's DH frame).
  [F]  Franka Emika, Panda datasheet / control parameters
       (frankaemika.github.io/docs/control_parameters.html): joint ranges,
       torque limits 87 N m (joints 1-4) and 12 N m (5-7), speed limits
       2.175 rad/s (1-4) and 2.61 rad/s (5-7).

  Frames: link i's frame is [R]'s modified-DH frame i (z along joint i), so
  joint i's origin in link i-1 is Rx(alpha) Tx(a) Tz(d): xyz = (a, -d sin alpha,
  d cos alpha), rpy = (alpha, 0, 0). The flange is link 7's origin. The spray
  gun replaces the hand: its nozzle is at [R]'s tool point (0.103 m along the flange's z),
  its axis (the nozzle's z) square to the flange, along [R]'s tool x (turned -pi/4),
  and the tracked point tcp is 0.15 m beyond the nozzle on that axis.
  Not modelled: the motors' rotor inertia and joint friction ([R] has none).
-->
<robot name="panda" xmlns:drake="http://drake.mit.edu">
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.1 1"/></material>
  <link name="world"/>
  <link name="panda_link0">
    <visual><origin xyz="0 0 0.1665" rpy="0 -0 -1.570796327"/><geometry><cylinder radius="0.06" length="0.333"/></geometry><material name="white"/></visual>
  </link>
  <joint name="base_weld" type="fixed"><parent link="world"/><child link="panda_link0"/></joint>
  <link name="panda_link1">
    <inertial><origin xyz="0.003875 0.002081 0"/><mass value="4.970684"/><inertia ixx="0.70337" iyy="0.70661" izz="0.009117" ixy="-0.000139" ixz="0.006772" iyz="0.019169"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 -0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link2">
    <inertial><origin xyz="-0.003141 -0.02872 0.003495"/><mass value="0.646926"/><inertia ixx="0.007962" iyy="0.02811" izz="0.025995" ixy="-0.003925" ixz="0.010254" iyz="0.000704"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0 -0.158 9.674709713e-18" rpy="0.7853981634 1.570796327 -0.7853981634"/><geometry><cylinder radius="0.045" length="0.316"/></geometry><material name="white"/></visual>
  </link>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link3">
    <inertial><origin xyz="0.027518 0.039252 -0.066502"/><mass value="3.228604"/><inertia ixx="0.037242" iyy="0.036155" izz="0.01083" ixy="-0.004761" ixz="-0.011396" iyz="-0.012805"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0.04125 0 0" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.045" length="0.0825"/></geometry><material name="white"/></visual>
  </link>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 1.934941943e-17" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link4">
    <inertial><origin xyz="-0.05317 0.104419 0.027454"/><mass value="3.587895"/><inertia ixx="0.025853" iyy="0.019552" izz="0.028323" ixy="0.007796" ixz="-0.001332" iyz="0.008641"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="-0.04125 0 0" rpy="0 -1.570796327 0"/><geometry><cylinder radius="0.045" length="0.0825"/></geometry><material name="white"/></visual>
    <visual><origin xyz="-0.0825 0.192 1.175660927e-17" rpy="-0.7853981634 -1.570796327 -0.7853981634"/><geometry><cylinder radius="0.045" length="0.384"/></geometry><material name="white"/></visual>
  </link>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 -0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link5">
    <inertial><origin xyz="-0.011953 0.041065 -0.038437"/><mass value="1.225946"/><inertia ixx="0.035549" iyy="0.029474" izz="0.008627" ixy="-0.002117" ixz="-0.004037" iyz="0.000229"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 2.351321854e-17" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link6">
    <inertial><origin xyz="0.060149 -0.014117 -0.010517"/><mass value="1.666555"/><inertia ixx="0.001964" iyy="0.004354" izz="0.005433" ixy="0.000109" ixz="-0.001158" iyz="0.000341"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0.044 0 0" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.045" length="0.088"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0.088 -0.0535 3.275930188e-18" rpy="0.7853981634 1.570796327 -0.7853981634"/><geometry><cylinder radius="0.045" length="0.107"/></geometry><material name="white"/></visual>
  </link>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 -0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link7">
    <inertial><origin xyz="0.010517 -0.004252 -0.045403"/><mass value="0.735522"/><inertia ixx="0.012516" iyy="0.010027" izz="0.004815" ixy="-0.000428" ixz="-0.001196" iyz="-0.000741"/></inertial>
    <visual><geometry><sphere radius="0.055"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0 0 0.0515" rpy="0 -0 -1.570796327"/><geometry><cylinder radius="0.03" length="0.103"/></geometry><material name="orange"/></visual>
    <visual><origin xyz="0.02121320344 -0.02121320344 0.103" rpy="1.570796327 -0 0.7853981634"/><geometry><cylinder radius="0.02" length="0.06"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 -0.107 6.551860375e-18" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <!-- Frames for the controller (Drake's <frame> extension). -->
  <frame name="elbow" link="panda_link4" xyz="0 0 0" rpy="0 0 0"/>
  <frame name="forearm" link="panda_link5" xyz="0 0 0" rpy="0 0 0"/>
  <frame name="wrist" link="panda_link6" xyz="0 0 0" rpy="0 0 0"/>
  <frame name="flange" link="panda_link7" xyz="0 0 0" rpy="0 0 0"/>
  <frame name="nozzle" link="panda_link7" xyz="0 0 0.103" rpy="0 1.570796327 -0.7853981634"/>
  <frame name="tcp" link="panda_link7" xyz="0.1060660172 -0.1060660172 0.103" rpy="0 1.570796327 -0.7853981634"/>
  <transmission name="panda_joint1_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint1"/><actuator name="panda_joint1_motor"/></transmission>
  <transmission name="panda_joint2_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint2"/><actuator name="panda_joint2_motor"/></transmission>
  <transmission name="panda_joint3_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint3"/><actuator name="panda_joint3_motor"/></transmission>
  <transmission name="panda_joint4_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint4"/><actuator name="panda_joint4_motor"/></transmission>
  <transmission name="panda_joint5_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint5"/><actuator name="panda_joint5_motor"/></transmission>
  <transmission name="panda_joint6_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint6"/><actuator name="panda_joint6_motor"/></transmission>
  <transmission name="panda_joint7_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint7"/><actuator name="panda_joint7_motor"/></transmission>
</robot>
