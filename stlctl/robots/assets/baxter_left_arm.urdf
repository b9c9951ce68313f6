<?xml version="1.0"?>
<!--
  Baxter Research Robot, LEFT ARM only, primitive shapes (no meshes), for PyBullet.

  Written for stlctl. The numbers (joint origins, axes, limits, damping, link masses and
  inertias, collision primitives, end-effector offsets) come from RethinkRobotics/baxter_common,
  commit 6c4b0f375fe4e356a3b12df26ef7c0d5e58df86e (package version 1.2.0):
  baxter_description/urdf/baxter_base/baxter_base.urdf.xacro and
  rethink_ee_description/urdf/electric_gripper/*.xacro.
  Copyright (c) 2013-2015, Rethink Robotics, BSD 3-clause licence: see LICENSE.rethink-baxter.

  Our own choices (not in the source):
  * torso / pedestal boxes are built from the mesh bounding boxes of the fact table (torso box
    narrowed to |y| <= 0.17 so the shoulder housings are drawn by the arm's own cylinders);
  * left_upper_elbow / left_upper_forearm carry the long segment cylinders that the source hangs
    on helper links (left_e0_fixed / left_w0_fixed), re-expressed in the moving link;
  * the electric-gripper fingers are fixed links at the closed position (finger joints q = 0:
    the arm's state is its 7 joints), and their inertias are those of solid boxes of the finger
    collision geometry, because the source's 0.01 kg*m^2 placeholders (for 10-20 g parts) would
    multiply the w2 rotor inertia by about 70;
  * the sensor / placeholder frames (cameras, range sensor, accelerometer, itb) are omitted
    (0.0001 kg each).
  The tool point is link left_gripper (Baxter's endpoint_state frame); its z axis is the gripper axis.
-->
<robot name="baxter_left_arm">
  <material name="baxter_red"><color rgba="0.72 0.10 0.10 1"/></material>
  <material name="dark_grey"><color rgba="0.20 0.20 0.22 1"/></material>
  <material name="light_grey"><color rgba="0.62 0.62 0.64 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>

  <!-- base == arm base frame: top of the pedestal, x forward, y to Baxter's left, z up -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1.0e-08" ixy="0" ixz="0" iyy="1.0e-08" iyz="0" izz="1.0e-08"/>
    </inertial>
  </link>

  <joint name="torso_t0" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="torso"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="35.336455"/>
      <inertia ixx="1.849155" ixy="-0.000354" ixz="-0.154188" iyy="1.662671" iyz="0.003292" izz="0.802239"/>
    </inertial>
    <!-- mesh AABB x [-0.218, 0.200], z [-0.062, 0.875]; y narrowed to [-0.17, 0.17] -->
    <visual>
      <origin xyz="-0.009 0 0.4065" rpy="0 0 0"/>
      <geometry><box size="0.418 0.34 0.937"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.009 0 0.4065" rpy="0 0 0"/>
      <geometry><box size="0.418 0.34 0.937"/></geometry>
    </collision>
  </link>

  <joint name="pedestal_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="pedestal"/>
  </joint>
  <link name="pedestal">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="60.86397744"/>
      <inertia ixx="5.0635929" ixy="0.00103417" ixz="0.80199628" iyy="6.08689388" iyz="0.00105311" izz="4.96191932"/>
    </inertial>
    <!-- collision mesh AABB: [-0.502, -0.416, -0.924] .. [0.417, 0.416, -0.062] -->
    <visual>
      <origin xyz="-0.0425 0 -0.493" rpy="0 0 0"/>
      <geometry><box size="0.919 0.832 0.862"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="-0.0425 0 -0.493" rpy="0 0 0"/>
      <geometry><box size="0.919 0.832 0.862"/></geometry>
    </collision>
  </link>

  <joint name="left_torso_arm_mount" type="fixed">
    <origin xyz="0.024645 0.219645 0.118588" rpy="0 0 0.7854"/>
    <parent link="torso"/>
    <child link="left_arm_mount"/>
  </joint>
  <link name="left_arm_mount">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1.0e-08" ixy="0" ixz="0" iyy="1.0e-08" iyz="0" izz="1.0e-08"/>
    </inertial>
  </link>

  <!-- ===================== the 7 actuated joints (paper order q1..q7) ===================== -->
  <joint name="left_s0" type="revolute">
    <origin xyz="0.055695 0 0.011038" rpy="0 0 0"/>
    <parent link="left_arm_mount"/>
    <child link="left_upper_shoulder"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.70167993878" upper="1.70167993878" effort="50.0" velocity="1.5"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_upper_shoulder">
    <inertial>
      <origin xyz="0.01783 0.00086 0.19127" rpy="0 0 0"/>
      <mass value="5.70044"/>
      <inertia ixx="0.04709102262" ixy="0.00012787556" ixz="0.00614870039" iyy="0.03766976455" iyz="0.00078086899" izz="0.03595988478"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1361" rpy="0 0 0"/>
      <geometry><cylinder length="0.2722" radius="0.06"/></geometry>
      <material name="baxter_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1361" rpy="0 0 0"/>
      <geometry><cylinder length="0.2722" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_s1" type="revolute">
    <origin xyz="0.069 0 0.27035" rpy="-1.57079632679 0 0"/>
    <parent link="left_upper_shoulder"/>
    <child link="left_lower_shoulder"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.147" upper="1.047" effort="50.0" velocity="1.5"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_lower_shoulder">
    <inertial>
      <origin xyz="0.06845 0.00269 -0.00529" rpy="0 0 0"/>
      <mass value="3.22698"/>
      <inertia ixx="0.01175209419" ixy="-0.00030096398" ixz="0.00207675762" iyy="0.0278859752" iyz="-0.00018821993" izz="0.02078749298"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.12" radius="0.06"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.12" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_e0" type="revolute">
    <origin xyz="0.102 0 0" rpy="1.57079632679 0 1.57079632679"/>
    <parent link="left_lower_shoulder"/>
    <child link="left_upper_elbow"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05417993878" upper="3.05417993878" effort="50.0" velocity="1.5"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_upper_elbow">
    <inertial>
      <origin xyz="-0.00276 0.00132 0.18086" rpy="0 0 0"/>
      <mass value="4.31272"/>
      <inertia ixx="0.02661733557" ixy="0.00029270634" ixz="0.00392189887" iyy="0.02844355207" iyz="0.0010838933" izz="0.01248008322"/>
    </inertial>
    <!-- source primitive of this link -->
    <visual>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><cylinder length="0.107" radius="0.06"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0535" rpy="0 0 0"/>
      <geometry><cylinder length="0.107" radius="0.06"/></geometry>
    </collision>
    <!-- segment cylinder of helper link left_upper_elbow_visual, re-expressed here (z 0.005 + 0.1365) -->
    <visual>
      <origin xyz="0 0 0.1415" rpy="0 0 0"/>
      <geometry><cylinder length="0.273" radius="0.06"/></geometry>
      <material name="baxter_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1415" rpy="0 0 0"/>
      <geometry><cylinder length="0.273" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_e1" type="revolute">
    <origin xyz="0.069 0 0.26242" rpy="-1.57079632679 -1.57079632679 0"/>
    <parent link="left_upper_elbow"/>
    <child link="left_lower_elbow"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.05" upper="2.618" effort="50.0" velocity="1.5"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_lower_elbow">
    <inertial>
      <origin xyz="0.02611 0.00159 -0.01117" rpy="0 0 0"/>
      <mass value="2.07206"/>
      <inertia ixx="0.00711582686" ixy="0.00036036173" ixz="0.0007459496" iyy="0.01318227876" iyz="-0.00019663418" izz="0.00926852064"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.10" radius="0.06"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.10" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_w0" type="revolute">
    <origin xyz="0.10359 0 0" rpy="1.57079632679 0 1.57079632679"/>
    <parent link="left_lower_elbow"/>
    <child link="left_upper_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.059" upper="3.059" effort="15.0" velocity="4.0"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_upper_forearm">
    <inertial>
      <origin xyz="-0.00168 0.0046 0.13952" rpy="0 0 0"/>
      <mass value="2.24665"/>
      <inertia ixx="0.01667742825" ixy="0.00018403705" ixz="0.00018657629" iyy="0.01675457264" iyz="-0.00064732352" izz="0.0037463115"/>
    </inertial>
    <!-- source primitive of this link -->
    <visual>
      <origin xyz="0 0 -0.044" rpy="0 0 0"/>
      <geometry><cylinder length="0.088" radius="0.06"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.044" rpy="0 0 0"/>
      <geometry><cylinder length="0.088" radius="0.06"/></geometry>
    </collision>
    <!-- segment cylinder of helper link left_upper_forearm_visual, re-expressed here ((0.088 - 0.10359) + 0.136) -->
    <visual>
      <origin xyz="0 0 0.12041" rpy="0 0 0"/>
      <geometry><cylinder length="0.272" radius="0.06"/></geometry>
      <material name="baxter_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.12041" rpy="0 0 0"/>
      <geometry><cylinder length="0.272" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_w1" type="revolute">
    <origin xyz="0.01 0 0.2707" rpy="-1.57079632679 -1.57079632679 0"/>
    <parent link="left_upper_forearm"/>
    <child link="left_lower_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57079632679" upper="2.094" effort="15.0" velocity="4.0"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_lower_forearm">
    <inertial>
      <origin xyz="0.06041 0.00697 0.006" rpy="0 0 0"/>
      <mass value="1.60979"/>
      <inertia ixx="0.00387607152" ixy="-0.00044384784" ixz="-0.00021115038" iyy="0.00700537914" iyz="0.00015348067" izz="0.0055275524"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.10" radius="0.06"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.10" radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="left_w2" type="revolute">
    <origin xyz="0.115975 0 0" rpy="1.57079632679 0 1.57079632679"/>
    <parent link="left_lower_forearm"/>
    <child link="left_wrist"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.059" upper="3.059" effort="15.0" velocity="4.0"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <link name="left_wrist">
    <inertial>
      <origin xyz="0.00198 0.00125 0.01855" rpy="0 0 0"/>
      <mass value="0.35093"/>
      <inertia ixx="0.00025289155" ixy="0.00000575311" ixz="-0.00000159345" iyy="0.0002688601" iyz="-0.00000519818" izz="0.0003074118"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.165" radius="0.06"/></geometry>
      <material name="baxter_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder length="0.165" radius="0.06"/></geometry>
    </collision>
  </link>

  <!-- ===================== hand, electric gripper, tool point ===================== -->
  <joint name="left_hand" type="fixed">
    <origin xyz="0 0 0.11355" rpy="0 0 0"/>
    <parent link="left_wrist"/>
    <child link="left_hand"/>
  </joint>
  <link name="left_hand">
    <inertial>
      <origin xyz="0.01093 0.00042 -0.01532" rpy="0 0 0"/>
      <mass value="0.19125"/>
      <inertia ixx="0.00017588" ixy="0.00000147073" ixz="0.0000243633" iyy="0.00021166377" iyz="0.00000172689" izz="0.00023745397"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0232" rpy="0 0 0"/>
      <geometry><cylinder length="0.0464" radius="0.04"/></geometry>
      <material name="light_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0232" rpy="0 0 0"/>
      <geometry><cylinder length="0.0464" radius="0.04"/></geometry>
    </collision>
  </link>

  <joint name="left_gripper_base" type="fixed">
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <parent link="left_hand"/>
    <child link="left_gripper_base"/>
  </joint>
  <link name="left_gripper_base">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 3.141592653589793 0"/>
      <mass value="0.3"/>
      <inertia ixx="2.0e-08" ixy="0" ixz="0" iyy="3.0e-08" iyz="0" izz="2.0e-08"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0" rpy="-1.5707963267948966 3.141592653589793 0"/>
      <geometry><cylinder length="0.1" radius="0.029"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0" rpy="-1.5707963267948966 3.141592653589793 0"/>
      <geometry><cylinder length="0.1" radius="0.029"/></geometry>
    </collision>
  </link>

  <!-- extended_narrow fingers in slot 2, paddle tips; finger joints frozen at 0 -->
  <joint name="l_gripper_l_finger_joint" type="fixed">
    <origin xyz="0.0 -0.0015 0.02" rpy="0 0 0"/>
    <parent link="left_gripper_base"/>
    <child link="l_gripper_l_finger"/>
  </joint>
  <link name="l_gripper_l_finger">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 -3.141592653589793"/>
      <mass value="0.02"/>
      <inertia ixx="2.15e-05" ixy="0" ixz="0" iyy="2.13e-05" iyz="0" izz="4.7e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0.01725 0.0615" rpy="0 0 -3.141592653589793"/>
      <geometry><box size="0.01 0.0135 0.1127"/></geometry>
      <material name="light_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.01725 0.0615" rpy="0 0 -3.141592653589793"/>
      <geometry><box size="0.01 0.0135 0.1127"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.005 -0.003 0.0083" rpy="0 0 -3.141592653589793"/>
      <geometry><box size="0.01 0.05 0.017"/></geometry>
    </collision>
  </link>
  <joint name="l_gripper_l_finger_tip_joint" type="fixed">
    <origin xyz="0.0 0.01725 0.1127" rpy="0 0 0"/>
    <parent link="l_gripper_l_finger"/>
    <child link="l_gripper_l_finger_tip"/>
  </joint>
  <link name="l_gripper_l_finger_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <mass value="0.01"/>
      <inertia ixx="1.18e-06" ixy="0" ixz="0" iyy="2.61e-06" iyz="0" izz="1.5e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0045 -0.015" rpy="0 0 3.141592653589793"/>
      <geometry><box size="0.042 0.0065 0.037"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0045 -0.015" rpy="0 0 3.141592653589793"/>
      <geometry><box size="0.042 0.0065 0.037"/></geometry>
    </collision>
  </link>

  <joint name="l_gripper_r_finger_joint" type="fixed">
    <origin xyz="0.0 0.0015 0.02" rpy="0 0 0"/>
    <parent link="left_gripper_base"/>
    <child link="l_gripper_r_finger"/>
  </joint>
  <link name="l_gripper_r_finger">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.15e-05" ixy="0" ixz="0" iyy="2.13e-05" iyz="0" izz="4.7e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.01725 0.0615" rpy="0 0 0"/>
      <geometry><box size="0.01 0.0135 0.1127"/></geometry>
      <material name="light_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.01725 0.0615" rpy="0 0 0"/>
      <geometry><box size="0.01 0.0135 0.1127"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.005 0.003 0.0083" rpy="0 0 0"/>
      <geometry><box size="0.01 0.05 0.017"/></geometry>
    </collision>
  </link>
  <joint name="l_gripper_r_finger_tip_joint" type="fixed">
    <origin xyz="0.0 -0.01725 0.1127" rpy="0 0 0"/>
    <parent link="l_gripper_r_finger"/>
    <child link="l_gripper_r_finger_tip"/>
  </joint>
  <link name="l_gripper_r_finger_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.18e-06" ixy="0" ixz="0" iyy="2.61e-06" iyz="0" izz="1.5e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0045 -0.015" rpy="0 0 0"/>
      <geometry><box size="0.042 0.0065 0.037"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0.0045 -0.015" rpy="0 0 0"/>
      <geometry><box size="0.042 0.0065 0.037"/></geometry>
    </collision>
  </link>

  <!-- tool point = frame left_gripper (Baxter's endpoint_state): z = tip_finger_length + 0.02 -->
  <joint name="left_endpoint" type="fixed">
    <origin xyz="0 0 0.1327" rpy="0 0 0"/>
    <parent link="left_gripper_base"/>
    <child link="left_gripper"/>
  </joint>
  <link name="left_gripper">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.0"/>
    </inertial>
  </link>
</robot>
