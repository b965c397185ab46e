<?xml version="1.0"?>
<!--
  rocr6-mesh.urdf: rocr6.urdf with every collision cylinder given as a closed STL mesh instead
  (assets/meshes/rocr6/NAME.stl: a 48-sided prism circumscribing the cylinder, its radius times
  1/cos(pi/48), i.e. at most 0.2 % larger; same length; binary STL in metres). It tests that
  a mesh robot loads, plans, executes and checks like the cylinder one. Everything else below
  is rocr6.urdf unchanged.

  ROCR6 (Si Valley Robotics), 6-DOF, as modelled in Chen, Chen, Ding, Liu (2023),
  "Research on Real-Time Obstacle Avoidance Motion Planning of Industrial Robotic Arm Based on
  Artificial Potential Field Method in Joint Space", Appl. Sci. 13(12) 6973, Table 1.

  This file is the single source of the robot for apf-arm. Units: metres, radians, kg, N m.

  Kinematics: modified (Craig) D-H, T(i-1,i) = RotX(alpha[i-1]) TransX(a[i-1]) RotZ(theta[i] + offset[i]) TransZ(d[i]).
  The paper's extracted Table 1 loses the signs of the pi/2 entries. We use the reading recorded in
  ../shared/paper/NOTES.md as the one that lands closest to the paper's Cartesian positions
  (and with which the paper's configurations, entries 1-5 negated, point the tool down):
      joint  offset   alpha[i-1]  a[i-1] (m)  d[i] (m)
        1      0         0          0          0.1223
        2    -pi/2     +pi/2        0          0
        3      0         0         -0.270      0
        4    +pi/2       0         -0.253      0.1233
        5      0       -pi/2        0          0.2071
        6      0       -pi/2        0          0.0991
  Each row becomes a joint origin xyz = (a, -sin(alpha) d, cos(alpha) d), rpy = RotX(alpha) RotZ(offset)
  written as URDF fixed-axis roll-pitch-yaw, axis z. The frame of link i is the D-H frame i;
  tool0 is the flange (frame 6, z out of the flange). src/robot/dh.rs holds the same table and a
  test checks that this file reproduces it to 1e-9 m.

  Joint position limits (chosen, the paper gives none): +-175 deg on joints 1, 2, 4, 5, 6 and
  +-160 deg on the elbow (joint 3), typical of 6-kg cobots with hollow-shaft cabling. All limits
  lie inside (-pi, pi), so every inverse-kinematics branch has one representative.
  Velocity limits: 180 deg/s (joints 1-3), 225 deg/s (joints 4-6). Effort: 150 N m (1-3), 28 N m (4-6).

  Inertial values are ESTIMATES (solid cylinders of plausible mass); the paper gives none.
  Collision geometry: cylinders sized to the D-H offsets (housings at the joints, tubes along the
  links). tool0 is a frame only (no geometry): the flange disk belongs to link6.
-->
<robot name="rocr6_mesh">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="8.233e-3" ixy="0" ixz="0" iyy="8.233e-3" iyz="0" izz="9.800e-3"/>
    </inertial>
    <collision name="base_column">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/base_column.stl"/></geometry>
    </collision>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="6.300e-3" ixy="0" ixz="0" iyy="6.300e-3" iyz="0" izz="5.400e-3"/>
    </inertial>
    <!-- turret above the base: frame 1 sits at the shoulder height d1 -->
    <collision name="turret">
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/turret.stl"/></geometry>
    </collision>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="-0.135 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="7.500e-3" ixy="0" ixz="0" iyy="4.020e-2" iyz="0" izz="4.020e-2"/>
    </inertial>
    <!-- shoulder housing on the joint-2 axis (z2, horizontal) -->
    <collision name="shoulder_housing">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/shoulder_housing.stl"/></geometry>
    </collision>
    <!-- upper arm: from the shoulder housing to the elbow, a2 = -0.270 along x2 -->
    <collision name="upper_arm">
      <origin xyz="-0.165 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><mesh filename="meshes/rocr6/upper_arm.stl"/></geometry>
    </collision>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="-0.14 0 0.02" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="2.400e-3" ixy="0" ixz="0" iyy="1.720e-2" iyz="0" izz="1.720e-2"/>
    </inertial>
    <!-- elbow housing on the joint-3 axis -->
    <collision name="elbow_housing">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/elbow_housing.stl"/></geometry>
    </collision>
    <!-- forearm: elbow to wrist, a3 = -0.253 along x3 -->
    <collision name="forearm">
      <origin xyz="-0.1265 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><mesh filename="meshes/rocr6/forearm.stl"/></geometry>
    </collision>
    <!-- wrist offset d4 = 0.1233 along the (parallel) joint-4 axis -->
    <collision name="wrist_offset">
      <origin xyz="-0.253 0 0.06165" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/wrist_offset.stl"/></geometry>
    </collision>
  </link>

  <link name="link4">
    <inertial>
      <origin xyz="0 0.1 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="4.890e-3" ixy="0" ixz="0" iyy="9.600e-4" iyz="0" izz="4.890e-3"/>
    </inertial>
    <!-- wrist 1 to wrist 2: d5 = 0.2071 along y4 (the joint-5 axis) -->
    <collision name="wrist1_link">
      <origin xyz="0 0.10355 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><mesh filename="meshes/rocr6/wrist1_link.stl"/></geometry>
    </collision>
  </link>

  <link name="link5">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1.480e-3" ixy="0" ixz="0" iyy="9.600e-4" iyz="0" izz="1.480e-3"/>
    </inertial>
    <!-- wrist 2 housing on the joint-5 axis -->
    <collision name="wrist2_housing">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/wrist2_housing.stl"/></geometry>
    </collision>
    <!-- wrist 2 to flange: d6 = 0.0991 along y5 (the joint-6 axis) -->
    <collision name="wrist3_link">
      <origin xyz="0 0.04955 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><mesh filename="meshes/rocr6/wrist3_link.stl"/></geometry>
    </collision>
  </link>

  <link name="link6">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.019e-4" ixy="0" ixz="0" iyy="1.019e-4" iyz="0" izz="1.838e-4"/>
    </inertial>
    <!-- flange disk; tool0 is its outer face -->
    <collision name="flange">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/rocr6/flange.stl"/></geometry>
    </collision>
  </link>

  <link name="tool0"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1223" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="150" velocity="3.141592653589793"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <!-- RotX(pi/2) RotZ(-pi/2) -->
    <origin xyz="0 0 0" rpy="1.5707963267948966 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="150" velocity="3.141592653589793"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="-0.270 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="150" velocity="3.141592653589793"/>
  </joint>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <!-- RotZ(+pi/2), then d4 along z -->
    <origin xyz="-0.253 0 0.1233" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="28" velocity="3.9269908169872414"/>
  </joint>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <!-- RotX(-pi/2), d5 along the new z = +y4 -->
    <origin xyz="0 0.2071 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="28" velocity="3.9269908169872414"/>
  </joint>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <!-- RotX(-pi/2), d6 along the new z = +y5 -->
    <origin xyz="0 0.0991 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900767" upper="3.0543261909900767" effort="28" velocity="3.9269908169872414"/>
  </joint>

  <joint name="tool0_joint" type="fixed">
    <parent link="link6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
