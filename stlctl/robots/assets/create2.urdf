<?xml version="1.0"?>
<!--
  iRobot Create 2 as a differential-drive body, built from primitive shapes for stlctl.

  Numbers (wheel radius 0.036, width 0.024, separation 0.235; collision cylinder r 0.16495,
  length 0.0611632 at z 0.0308 in base_link; wheel axle z 0.015 in base_link; front caster
  sphere r 0.018 at x 0.13) come from AutonomyLab/create_robot (create_description 3.1.0,
  BSD 3-clause, Copyright (c) 2015, Jacob Perron (Autonomy Lab, Simon Fraser University));
  see LICENSE.autonomylab-create. This file was written for stlctl.

  Deliberate differences from that model (all for a sound rigid-body simulation in PyBullet):
  * Total mass 3.5 kg (the macro's mass_kg; the source's link masses sum to ~2.05 kg):
    base 3.47 + 2 x 0.01 (wheels) + 0.01 (caster).
  * The base inertia is that of a solid cylinder of 3.47 kg. The source's izz = 0.5 kg m^2 for
    a 2 kg disc of radius 0.165 m is ~17x a solid disc and would make turning sluggish.
  * Wheel inertia stays the source's 0.001 kg m^2 (it stands for the gear motor's reflected rotor
    inertia). A solid 10 g wheel (6.5e-6) leaves the iterative solver unconverged against the
    3.5 kg body: measured wheel speeds 2 % off target and a 9 % yaw-rate deficit at v = 0.75,
    omega = 1.5 (120 Hz); with 0.001 both errors are below 0.1 %.
  * Wheels collide as spheres of the wheel radius (the visual stays a cylinder). Bullet's
    cylinder-plane contact jitters: driving straight for 5 s the cylinder wheels drifted
    0.04-0.35 rad in yaw and bounced ~1 mm; a sphere touches at one point right under the axle.
  * The base centre of mass sits 0.03 m ahead of the wheel axle. With only a front caster
    (the source comments its rear caster out) a centre of mass on the axle balances on a
    knife edge; 0.03 m puts ~23 % of the weight on the caster and keeps the body from tipping
    back under the drive's peak acceleration (tip-back needs a > g * 0.03 / 0.052 = 5.7 m/s^2).
  * The caster centre is 3 mm lower (z = -0.003 in base_link) so that, with the wheels resting
    on the ground (axle 0.036 m up, base_link 0.021 m up), the caster also touches and the body
    sits level. In the source the wheels sink 4 mm into a Gazebo ground instead.
  * The heading marker is a visual-only box on top so top-down renders show the heading.
  Frames: base_link origin = midpoint of the wheel axle, x forward, y left, z up.
-->
<robot name="create2">
  <material name="body"><color rgba="0.85 0.85 0.85 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0.03 0 0.0308" rpy="0 0 0"/>
      <mass value="3.47"/>
      <!-- solid cylinder r 0.16495, h 0.0611632: izz = m r^2 / 2, ixx = iyy = m (3 r^2 + h^2) / 12 -->
      <inertia ixx="0.024685" ixy="0" ixz="0" iyy="0.024685" iyz="0" izz="0.047208"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0308" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16495" length="0.0611632"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin xyz="0.10 0 0.0634" rpy="0 0 0"/>
      <geometry><box size="0.10 0.04 0.004"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0308" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16495" length="0.0611632"/></geometry>
    </collision>
  </link>

  <link name="left_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.036" length="0.024"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.036"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <origin xyz="0 0.1175 0.015" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="left_wheel_link"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.036" length="0.024"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.036"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <origin xyz="0 -0.1175 0.015" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="right_wheel_link"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Front caster: a fixed sphere; the simulation gives it zero friction (a free ball caster). -->
  <link name="front_caster_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.296e-6" ixy="0" ixz="0" iyy="1.296e-6" iyz="0" izz="1.296e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.018"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.018"/></geometry>
    </collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <origin xyz="0.13 0 -0.003" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="front_caster_link"/>
  </joint>
</robot>
